"""The docs stay true: every diagnostic code is listed and has its minimal example."""

from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path

import blocks

ROOT = Path(__file__).resolve().parent.parent
CODES = sorted(c for c in blocks.codes() if re.fullmatch(r"[A-Z]\d{3}", c))


def test_diagnostics_index_is_up_to_date() -> None:
    spec = importlib.util.spec_from_file_location(
        "index", ROOT / "tools" / "build_diagnostics_index.py"
    )
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert (ROOT / "docs" / "diagnostics.md").read_text() == mod.render(), (
        "run tools/build_diagnostics_index.py"
    )


def test_every_code_has_its_section_with_an_example() -> None:
    pages = "\n".join(p.read_text() for p in (ROOT / "docs" / "diagnostics").glob("*.md"))
    sections = dict(re.findall(r"^## ([A-Z]\d{3})\n(.*?)(?=^## |\Z)", pages, re.M | re.S))
    assert [c for c in CODES if c not in sections] == []
    thin = [c for c in CODES if len(sections[c].strip()) < 60]
    assert thin == []


def test_readme_names_the_two_commands() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "make run" in readme and "make test" in readme


# A section number in code names the document it is in (`docs/language.md §9.3`): a bare
# section number alone was the numbering of a design document not in the repository.
SOURCES = ("blocks", "codegen", "machine", "server", "tools", "bench", "tests", "web/src")
CITED = re.compile(r"\.md[\s,]*(§ ?[\d.]+[\s,;and]*)*$|\.md §[\d.]+(, | and | or |/)$")
OUTSIDE = re.compile(r"\.\./shared|\b(DESIGN|STYLE|TECH-NOTES)(\.md| ?§| \d)")


def test_code_cites_only_documents_of_the_repository() -> None:
    bare, outside = [], []
    for top in SOURCES:
        for path in sorted((ROOT / top).rglob("*")):
            code = path.suffix in {".py", ".ts", ".tsx", ".c", ".h"}
            if not code or "node_modules" in path.parts:
                continue
            text = path.read_text(encoding="utf-8")
            where = str(path.relative_to(ROOT))
            for m in re.finditer(r"§ ?\d", text):
                before = text[max(0, m.start() - 40) : m.start()]
                if not CITED.search(before) and not before.endswith("PDF 1.7 "):
                    bare.append(f"{where}:{text.count(chr(10), 0, m.start()) + 1}")
            if path.name != "test_docs.py":
                outside += [f"{where}: {m.group(0)}" for m in OUTSIDE.finditer(text)]
    assert bare == [], f"a section number without its document: {bare[:10]}"
    assert outside == [], f"a document outside the repository: {outside[:10]}"


# The packages whose every source file docs/architecture.md places: named in backticks
# (`_emit.py`, `ui/App.tsx`, ...). The back ends' runtimes are copied into every output
# as they are and placed by their directory (`runtime/`).
PLACED = ("blocks", "codegen", "machine", "server", "web/src", "tools", "bench")
SOURCE = {".py", ".ts", ".tsx", ".c", ".h", ".css"}


def test_every_source_file_has_its_place_in_the_architecture() -> None:
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    named = set(re.findall(r"`([^`\s]+)`", text))
    files = subprocess.run(
        ["git", "ls-files", *PLACED], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    unplaced = []
    for name in files:
        path = Path(name)
        if path.suffix not in SOURCE or path.name == "__init__.py" or ".gen." in path.name:
            continue
        if "runtime" in path.parts:
            continue  # copied as a whole: `runtime/` and `runtime/dualflow_rt/` place them
        tails = {Path(*path.parts[i:]).as_posix() for i in range(len(path.parts))}
        if not tails & named:
            unplaced.append(name)
    assert not unplaced, f"docs/architecture.md does not place: {unplaced}"
