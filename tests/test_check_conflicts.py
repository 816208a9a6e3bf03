"""Write conflicts (W codes)."""

from __future__ import annotations

from flowlib import CF, DF, Join, good_program, program, run

from blocks import Diagnostic
from blocks._check import _conflicts, _flow
from blocks.model import Document


def conflicts(doc: Document) -> list[Diagnostic]:
    return run(doc, _conflicts)


def related(d: Diagnostic) -> list[tuple[str | None, str | None]]:
    return [(r.view, r.element) for r in d.related]


def two_writers(sink_f: str, sink_g: str) -> DF:
    """f.y → sink_f, g.z → sink_g; variables v, w; device d (fields pos, vec[3])."""
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.var("v")
    df.var("w")
    df.dev("d")
    df.wire("wf", "f.y", sink_f)
    df.wire("wg", "g.z", sink_g)
    return df


def in_parallel(df: DF, join: Join = "all", nested: bool = False) -> Document:
    """start → parallel(join){ [af] ∥ [ag] } → done; with `nested`, af sits in a
    parallel block inside the first path."""
    cf = CF()
    cf.start()
    cf.par("p", "p1", "p2", join=join)
    cf.start("s1", scope="p1")
    cf.end("e1", scope="p1")
    if nested:
        cf.par("q", "q1", scope="p1")
        cf.start("sq", scope="q1")
        cf.act("af", "f", scope="q1")
        cf.end("eq", scope="q1")
        cf.link("s1", "out", "q")
        cf.link("sq", "out", "af")
        cf.link("af", "done", "eq")
        cf.link("q", "done", "e1")
    else:
        cf.act("af", "f", scope="p1")
        cf.link("s1", "out", "af")
        cf.link("af", "done", "e1")
    cf.start("s2", scope="p2")
    cf.act("ag", "g", scope="p2")
    cf.end("e2", scope="p2")
    cf.term("t-done")
    cf.link("start", "out", "p")
    cf.link("s2", "out", "ag")
    cf.link("ag", "done", "e2")
    cf.link("ag", "failed", "e2", id="ag-failed")
    cf.link("p", "done", "t-done")
    return program(cf, df)


def in_sequence(df: DF) -> Document:
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.act("ag", "g")
    cf.term("t-done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "ag")
    cf.link("ag", "done", "t-done")
    cf.link("ag", "failed", "t-done", id="ag-failed")
    return program(cf, df)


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
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.var("v")
    df.var("w")
    df.wire("wf", "f.y", "g.a", write_f)
    df.wire("wg", "g.z", write_g)
    cf = CF()
    cf.start()
    cf.act("afg", "f", "g")
    cf.term("t-done")
    cf.link("start", "out", "afg")
    cf.link("afg", "done", "t-done")
    cf.link("afg", "g.failed", "t-done", id="failed")
    return program(cf, df)


def test_two_instances_of_one_data_triggered_set_writing_one_variable() -> None:
    (d,) = conflicts(triggered("v", "v"))
    assert (d.code, d.ref.view, d.ref.element) == ("W002", "df", "f")
    assert related(d) == [("df", "g"), ("df", "wf"), ("df", "wg"), ("df", "v")]


def test_data_triggered_set_writing_different_variables() -> None:
    assert conflicts(triggered("v", "w")) == []
    assert run(triggered("v", "w"), _flow) == []
