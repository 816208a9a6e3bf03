"""Collect the bad-document corpus from the checker's own tests.

Runs the checker test files with a recorder on every checked document, then keeps, for
every diagnostic code, the smallest standalone document (no test-only libraries) on
which the full checker reports that code. Writes tests/corpus/<CODE>.json and
tests/corpus/expected.json ({code: {"element": id, "severity": s}}), which
tests/test_corpus.py runs through `dualflow check` one file at a time.

    python tools/build_corpus.py
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pytest  # noqa: E402

import blocks  # noqa: E402

OUT = ROOT / "tests" / "corpus"
SOURCES = ["tests/test_check_*.py", "tests/test_views.py"]


class Recorder:
    def __init__(self) -> None:
        self.seen: dict[str, None] = {}
        original = blocks.Context.__init__
        recorder = self

        def init(ctx: blocks.Context, ws: blocks.Workspace) -> None:
            # Standalone documents only: the CLI resolves imports from the shipped ones.
            doc = ws.document
            if all(blocks.package_libraries(i.library, i.version) for i in doc.imports):
                recorder.seen.setdefault(blocks.dumps(doc), None)
            original(ctx, ws)

        blocks.Context.__init__ = init  # type: ignore[method-assign]


def _mutants() -> list[str]:
    """Hand-broken copies of PickAndPlace, for rules the tests check on documents the
    CLI cannot load as they are (test-only libraries, the views' own minimal context)."""
    base = json.loads((ROOT / "examples" / "pick_and_place.json").read_text())
    body = base["body"]
    nodes = {n.get("name"): n["id"] for n in body["dataflow"]["nodes"] if "name" in n}
    actions = [n for n in body["controlflow"]["nodes"] if n["kind"] == "action"]
    out = []

    def mutant(change: object) -> None:
        doc = json.loads(json.dumps(base))
        change(doc)  # type: ignore[operator]
        out.append(blocks.dumps(blocks.document_from_json(doc)))

    def cf(doc: dict) -> dict:
        return doc["body"]["controlflow"]

    mutant(lambda d: d["imports"].append({"library": "nosuch", "version": ""}))
    mutant(lambda d: cf(d)["nodes"][1]["instances"].append(nodes["fingers"]))
    mutant(
        lambda d: d["body"]["dataflow"]["connections"].append(
            {
                "id": "c-direct",
                "source": {"node": nodes["OpenF"], "path": ["pos"]},
                "sinks": [{"node": nodes["MoveP1"], "path": ["goal"]}],
            }
        )
    )
    mutant(lambda d: cf(d)["uses"].append("ghost"))
    mutant(lambda d: cf(d)["uses"].append(nodes["OpenF"]))
    mutant(lambda d: cf(d)["uses"].append(nodes["fingers"]))
    mutant(lambda d: cf(d)["nodes"].append({"id": "a-empty", "kind": "action", "instances": []}))
    assert actions
    return out


def main() -> int:
    recorder = Recorder()
    files = sorted(str(p) for pattern in SOURCES for p in ROOT.glob(pattern))
    if pytest.main(["-q", "-p", "no:cacheprovider", *files]) != 0:
        print("the checker tests fail: fix them first", file=sys.stderr)
        return 1
    best: dict[str, tuple[int, str, str | None, str]] = {}
    for text in [*recorder.seen, *_mutants()]:
        doc = blocks.loads(text)
        for d in blocks.check(doc):
            old = best.get(d.code)
            if old is None or len(text) < old[0]:
                best[d.code] = (len(text), text, d.ref.element, d.severity)
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*.json"):
        old.unlink()
    expected = {}
    for code, (_size, text, element, severity) in sorted(best.items()):
        (OUT / f"{code}.json").write_text(text, encoding="utf-8")
        expected[code] = {"element": element, "severity": severity}
    (OUT / "expected.json").write_text(json.dumps(expected, indent=2) + "\n", encoding="utf-8")
    missing = sorted(c for c in set(blocks.codes()) - set(best) if re.fullmatch(r"[A-Z]\d{3}", c))
    print(f"{len(best)} codes in the corpus; without a standalone document: {missing}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
