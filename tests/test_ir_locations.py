"""Source locations in the sequential IR (docs/codegen.md, source locations): every
statement and expression the lowering makes carries the reference of the diagram element
it comes from; the generated code's provenance comments name it; a run-time error names
the element that raised it."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from codegenlib import simulate

import blocks
from blocks import SourceRef
from blocks.build import Drawing, program
from codegen import compile_program, run
from codegen.ir.seq import (
    Assign,
    Bin,
    Call,
    CheckIndex,
    EventMark,
    Expr,
    Prim,
    SeqProgram,
    Table,
    Un,
    print_seq,
    ref_text,
    stmt_exprs,
    walk,
    walk_expr,
)

ROOT = Path(__file__).resolve().parent.parent
DOCUMENTS = sorted(ROOT.glob("examples/*.json")) + sorted(
    p for p in (ROOT / "tests" / "programs").glob("*.json") if not p.name.endswith(".expect.json")
)
IDS = [p.stem for p in DOCUMENTS]


def lowered(path: Path) -> SeqProgram:
    return compile_program(blocks.load(path)).mapped.seq


def element(ref: SourceRef | None) -> tuple[str | None, ...]:
    """What names the diagram element of a reference (its span aside)."""
    assert ref is not None
    return (ref.document, ref.view, ref.element, ref.port)


def checked_site(e: Expr) -> int:
    if isinstance(e, Table | CheckIndex):
        return e.site
    if isinstance(e, Un | Bin | Call):
        return e.site
    return -1


@pytest.mark.parametrize("path", DOCUMENTS, ids=IDS)
def test_every_statement_and_expression_has_a_reference(path: Path) -> None:
    seq = lowered(path)
    stmts = exprs = 0
    for f in seq.functions.values():
        assert f.ref is not None, f.name
        for s in walk(f.body):
            stmts += 1
            assert s.ref is not None, (f.name, s)
            for e in stmt_exprs(s):
                for x in walk_expr(e):
                    exprs += 1
                    assert x.ref is not None, (f.name, s, x)
    assert stmts > 0 and exprs > 0
    assert [e.id for e in seq.errors if e.ref is None] == []


@pytest.mark.parametrize("path", DOCUMENTS, ids=IDS)
def test_a_reference_is_that_of_the_element_the_code_comes_from(path: Path) -> None:
    """A primitive's body, a checked operation, a checked store and a transition carry
    the reference of the element whose error site or event site they name: not the one
    of their function (the fallback for the runtime's own machinery)."""
    seq = lowered(path)
    counts = {"prim": 0, "checked": 0, "event": 0}
    for f in seq.functions.values():
        for s in walk(f.body):
            if isinstance(s, Prim):
                counts["prim"] += 1
                assert s.ref == seq.errors[s.site].ref, s.instance
                assert ref_text(s.ref) != ref_text(f.ref)
            if isinstance(s, Assign) and s.check is not None:
                assert element(s.ref) == element(seq.errors[s.site].ref), s
            if isinstance(s, EventMark):
                counts["event"] += 1
                ev = seq.events[s.event]
                assert element(s.ref) == (*element(ev.ref)[:3], ev.port), ev
            for e in stmt_exprs(s):
                for x in walk_expr(e):
                    site = checked_site(x)
                    if site >= 0:
                        counts["checked"] += 1
                        assert element(x.ref) == element(seq.errors[site].ref), x
    assert counts["event"] > 0
    if path.stem in ("pick_and_place", "three_axis_servo", "library_function"):
        assert counts["prim"] > 0
    if path.stem in ("generic_instance", "constants_variables", "error_port"):
        assert counts["checked"] > 0


def test_the_printer_shows_where_the_element_changes() -> None:
    seq = lowered(ROOT / "examples" / "pick_and_place.json")
    text = print_seq(seq)
    pi = next(
        s
        for f in seq.functions.values()
        for s in walk(f.body)
        if isinstance(s, Prim) and s.instance == "PickAndPlace/xAxis/PI"
    )
    lines = text.splitlines()
    at = next(
        i
        for i, line in enumerate(lines)
        if "prim std.PI" in line and "(PickAndPlace/xAxis/PI)" in line
    )
    # the instance's comment line, just before its body, names the block
    assert lines[at - 1].endswith(f"  @{ref_text(pi.ref)}"), lines[at - 1]
    assert "  @" in text and "  @" not in print_seq(seq, refs=False)


def _last_ref_before(lines: list[str], at: int, refs: set[str], pattern: re.Pattern[str]) -> str:
    for line in reversed(lines[:at]):
        m = pattern.fullmatch(line.strip())
        if m and m.group(1) in refs:
            return m.group(1)
    raise AssertionError(f"no provenance comment before line {at}")


@pytest.mark.parametrize(
    ("language", "main", "pattern"),
    [
        ("python", "program.py", re.compile(r"# (.*)")),
        ("c", "program.c", re.compile(r"/\* (.*) \*/")),
    ],
)
def test_a_generated_primitive_body_names_its_block(
    language: str, main: str, pattern: re.Pattern[str]
) -> None:
    doc = blocks.load(ROOT / "examples" / "pick_and_place.json")
    compiled = compile_program(doc, language=language)
    seq = compiled.mapped.seq
    refs = {ref_text(s.ref) for f in seq.functions.values() for s in walk(f.body)}
    refs |= {ref_text(f.ref) for f in seq.functions.values()}
    lines = compiled.files[main].splitlines()
    prims = [s for f in seq.functions.values() for s in walk(f.body) if isinstance(s, Prim)]
    assert prims
    for p in prims:
        head = f"{p.symbol} {p.instance}"
        rows = [
            i
            for i, line in enumerate(lines)
            if (m := pattern.fullmatch(line.strip())) and m.group(1).startswith(head)
        ]
        assert rows, head
        for i in rows:
            assert _last_ref_before(lines, i, refs, pattern) == ref_text(p.ref), (head, i)
    # without provenance: no comment names an element
    bare = compile_program(doc, language=language, provenance=False).files[main].splitlines()
    named = [line for line in bare if (m := pattern.fullmatch(line.strip())) and m.group(1) in refs]
    assert named == []


def condition_error() -> tuple[blocks.Document, str, str]:
    """A case whose condition divides by zero: the program ends with that error, raised
    by the case node (not by the program's part)."""
    p = Drawing()
    p.var("x", "REAL", 0.0)
    s = p.start()
    q, (b,) = p.case("1.0 / x > 0.0")
    p.flow(s, "out", q)
    p.flow(q, b, p.terminal("done"))
    p.flow(q, "else", p.terminal("done"))
    doc = program("Cond", p)
    assert [d.format() for d in blocks.check(doc) if d.severity == "error"] == []
    return doc, q, b


def test_a_run_time_error_in_a_condition_names_its_node_in_python() -> None:
    doc, q, b = condition_error()
    r = simulate(doc, {"object": None, "duration": 0.01})
    err = r.outcome["error"]
    assert r.outcome["event"] == "error" and err["code"] == "div_by_zero"
    assert err["element"] == f"Cond:{q}@0-7"  # the case node, the span of 1.0 / x
    assert err["ref"].endswith(f":{q}.{b}")  # the case node's branch


def test_a_run_time_error_names_its_element_in_both_languages(
    tmp_path: Path, c_toolchain: None
) -> None:
    doc, q, b = condition_error()
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({"name": "s", "object": None, "duration": 0.01}))
    seq = compile_program(doc).mapped.seq
    site = next(e for e in seq.errors if e.code == "div_by_zero")
    assert site.element == f"Cond:{q}@0-7" and site.ref is not None
    assert (site.ref.element, site.ref.port) == (q, b)
    for language in ("python", "c"):
        out = run(doc, scenario, language=language).outcome
        assert out["event"] == "error", language
        assert (out["error"]["code"], out["error"]["element"]) == ("div_by_zero", site.element)
        assert out["error"]["ref"] == ref_text(site.ref), language
