"""Causality (K codes): cycles of data triggering, instantaneous loops."""

from __future__ import annotations

from flowlib import (
    CF,
    DF,
    Join,
    cond,
    ext,
    found,
    good_program,
    of,
    program,
    run,
    standard_dataflow,
)

from blocks import Diagnostic
from blocks._check import _causality, _flow
from blocks.model import Document


def causality(doc: Document) -> list[Diagnostic]:
    return run(doc, _causality)


def related(d: Diagnostic) -> list[str | None]:
    return [r.element for r in d.related]


def test_good_program_has_no_diagnostics() -> None:
    assert causality(good_program()) == []


# ---- data triggering -----------------------------------------------------------------


def triggered_program(df: DF) -> Document:
    cf = CF()
    cf.start()
    cf.act("afg", "f", "g")
    cf.term("t-done")
    cf.link("start", "out", "afg")
    cf.link("afg", "done", "t-done")
    cf.link("afg", "g.failed", "t-done", id="failed")
    return program(cf, df)


def test_cycle_of_direct_connections() -> None:
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.wire("w1", "f.y", "g.a")
    df.wire("w2", "g.z", "f.x")
    (d,) = causality(triggered_program(df))
    assert (d.code, d.ref.element) == ("K001", "f")
    assert d.ref.view == "df"
    assert related(d) == ["f", "w1", "g", "w2"]


def test_instance_feeding_itself() -> None:
    df = DF()
    df.inst("f", "F")
    df.wire("w1", "f.y", "f.x")
    (d,) = causality(triggered_program(df))
    assert (d.code, d.ref.element) == ("K001", "f")
    assert related(d) == ["f", "w1"]


def test_a_variable_breaks_the_cycle() -> None:
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.var("v")
    df.wire("w1", "f.y", "g.a")
    df.wire("w2", "g.z", "v")
    df.wire("w3", "v", "f.x")
    assert causality(triggered_program(df)) == []


# ---- instantaneous loops -------------------------------------------------------------


