"""Write conflicts (W codes)."""

from __future__ import annotations

from flowlib import Join, drawing, good_program, program, run

from blocks import Diagnostic
from blocks._check import _conflicts, _flow
from blocks.build import Drawing
from blocks.model import Document


def conflicts(doc: Document) -> list[Diagnostic]:
    return run(doc, _conflicts)


def related(d: Diagnostic) -> list[tuple[str | None, str | None]]:
    return [(r.view, r.element) for r in d.related]


def two_writers(sink_f: str, sink_g: str) -> Drawing:
    """f.y → sink_f, g.z → sink_g; variables v, w; device d (fields pos, vec[3])."""
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.var("v", id="v")
    dr.var("w", id="w")
    dr.device("d", "Dev", id="d", used=False)
    dr.conn("f.y", sink_f, id="wf")
    dr.conn("g.z", sink_g, id="wg")
    return dr


def in_parallel(dr: Drawing, join: Join = "all", nested: bool = False) -> Document:
    """start → parallel(join){ [af] ∥ [ag] } → done; with `nested`, af sits in a
    parallel block inside the first path."""
    dr.start(id="start")
    dr.parallel(join, id="p", ids=["p1", "p2"])
    dr.start(id="s1", scope="p1")
    dr.end(id="e1", scope="p1")
    if nested:
        dr.parallel("all", id="q", ids=["q1"], scope="p1")
        dr.start(id="sq", scope="q1")
        dr.action("f", id="af", scope="q1")
        dr.end(id="eq", scope="q1")
        dr.flow("s1", "out", "q")
        dr.flow("sq", "out", "af")
        dr.flow("af", "done", "eq")
        dr.flow("q", "done", "e1")
    else:
        dr.action("f", id="af", scope="p1")
        dr.flow("s1", "out", "af")
        dr.flow("af", "done", "e1")
    dr.start(id="s2", scope="p2")
    dr.action("g", id="ag", scope="p2")
    dr.end(id="e2", scope="p2")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "p")
    dr.flow("s2", "out", "ag")
    dr.flow("ag", "done", "e2")
    dr.flow("ag", "failed", "e2", id="ag-failed")
    dr.flow("p", "done", "t-done")
    return program(dr)


def in_sequence(dr: Drawing) -> Document:
    dr.start(id="start")
    dr.action("f", id="af")
    dr.action("g", id="ag")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "ag")
    dr.flow("ag", "done", "t-done")
    dr.flow("ag", "failed", "t-done", id="ag-failed")
    return program(dr)


def test_good_program_has_no_diagnostics() -> None:
    assert conflicts(good_program()) == []


def test_the_test_documents_are_otherwise_correct() -> None:
    assert run(in_parallel(two_writers("v", "v")), _flow) == []
    assert run(in_parallel(two_writers("v", "v"), nested=True), _flow) == []


def test_parallel_paths_writing_one_variable() -> None:
    for join in ("all", "first"):
        (d,) = conflicts(in_parallel(two_writers("v", "v"), join))
        assert (d.code, d.ref.view, d.ref.element) == ("W001", "cf", "af")
        assert related(d) == [("cf", "ag"), ("df", "wf"), ("df", "wg"), ("df", "v")]


def test_parallel_paths_writing_different_variables() -> None:
    assert conflicts(in_parallel(two_writers("v", "w"))) == []


def test_overlapping_parts_of_a_device_field() -> None:
    (d,) = conflicts(in_parallel(two_writers("d.vec.1", "d.vec")))
    assert (d.code, d.ref.element) == ("W001", "af")
    assert related(d)[-1] == ("df", "d")
    assert len(conflicts(in_parallel(two_writers("d.vec.1", "d.vec.1")))) == 1


def test_disjoint_parts_of_a_device() -> None:
    assert conflicts(in_parallel(two_writers("d.vec.1", "d.vec.2"))) == []
    assert conflicts(in_parallel(two_writers("d.pos", "d.vec"))) == []


def test_writers_in_nested_blocks_are_still_concurrent() -> None:
    (d,) = conflicts(in_parallel(two_writers("v", "v"), nested=True))
    assert (d.code, d.ref.element) == ("W001", "af")


def test_writers_in_sequence_do_not_conflict() -> None:
    assert conflicts(in_sequence(two_writers("v", "v"))) == []


def triggered(write_f: str, write_g: str) -> Document:
    """f → g data-triggered (`wf`: f.y → g.a and write_f); `wg`: g.z → write_g."""
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.var("v", id="v")
    dr.var("w", id="w")
    dr.conn("f.y", "g.a", write_f, id="wf")
    dr.conn("g.z", write_g, id="wg")
    dr.start(id="start")
    dr.action("f", "g", id="afg")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "afg")
    dr.flow("afg", "done", "t-done")
    dr.flow("afg", "g.failed", "t-done", id="failed")
    return program(dr)


def test_two_instances_of_one_data_triggered_set_writing_one_variable() -> None:
    (d,) = conflicts(triggered("v", "v"))
    assert (d.code, d.ref.view, d.ref.element) == ("W002", "df", "f")
    assert related(d) == [("df", "g"), ("df", "wf"), ("df", "wg"), ("df", "v")]


def test_data_triggered_set_writing_different_variables() -> None:
    assert conflicts(triggered("v", "w")) == []
    assert run(triggered("v", "w"), _flow) == []
