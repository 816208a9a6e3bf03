"""The docs stay true: every diagnostic code is listed and has its minimal example."""

from __future__ import annotations

import importlib.util
import re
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