def test_loop_of_primitive_actions_through_a_case() -> None:
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.act("ag", "g")
    cf.case("c", {"b1": "flag"})
    cf.term("t-done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "ag")
    cf.link("ag", "done", "c")
    cf.link("ag", "failed", "t-done")
    cf.link("c", "b1", "af")
    cf.link("c", "else", "t-done")
    (d,) = causality(program(cf))
    assert (d.code, d.ref.element) == ("K002", "af")
    assert related(d) == ["af", "ag", "c"]
    assert run(program(cf), _flow) == []  # structurally fine: only causality objects


def wait_loop(*conditions: str) -> Document:
    """start → af → wait(conditions) → af; a timer `tm` (1 s) is in the view."""
    cf = CF()
    cf.start()
    cf.timer("tm", "1.0")
    cf.act("af", "f")
    conds = [
        cond(f"c{k}", source="tm") if c == "timer" else cond(f"c{k}", condition=c)
        for k, c in enumerate(conditions)
    ]
    cf.wait("w", *conds)
    cf.link("start", "out", "af")
    cf.link("af", "done", "w")
    for k in range(len(conditions)):
        cf.link("w", f"c{k}", "af")
    return program(cf)


def test_wait_on_a_timer_breaks_the_loop() -> None:
    assert causality(wait_loop("timer")) == []


def test_wait_on_a_boolean_condition_does_not_break_the_loop() -> None:
    (d,) = causality(wait_loop("v > 1.0"))
    assert (d.code, d.ref.element) == ("K002", "af")
    assert related(d) == ["af", "w"]


def test_wait_with_a_timer_and_a_boolean_condition_is_a_loop_through_the_boolean() -> None:
    (d,) = causality(wait_loop("timer", "flag"))
    assert related(d) == ["af", "w"]


def test_composite_function_action_is_durative() -> None:
    cf = CF()
    cf.start()
    cf.act("ah", "h")
    cf.case("c", {"b1": "flag"})
    cf.term("t-done")
    cf.link("start", "out", "ah")
    cf.link("ah", "done", "c")
    cf.link("c", "b1", "ah")
    cf.link("c", "else", "t-done")
    assert causality(program(cf)) == []


def test_error_of_a_primitive_action_can_loop() -> None:
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.term("t-done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "t-done")
    cf.link("af", "error", "af")
    (d,) = causality(program(cf))
    assert (d.code, d.ref.element) == ("K002", "af")
    assert related(d) == ["af"]


def test_boolean_external_event_of_a_durative_action_can_loop() -> None:
    cf = CF()
    cf.start()
    cf.timer("tm", "1.0")
    cf.act("ah", "h", external=[ext("stop", condition="flag"), ext("late", source="tm")])
    cf.term("t-done")
    cf.link("start", "out", "ah")
    cf.link("ah", "done", "t-done")
    cf.link("ah", "late", "ah")
    assert causality(program(cf)) == []  # the timer's event takes time
    cf.link("ah", "stop", "ah")
    (d,) = causality(program(cf))
    assert (d.code, d.ref.element) == ("K002", "ah")
    assert related(d) == ["ah"]


def test_expression_evaluator_is_instantaneous() -> None:
    df = standard_dataflow()
    df.inst("e", "Expr")
    cf = CF()
    cf.start()
    cf.act("ae", "e")
    cf.case("c", {"b1": "flag"})
    cf.term("t-done")
    cf.link("start", "out", "ae")
    cf.link("ae", "done", "c")
    cf.link("c", "b1", "ae")
    cf.link("c", "else", "t-done")
    (d,) = causality(program(cf, df))
    assert related(d) == ["ae", "c"]


def parallel_loop(join: Join, second_path_waits: bool) -> Document:
    """start → af → parallel(join){ [s1 → e1] ∥ [s2 → (wait timer →) e2] } → done → af."""
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.par("p", "p1", "p2", join=join)
    cf.start("s1", scope="p1")
    cf.end("e1", scope="p1")
    cf.start("s2", scope="p2")
    cf.end("e2", scope="p2")
    cf.link("start", "out", "af")
    cf.link("af", "done", "p")
    cf.link("s1", "out", "e1")
    if second_path_waits:
        cf.timer("tm", "0.5", scope="p2")
        cf.wait("w2", cond("c1", source="tm"), scope="p2")
        cf.link("s2", "out", "w2")
        cf.link("w2", "c1", "e2")
    else:
        cf.link("s2", "out", "e2")
    cf.link("p", "done", "af")
    return program(cf)


def test_parallel_block_that_ends_at_once_does_not_break_the_loop() -> None:
    cases: list[tuple[Join, bool]] = [("all", False), ("first", False), ("first", True)]
    for join, waits in cases:
        (d,) = causality(parallel_loop(join, waits))
        assert (d.code, d.ref.element) == ("K002", "af"), (join, waits)
        assert related(d) == ["af", "p"]


def test_parallel_block_joining_all_with_a_waiting_path_breaks_the_loop() -> None:
    assert causality(parallel_loop("all", True)) == []


def test_loop_inside_a_path() -> None:
    cf = CF()
    cf.start()
    cf.par("p", "p1")
    cf.start("s1", scope="p1")
    cf.act("af", "f", scope="p1")
    cf.case("c", {"b1": "flag"}, scope="p1")
    cf.end("e1", scope="p1")
    cf.term("t-done")
    cf.link("start", "out", "p")
    cf.link("s1", "out", "af")
    cf.link("af", "done", "c")
    cf.link("c", "b1", "af")
    cf.link("c", "else", "e1")
    cf.link("p", "done", "t-done")
    diags = causality(program(cf))
    assert found(diags) == {("K002", "af")}
    assert related(next(of(diags, "K002"))) == ["af", "c"]


def test_source_driven_loop_goes_back_to_waiting() -> None:
    # A periodic loop: each timer event runs af once; its unconnected event waits again.
    cf = CF()
    cf.start()
    cf.timer("tm", "0.02")
    cf.act("af", "f")
    cf.wait("w", cond("c1", condition="NOW() > 1.0"))
    cf.term("t-done")
    cf.link("tm", "event", "af")
    cf.link("start", "out", "w")
    cf.link("w", "c1", "t-done")
    assert causality(program(cf)) == []
    assert run(program(cf), _flow) == []
