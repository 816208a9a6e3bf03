"""Imported C functions in the checker (I, docs/diagnostics/cimport.md): a library's
`c:` primitive whose source is missing, or whose interface was edited away from what its
prototype maps to (docs/language.md §13.4)."""

from __future__ import annotations

from pathlib import Path

import blocks

ROOT = Path(__file__).resolve().parent.parent
FILTERS = ROOT / "examples" / "libraries" / "filters.json"


def _codes(doc: blocks.Document) -> list[tuple[str, str | None]]:
    return [(d.code, d.ref.element) for d in blocks.check(doc)]


def test_the_example_library_is_clean() -> None:
    assert _codes(blocks.load(FILTERS)) == []


def test_a_missing_source_is_I001() -> None:
    doc = blocks.load(FILTERS)
    impl = doc.functions[0].implementation
    assert isinstance(impl, blocks.model.PrimitiveImpl)
    impl.symbol = "c:" + "0" * 32 + ":sp_filter"
    assert _codes(doc) == [("I001", "fn.sp_filter")]


def test_an_interface_edited_away_from_its_prototype_is_I002() -> None:
    doc = blocks.load(FILTERS)
    doc.functions[0].outputs[1].bidirectional = False  # y no longer read back
    assert _codes(doc) == [("I002", "fn.sp_filter")]
    doc = blocks.load(FILTERS)
    doc.functions[0].events = ["done", "late"]
    assert _codes(doc) == [("I002", "fn.sp_filter")]
