"""Causality (K codes): cycles of data triggering, instantaneous loops."""

from __future__ import annotations

from flowlib import (
    Join,
    drawing,
    found,
    good_program,
    of,
    program,
    run,
    standard_drawing,
)

from blocks import Diagnostic
from blocks._check import _causality, _flow
from blocks.build import Condition, Drawing
from blocks.model import Document


def causality(doc: Document) -> list[Diagnostic]:
    return run(doc, _causality)


def related(d: Diagnostic) -> list[str | None]:
    return [r.element for r in d.related]


def test_good_program_has_no_diagnostics() -> None:
    assert causality(good_program()) == []


# ---- data triggering -----------------------------------------------------------------


def triggered_program(dr: Drawing) -> Document:
    dr.start(id="start")
    dr.action("f", "g", id="afg")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "afg")
    dr.flow("afg", "done", "t-done")
    dr.flow("afg", "g.failed", "t-done", id="failed")
    return program(dr)


def test_cycle_of_direct_connections() -> None:
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.conn("f.y", "g.a", id="w1")
    dr.conn("g.z", "f.x", id="w2")
    (d,) = causality(triggered_program(dr))
    assert (d.code, d.ref.element) == ("K001", "f")
    assert d.ref.view == "df"
    assert related(d) == ["f", "w1", "g", "w2"]


def test_instance_feeding_itself() -> None:
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.conn("f.y", "f.x", id="w1")
    (d,) = causality(triggered_program(dr))
    assert (d.code, d.ref.element) == ("K001", "f")
    assert related(d) == ["f", "w1"]


def test_a_variable_breaks_the_cycle() -> None:
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.var("v", id="v")
    dr.conn("f.y", "g.a", id="w1")
    dr.conn("g.z", "v", id="w2")
    dr.conn("v", "f.x", id="w3")
    assert causality(triggered_program(dr)) == []


# ---- instantaneous loops -------------------------------------------------------------


def test_loop_of_primitive_actions_through_a_case() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af")
    dr.action("g", id="ag")
    dr.case("flag", id="c", ids=["b1"])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "ag")
    dr.flow("ag", "done", "c")
    dr.flow("ag", "failed", "t-done")
    dr.flow("c", "b1", "af")
    dr.flow("c", "else", "t-done")
    (d,) = causality(program(dr))
    assert (d.code, d.ref.element) == ("K002", "af")
    assert related(d) == ["af", "ag", "c"]
    assert run(program(dr), _flow) == []  # structurally fine: only causality objects


def wait_loop(*conditions: str) -> Document:
    """start → af → wait(conditions) → af; a timer `tm` (1 s) is in the view."""
    dr = standard_drawing()
    dr.start(id="start")
    dr.timer("1.0", id="tm")
    dr.action("f", id="af")
    conds: list[Condition] = [(None, "tm") if c == "timer" else c for c in conditions]
    dr.wait(*conds, id="w", ids=[f"c{k}" for k in range(len(conditions))])
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "w")
    for k in range(len(conditions)):
        dr.flow("w", f"c{k}", "af")
    return program(dr)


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
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("h", id="ah")
    dr.case("flag", id="c", ids=["b1"])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "ah")
    dr.flow("ah", "done", "c")
    dr.flow("c", "b1", "ah")
    dr.flow("c", "else", "t-done")
    assert causality(program(dr)) == []


def test_error_of_a_primitive_action_can_loop() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "t-done")
    dr.flow("af", "error", "af")
    (d,) = causality(program(dr))
    assert (d.code, d.ref.element) == ("K002", "af")
    assert related(d) == ["af"]


def test_boolean_external_event_of_a_durative_action_can_loop() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.timer("1.0", id="tm")
    dr.action(
        "h",
        id="ah",
        external=[dr.external("stop", condition="flag"), dr.external("late", source="tm")],
    )
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "ah")
    dr.flow("ah", "done", "t-done")
    dr.flow("ah", "late", "ah")
    assert causality(program(dr)) == []  # the timer's event takes time
    dr.flow("ah", "stop", "ah")
    (d,) = causality(program(dr))
    assert (d.code, d.ref.element) == ("K002", "ah")
    assert related(d) == ["ah"]


def test_expression_evaluator_is_instantaneous() -> None:
    dr = standard_drawing()
    dr.inst("e", "Expr", id="e")
    dr.start(id="start")
    dr.action("e", id="ae")
    dr.case("flag", id="c", ids=["b1"])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "ae")
    dr.flow("ae", "done", "c")
    dr.flow("c", "b1", "ae")
    dr.flow("c", "else", "t-done")
    (d,) = causality(program(dr))
    assert related(d) == ["ae", "c"]


def parallel_loop(join: Join, second_path_waits: bool) -> Document:
    """start → af → parallel(join){ [s1 → e1] ∥ [s2 → (wait timer →) e2] } → done → af."""
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af")
    dr.parallel(join, id="p", ids=["p1", "p2"])
    dr.start(id="s1", scope="p1")
    dr.end(id="e1", scope="p1")
    dr.start(id="s2", scope="p2")
    dr.end(id="e2", scope="p2")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "p")
    dr.flow("s1", "out", "e1")
    if second_path_waits:
        dr.timer("0.5", id="tm", scope="p2")
        dr.wait((None, "tm"), id="w2", ids=["c1"], scope="p2")
        dr.flow("s2", "out", "w2")
        dr.flow("w2", "c1", "e2")
    else:
        dr.flow("s2", "out", "e2")
    dr.flow("p", "done", "af")
    return program(dr)


def test_parallel_block_that_ends_at_once_does_not_break_the_loop() -> None:
    cases: list[tuple[Join, bool]] = [("all", False), ("first", False), ("first", True)]
    for join, waits in cases:
        (d,) = causality(parallel_loop(join, waits))
        assert (d.code, d.ref.element) == ("K002", "af"), (join, waits)
        assert related(d) == ["af", "p"]


def test_parallel_block_joining_all_with_a_waiting_path_breaks_the_loop() -> None:
    assert causality(parallel_loop("all", True)) == []


def test_loop_inside_a_path() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.parallel("all", id="p", ids=["p1"])
    dr.start(id="s1", scope="p1")
    dr.action("f", id="af", scope="p1")
    dr.case("flag", id="c", ids=["b1"], scope="p1")
    dr.end(id="e1", scope="p1")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "p")
    dr.flow("s1", "out", "af")
    dr.flow("af", "done", "c")
    dr.flow("c", "b1", "af")
    dr.flow("c", "else", "e1")
    dr.flow("p", "done", "t-done")
    diags = causality(program(dr))
    assert found(diags) == {("K002", "af")}
    assert related(next(of(diags, "K002"))) == ["af", "c"]


def test_source_driven_loop_goes_back_to_waiting() -> None:
    # A periodic loop: each timer event runs af once; its unconnected event waits again.
    dr = standard_drawing()
    dr.start(id="start")
    dr.timer("0.02", id="tm")
    dr.action("f", id="af")
    dr.wait("NOW() > 1.0", id="w", ids=["c1"])
    dr.terminal("done", id="t-done")
    dr.flow("tm", "event", "af")
    dr.flow("start", "out", "w")
    dr.flow("w", "c1", "t-done")
    assert causality(program(dr)) == []
    assert run(program(dr), _flow) == []
