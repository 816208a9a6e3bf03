"""The execution semantics of docs/language.md §9 as the generated Python code has it: timers, the
order of a reaction, the commit between threads, errors and their propagation, external
events, overruns, interrupts, data-triggered sets, expressions as the reference
evaluator computes them."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from codegenlib import PICK, simulate

import blocks
from blocks import expr as ex
from blocks.build import Drawing, program
from blocks.model import ExternalEvent

NOOBJ = {"object": None, "duration": 1.0}


def ok(doc: blocks.Document) -> blocks.Document:
    assert [d.format() for d in blocks.check(doc) if d.severity == "error"] == []
    return doc


def counter(p: Drawing, name: str = "n") -> tuple[str, str]:
    n = p.var(name, "INTEGER")
    inc = p.expr(f"Inc_{name}", [("x", "INTEGER")], [("y", "INTEGER", "x + 1")])
    p.conn((n,), (inc, "x"))
    p.conn((inc, "y"), (n,))
    return n, inc


def test_timer_fires_on_its_grid_and_a_reaction_runs_sources_before_the_main_flow() -> None:
    p = Drawing()
    _n, inc = counter(p)
    s = p.start()
    w, (c,) = p.wait(("n >= 5", None))
    p.flow(s, "out", w)
    p.flow(w, c, p.terminal("done"))
    t = p.timer("0.01")
    p.flow(t, "event", p.action(inc))
    r = simulate(ok(program("Count", p)), NOOBJ)
    n = r.trace["Count.n"]
    # fires at t = 0, 10, 20 ... ms (phase 0, period 10 ticks)
    assert [int(k) for k in range(len(n)) if k == 0 or n[k] != n[k - 1]] == [0, 10, 20, 30, 40]
    # the wait sees the new value in the same tick: the same thread reads its own writes
    assert r.outcome["event"] == "done" and r.outcome["end_tick"] == 40


def test_timer_phase() -> None:
    p = Drawing()
    _n, inc = counter(p)
    s = p.start()
    w, (c,) = p.wait(("n >= 2", None))
    p.flow(s, "out", w)
    p.flow(w, c, p.terminal("done"))
    p.flow(p.timer("0.01", "0.003"), "event", p.action(inc))
    r = simulate(ok(program("Phase", p)), NOOBJ)
    n = r.trace["Phase.n"]
    assert [k for k in range(1, len(n)) if n[k] != n[k - 1]] == [3, 13]


def test_other_threads_see_a_write_at_the_next_tick_and_join_first_aborts() -> None:
    p = Drawing()
    _n, inc = counter(p)
    s = p.start()
    par, (pa, pb) = p.parallel("first", "a", "b")
    p.flow(s, "out", par)
    p.flow(par, "done", p.terminal("done"))
    p.start(scope=pa)
    p.flow(p.timer("0.01", scope=pa), "event", p.action(inc, scope=pa))
    sb = p.start(scope=pb)
    w, (c,) = p.wait(("n >= 3", None), scope=pb)
    p.flow(sb, "out", w)
    p.flow(w, c, p.end(scope=pb))
    r = simulate(ok(program("Par", p)), NOOBJ)
    ev = r.events()
    # paths start at the commit of tick 0 (they react from tick 1: timer at 10, 20, 30);
    # path b reads n as committed at the end of the previous tick: it sees 3 at tick 31;
    # the block joins (first) at the next tick and path a is aborted
    assert (31, "Par:w15.w15.0") in ev and (32, "Par:par6.done") in ev
    assert r.outcome["end_tick"] == 32
    assert r.trace["thread:Par/a"][-1] == 3  # aborted
    assert r.trace["thread:Par/b"][-1] == 2  # ended


def test_join_all_waits_for_every_path() -> None:
    p = Drawing()
    s = p.start()
    par, (pa, pb) = p.parallel("all", "a", "b")
    p.flow(s, "out", par)
    p.flow(par, "done", p.terminal("done"))
    for path, t in ((pa, "NOW() >= 0.01"), (pb, "NOW() >= 0.05")):
        sp = p.start(scope=path)
        w, (c,) = p.wait((t, None), scope=path)
        p.flow(sp, "out", w)
        p.flow(w, c, p.end(scope=path))
    r = simulate(ok(program("All", p)), NOOBJ)
    assert r.outcome["event"] == "done" and r.outcome["end_tick"] == 51


def division(handled: bool) -> blocks.Document:
    p = Drawing()
    z = p.const("REAL", 0.0)
    dv = p.expr("Div", [("x", "REAL")], [("y", "REAL", "1.0 / x")])
    v = p.var("v")
    p.conn((z,), (dv, "x"))
    p.conn((dv, "y"), (v,))
    s = p.start()
    a = p.action(dv)
    p.flow(s, "out", a)
    p.flow(a, "done", p.terminal("done"))
    if handled:
        p.flow(a, "error", p.terminal("done"))
    return ok(program("Div", p))


def test_an_unhandled_run_time_error_ends_the_program_with_its_code_element_and_tick() -> None:
    r = simulate(division(False), NOOBJ)
    err = r.outcome["error"]
    assert r.outcome["event"] == "error"
    assert (
        err["code"] == "div_by_zero" and err["element"].startswith("Div/Div") and err["tick"] == 0
    )


def test_a_connected_error_port_handles_the_error() -> None:
    r = simulate(division(True), NOOBJ)
    assert r.outcome["event"] == "done" and r.outcome["error"] is None


def move_program(name: str, external: bool) -> blocks.Document:
    p = Drawing()
    g = p.const("ARRAY 1 OF REAL", [1.0])
    pos = p.var("pos", "ARRAY 1 OF REAL")
    mv = p.inst("M", "std.Move")
    p.conn((g,), (mv, "goal"))
    p.conn((mv, "pos"), (pos,))
    s = p.start()
    ext = [ExternalEvent(id="x1", name="late", condition="NOW() >= 0.1")] if external else []
    a = p.action(mv, external=ext)
    p.flow(s, "out", a)
    p.flow(a, "done", p.terminal("done" if not external else "error"))
    if external:
        p.flow(a, "late", p.terminal("done"))
    return ok(program(name, p))


def test_a_move_streams_set_points_along_a_trapezoid_and_ends_done() -> None:
    r = simulate(move_program("Mv", False), {"object": None, "duration": 15.0})
    pos = r.trace["Mv.pos[0]"]
    assert r.outcome["event"] == "done"
    assert pos[-1] == pytest.approx(1.0)
    steps = [k for k in range(1, len(pos)) if pos[k] != pos[k - 1]]
    assert all((k % 20) == 0 for k in steps)  # every T_move = 20 ms
    v = [(pos[b] - pos[a]) / ((b - a) * 0.001) for a, b in itertools.pairwise(steps)]
    assert max(v) == pytest.approx(0.1, rel=1e-6)  # v_max
    dv = [(v[i + 1] - v[i]) / 0.02 for i in range(len(v) - 1)]
    assert max(abs(x) for x in dv) <= 0.5 + 1e-9  # a_max


def test_an_external_event_aborts_a_running_action_and_its_paths() -> None:
    r = simulate(move_program("Ext", True), NOOBJ)
    assert r.outcome["event"] == "done" and r.outcome["end_tick"] == 100
    assert (100, "Ext:a7.late") in r.events()
    assert r.trace["thread:Ext/M/run"][-1] == 3  # aborted


def test_a_timer_firing_while_its_action_still_runs_is_an_overrun() -> None:
    p = Drawing()
    g = p.const("ARRAY 1 OF REAL", [1.0])
    pos = p.var("pos", "ARRAY 1 OF REAL")
    mv = p.inst("M", "std.Move")
    p.conn((g,), (mv, "goal"))
    p.conn((mv, "pos"), (pos,))
    s = p.start()
    w, (c,) = p.wait(("NOW() > 0.5", None))
    p.flow(s, "out", w)
    p.flow(w, c, p.terminal("done"))
    a = p.action(mv)
    p.flow(p.timer("0.005"), "event", a)
    r = simulate(ok(program("Over", p)), NOOBJ)
    assert r.outcome["event"] == "error"
    assert r.outcome["error"]["code"] == "overrun" and r.outcome["error"]["tick"] == 5
    assert r.outcome["error"]["element"] == f"Over:{a}"


def test_interrupt_case_and_a_data_triggered_set_in_topological_order() -> None:
    p = Drawing()
    n, inc = counter(p)
    flag = p.var("flag", "BOOLEAN")
    out = p.var("out", "INTEGER")
    setf = p.expr("SetF", [], [("y", "BOOLEAN", "TRUE")])
    p.conn((setf, "y"), (flag,))
    a1 = p.expr("A1", [("x", "INTEGER")], [("y", "INTEGER", "x * 10")])
    a2 = p.expr("A2", [("x", "INTEGER")], [("y", "INTEGER", "x + 7")])
    p.conn((n,), (a1, "x"))
    p.conn((a1, "y"), (a2, "x"))
    p.conn((a2, "y"), (out,))
    s = p.start()
    w, (c,) = p.wait(("flag", None))
    cs, (b0, b1) = p.case("n > 100", "n >= 3")
    aset = p.action(a2, a1)  # drawn in the other order: run as A1 then A2
    p.flow(s, "out", w)
    p.flow(w, c, cs)
    p.flow(cs, b0, p.terminal("error"))
    p.flow(cs, b1, aset)
    p.flow(cs, "else", p.terminal("error"))
    p.flow(aset, "done", p.terminal("done"))
    p.flow(p.timer("0.01"), "event", p.action(inc))
    p.flow(p.interrupt("n >= 3"), "event", p.action(setf))
    r = simulate(ok(program("Misc", p)), NOOBJ)
    # n reaches 3 at tick 20; the interrupt's condition is sampled when the sources fire
    # (before the timer's action runs), so its rising edge is seen at tick 21
    assert r.outcome["event"] == "done" and r.outcome["end_tick"] == 21
    assert int(r.trace["Misc.out"][-1]) == 37


def test_a_wait_on_an_event_source_is_never_satisfied_on_entry() -> None:
    p = Drawing()
    t = p.timer("0.01")
    s = p.start()
    w, (c,) = p.wait((None, t))
    p.flow(s, "out", w)
    p.flow(w, c, p.terminal("done"))
    r = simulate(ok(program("WaitSrc", p)), NOOBJ)
    assert r.outcome["end_tick"] == 10  # armed at tick 0, whose event is not seen


# ---- expressions -----------------------------------------------------------------------

FORMULAS = [
    ("INTEGER", "a DIV b"),
    ("INTEGER", "a MOD b"),
    ("INTEGER", "(-a) DIV b"),
    ("INTEGER", "(-a) MOD b"),
    ("INTEGER", "a DIV (-b)"),
    ("INTEGER", "a MOD (-b)"),
    ("INTEGER", "a * b - 3"),
    ("INTEGER", "ABS(b - a)"),
    ("INTEGER", "MIN(a, b) + MAX(a, b)"),
    ("INTEGER", "LIMIT(a, 0, b)"),
    ("INTEGER", "TRUNC(x * 10.0)"),
    ("INTEGER", "TRUNC(-x)"),
    ("REAL", "x / y"),
    ("REAL", "SQRT(x) + LN(y) + EXP(x)"),
    ("REAL", "SIN(x) * COS(y) - TAN(x)"),
    ("REAL", "ATAN2(y, x)"),
    ("REAL", "FLOAT(a) * 0.5 + x"),
    ("REAL", "LIMIT(x, y, 1.0)"),
    ("BOOLEAN", "(a > b) OR (x <= y) AND NOT (a = 7)"),
    ("BOOLEAN", "(x # y) AND (a >= 7)"),
    ("REAL", "NOW() * 2.0"),
]
ERRORS = [
    ("INTEGER", "a DIV (b - b)", "div_by_zero"),
    ("INTEGER", "a MOD (a - a)", "div_by_zero"),
    ("REAL", "x / (y - y)", "div_by_zero"),
    ("INTEGER", "2147483647 + a", "overflow"),
    ("INTEGER", "a * 1000000 * 1000", "overflow"),
    ("INTEGER", "TRUNC(x * 1.0E20)", "overflow"),
    ("REAL", "SQRT(-x)", "domain"),
    ("REAL", "LN(y - y)", "domain"),
]


def expression_program(formulas: list[tuple[str, str]]) -> tuple[blocks.Document, list[str]]:
    """One evaluator per formula, each its own action in sequence; an error goes on to
    the next action too (after setting that formula's error flag)."""
    p = Drawing()
    inputs = [("a", "INTEGER", 7), ("b", "INTEGER", 3), ("x", "REAL", 0.75), ("y", "REAL", 2.5)]
    consts = {n: p.const(t, v) for n, t, v in inputs}
    s = p.start()
    prev, port = s, "out"
    marks: list[str] = []  # error marks of the previous formula: they go on here too
    outs = []
    for i, (t, f) in enumerate(formulas):
        e = p.expr(f"F{i}", [(n, tt) for n, tt, _v in inputs], [("out", t, f)])
        for n, _t, _v in inputs:
            p.conn((consts[n],), (e, n))
        p.conn((e, "out"), (p.var(f"r{i}", t),))
        mark = p.expr(f"M{i}", [], [("y", "BOOLEAN", "TRUE")])
        p.conn((mark, "y"), (p.var(f"e{i}", "BOOLEAN"),))
        a = p.action(e)
        am = p.action(mark)
        p.flow(prev, port, a)
        for m in marks:
            p.flow(m, "done", a)
        p.flow(a, "error", am)
        marks = [am]
        prev, port = a, "done"
        outs.append(f"Ex.r{i}")
    end_node = p.terminal("done")
    p.flow(prev, port, end_node)
    for m in marks:
        p.flow(m, "done", end_node)
    return program("Ex", p), outs


def _reference(t: str, formula: str, now: float = 0.0) -> object:
    env = {"a": 7, "b": 3, "x": 0.75, "y": 2.5}

    def lookup(name: str) -> ex.Symbol | None:
        if name in ("a", "b"):
            return ex.Symbol("input", blocks.types.INTEGER)
        if name in ("x", "y"):
            return ex.Symbol("input", blocks.types.REAL)
        return None

    typed = ex.typecheck(formula, lookup)
    return ex.evaluate(typed, env, now)


def test_expressions_compute_what_the_reference_evaluator_computes() -> None:
    doc, outs = expression_program([(t, f) for t, f in FORMULAS])
    r = simulate(ok(doc), {"object": None, "duration": 0.01})
    assert r.outcome["event"] == "done"
    for (t, f), name in zip(FORMULAS, outs, strict=True):
        got = r.trace[name][0]
        want = _reference(t, f)
        if t == "REAL":
            assert math.isclose(float(got), float(want), rel_tol=0, abs_tol=0) or got == want, f
        else:
            assert got == want, f


@pytest.mark.parametrize(("t", "formula", "code"), ERRORS, ids=[f for _t, f, _c in ERRORS])
def test_run_time_errors_of_expressions(t: str, formula: str, code: str) -> None:
    with pytest.raises(ex.ExprRuntimeError) as info:
        _reference(t, formula)
    assert info.value.code == code
    p = Drawing()
    inputs = [("a", "INTEGER", 7), ("b", "INTEGER", 3), ("x", "REAL", 0.75), ("y", "REAL", 2.5)]
    e = p.expr("F", [(n, tt) for n, tt, _v in inputs], [("out", t, formula)])
    for n, tt, v in inputs:
        p.conn((p.const(tt, v),), (e, n))
    p.conn((e, "out"), (p.var("r", t),))
    s = p.start()
    a = p.action(e)
    p.flow(s, "out", a)
    p.flow(a, "done", p.terminal("done"))
    doc = program("Err", p)
    r = simulate(doc, {"object": None, "duration": 0.01}, check=False)
    assert r.outcome["event"] == "error" and r.outcome["error"]["code"] == code


def test_a_terminal_in_a_path_ends_the_whole_part_and_aborts_its_other_paths() -> None:
    p = Drawing()
    s = p.start()
    par, (pa, pb) = p.parallel("all", "a", "b")
    p.flow(s, "out", par)
    p.flow(par, "done", p.terminal("error"))
    sa = p.start(scope=pa)
    w, (c,) = p.wait(("NOW() >= 0.02", None), scope=pa)
    p.flow(sa, "out", w)
    p.flow(w, c, p.terminal("done", scope=pa))
    sb = p.start(scope=pb)
    w2, (c2,) = p.wait(("NOW() >= 0.5", None), scope=pb)
    p.flow(sb, "out", w2)
    p.flow(w2, c2, p.end(scope=pb))
    r = simulate(ok(program("PT", p)), NOOBJ)
    assert r.outcome["event"] == "done" and r.outcome["end_tick"] == 21
    assert r.trace["thread:PT/b"][-1] == 3


def test_mappings_give_the_same_trace_for_a_small_program() -> None:
    p = Drawing()
    _n, inc = counter(p)
    s = p.start()
    par, (pa, pb) = p.parallel("first", "a", "b")
    p.flow(s, "out", par)
    p.flow(par, "done", p.terminal("done"))
    p.start(scope=pa)
    p.flow(p.timer("0.01", "0.005", scope=pa), "event", p.action(inc, scope=pa))
    sb = p.start(scope=pb)
    w, (c,) = p.wait(("n >= 7", None), scope=pb)
    p.flow(sb, "out", w)
    p.flow(w, c, p.end(scope=pb))
    doc = ok(program("Par2", p))
    base = simulate(doc, NOOBJ).trace
    for mapping in ("single", "multi:2"):
        other = simulate(doc, NOOBJ, mapping=mapping).trace
        for name in base:
            assert np.array_equal(base[name], other[name], equal_nan=True), (mapping, name)


def test_two_threads_writing_one_datum_in_a_tick_is_a_write_conflict_at_the_commit() -> None:
    p = Drawing()
    v = p.var("v")
    w1 = p.expr("One", [], [("y", "REAL", "1.0")])
    w2 = p.expr("Two", [], [("y", "REAL", "2.0")])
    p.conn((w1, "y"), (v,))
    p.conn((w2, "y"), (v,))
    s = p.start()
    par, (pa, pb) = p.parallel("all", "a", "b")
    p.flow(s, "out", par)
    p.flow(par, "done", p.terminal("done"))
    for path, w in ((pa, w1), (pb, w2)):
        p.start(scope=path)
        p.flow(p.timer("0.01", scope=path), "event", p.action(w, scope=path))
    doc = program("W", p)
    assert "W001" in [d.code for d in blocks.check(doc)]  # the checker sees it too
    r = simulate(doc, NOOBJ, check=False)  # ... and so does the commit, whatever the order
    assert r.outcome["event"] == "error"
    assert r.outcome["error"] == {
        "code": "write_conflict",
        "element": "W.v",
        "tick": 10,
        "ref": "W/df:v1",
    }
    assert r.trace["W.v"][10] == 1.0  # the value of the first thread stays


# ---- no command from a faulted value (docs/language.md §9.5) --------------------------

PICK_DOC = blocks.load(PICK)


def _faulted(kind: str, channel: int, at: float, duration: float) -> dict[str, object]:
    return {"faults": [{"kind": kind, "channel": channel, "at": at}], "duration": duration}


def test_the_pi_computes_no_command_from_a_dead_sensor_and_keeps_its_integral() -> None:
    """std.PI (the Servo's loop) reads the y sensor in the tick its death is reported,
    mid-move: the action fails before it writes, so the command and the integral keep the
    values of the last good reading (the dead reading 0.0 would command +500 N)."""
    r = simulate(PICK_DOC, _faulted("sensor_dead", 1, 2.013, 2.1))
    err = r.outcome["error"]
    assert (err["code"], err["element"], err["tick"]) == (
        "sensor_dead",
        "PickAndPlace/yAxis/sensor",
        2020,  # the PI's first release after the fault, on its 20 ms grid
    )
    u = r.trace["PickAndPlace/yAxis/act.u"]
    integ = r.trace["PickAndPlace/yAxis.integ"]
    assert u[2019] > 100.0  # y was moving on its command
    assert u[2020] == u[2019] and integ[2020] == integ[2019]
    assert [e["code"] for e in r.outcome["errors"]] == ["sensor_dead"]


def test_the_servos_hold_takes_no_position_from_a_dead_sensor() -> None:
    """The Servo's Hold (an expression `y = x` on sensor.x) runs once at its start: with
    the x sensor dead from t = 0 it fails, its `done` is never taken, and no PI runs."""
    r = simulate(PICK_DOC, _faulted("sensor_dead", 0, 0.0, 0.2))
    err = r.outcome["error"]
    assert (err["code"], err["element"]) == ("sensor_dead", "PickAndPlace/xAxis/sensor")
    taken = {name for _k, name in r.events()}
    assert "PickAndPlace/xAxis:Servo.a15.done" not in taken  # Hold
    assert "PickAndPlace/yAxis:Servo.a15.done" not in taken  # y starts after x: never
    assert not r.trace["PickAndPlace/xAxis/act.u"].any()
    assert not r.trace["PickAndPlace/xAxis.integ"].any()


def test_a_stuck_sensor_guards_its_readers_once_it_is_detected() -> None:
    """A stuck sensor reads a plausible value until it is found stuck; from the PI's
    first release after that, the PI computes nothing from it."""
    r = simulate(PICK_DOC, _faulted("sensor_stuck", 1, 2.013, 2.1))
    k = r.outcome["error"]["tick"]
    assert r.outcome["error"]["code"] == "sensor_stuck" and k % 20 == 0
    u = r.trace["PickAndPlace/yAxis/act.u"]
    assert u[k] == u[k - 1] and u[k - 1] != 0.0


def test_only_sensors_with_a_status_guard_their_readers() -> None:
    """std.PositionSensor fields have a status slot that their readers check; the touch
    sensors (std.LRSensor) report no status on this target, so their readers (the Grasp)
    have no guard; actuators are written, not read."""
    from codegen import compile_program

    compiled = compile_program(PICK_DOC)
    for h in compiled.mapped.seq.hal:
        if h.symbol == "std.PositionSensor":
            assert h.status >= 0 and compiled.mapped.seq.slots[h.status].role == "status"
        else:
            assert h.status == -1, h
