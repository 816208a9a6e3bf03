"""Control-flow structure (F codes): one failing document per rule, and the passing side."""

from __future__ import annotations

from pathlib import Path

from flowlib import (
    codes,
    composite_h,
    device_dev,
    drawing,
    found,
    good_program,
    no_libraries,
    of,
    program,
    rich_program,
    run,
    standard_drawing,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from blocks import parts
from blocks._check import _causality, _conflicts, _flow, _timing, check
from blocks._check import codes as codes_of_checker
from blocks.build import Drawing
from blocks.model import DeviceTypeDecl, Document, FunctionDecl


def flow(doc: Document) -> set[tuple[str, str | None]]:
    return found(run(doc, _flow))


def top(dr: Drawing) -> None:
    """start → af (f) → terminal done."""
    dr.start(id="start")
    dr.action("f", id="af")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "t-done")


def test_good_program_has_no_diagnostics() -> None:
    assert run(good_program(), _flow) == []


def test_correct_programs_pass_all_four_checkers() -> None:
    for doc in (good_program(), rich_program()):
        assert run(doc, _flow, _causality, _timing, _conflicts) == []


def test_correct_programs_pass_the_whole_checker() -> None:
    for doc in (good_program(), rich_program()):
        mine = [d for d in check(doc, no_libraries) if d.code[0] in "FKSW"]
        assert mine == []
    registered = codes_of_checker()
    for mod in (_flow, _causality, _timing, _conflicts):
        for code, (severity, title) in mod.CODES.items():
            assert registered[code] == (severity, title)


def test_composite_function_and_device_type_parts_are_checked_and_pass() -> None:
    doc = good_program()
    names = {p.name for p in parts(doc)}
    assert names == {"Test", "H", "Dev"}
    assert run(doc, _flow) == []


# ---- scopes and starts ---------------------------------------------------------------


def test_view_without_start() -> None:
    dr = standard_drawing()
    dr.action("f", id="af")
    dr.terminal("done", id="t-done")
    dr.flow("af", "done", "t-done")
    assert ("F001", None) in flow(program(dr))


def test_path_without_start() -> None:
    dr = standard_drawing()
    top(dr)
    dr.parallel("all", id="p", ids=["p1", "p2"])
    dr.start(id="s1", scope="p1")
    dr.end(id="e1", scope="p1")
    dr.end(id="e2", scope="p2")
    dr.flow("s1", "out", "e1")
    dr.flow("af", "error", "p")
    dr.terminal("error", id="t-err")
    dr.flow("p", "done", "t-err")
    got = flow(program(dr))
    assert ("F001", "p2") in got
    assert ("F001", "p1") not in got
    (d,) = [d for d in of(run(program(dr), _flow), "F001")]
    assert [r.element for r in d.related] == ["p"]


def test_two_starts_in_one_scope() -> None:
    dr = standard_drawing()
    top(dr)
    dr.start(id="start2")
    dr.flow("start2", "out", "af")
    got = flow(program(dr))
    assert ("F002", "start2") in got
    assert ("F002", "start") not in got


# ---- out-ports -----------------------------------------------------------------------


def test_event_the_function_does_not_have() -> None:
    dr = standard_drawing()
    top(dr)
    dr.action("g", id="ag")
    dr.flow("af", "finished", "ag")
    dr.flow("ag", "done", "t-done", id="ag-done")
    dr.flow("ag", "failed", "t-done", id="ag-failed")
    got = flow(program(dr))
    assert ("F003", "af-finished-ag") in got
    assert not any(c == "F003" and e != "af-finished-ag" for c, e in got)


def test_out_ports_of_a_data_triggered_set() -> None:
    dr = drawing()
    dr.inst("f", "F", id="f")
    dr.inst("g", "G", id="g")
    dr.conn("f.y", "g.a", id="w1")
    dr.start(id="start")
    dr.action("f", "g", id="afg")
    dr.terminal("done", id="t-done")
    dr.terminal("error", id="t-err")
    dr.flow("start", "out", "afg")
    dr.flow("afg", "done", "t-done")
    dr.flow("afg", "g.failed", "t-err")
    assert run(program(dr), _flow) == []
    dr.flow("afg", "f.done", "t-err")  # the normal event of one member is not a port
    assert ("F003", "afg-f.done-t-err") in flow(program(dr))


def test_out_port_with_two_connections() -> None:
    dr = standard_drawing()
    top(dr)
    dr.terminal("error", id="t-err")
    dr.flow("af", "done", "t-err")
    got = flow(program(dr))
    assert ("F004", "af") in got
    (d,) = of(run(program(dr), _flow), "F004")
    assert d.ref.port == "done"
    assert {r.element for r in d.related} == {"af-done-t-done", "af-done-t-err"}


def test_connection_into_a_start() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "start")
    got = flow(program(dr))
    assert ("F005", "af-done-start") in got


def test_connection_into_a_source() -> None:
    dr = standard_drawing()
    top(dr)
    dr.timer("0.02", id="tm")
    dr.action("g", id="ag")
    dr.flow("tm", "event", "ag")
    dr.flow("af", "error", "tm")
    got = flow(program(dr))
    assert ("F006", "af-error-tm") in got
    assert not any(c == "F006" and e != "af-error-tm" for c, e in got)


def test_connection_across_scopes() -> None:
    dr = standard_drawing()
    top(dr)
    dr.parallel("all", id="p", ids=["p1"])
    dr.start(id="s1", scope="p1")
    dr.action("g", id="ag", scope="p1")
    dr.end(id="e1", scope="p1")
    dr.flow("s1", "out", "ag")
    dr.flow("ag", "done", "e1")
    dr.flow("ag", "failed", "t-done")  # from inside the path to the outer terminal
    dr.flow("af", "error", "p")
    dr.flow("p", "done", "t-done")  # the parallel node lives in the outer scope
    got = flow(program(dr))
    assert ("F007", "ag-failed-t-done") in got
    assert [e for c, e in got if c == "F007"] == ["ag-failed-t-done"]


# ---- terminals, ends, bodies ---------------------------------------------------------


def test_terminal_with_an_event_of_no_part() -> None:
    dr = standard_drawing()
    top(dr)
    dr.terminal("finished", id="t-odd")
    dr.flow("af", "error", "t-odd")
    got = flow(program(dr))
    assert ("F008", "t-odd") in got
    assert ("F008", "t-done") not in got


def grasp_like(terminal: str) -> FunctionDecl:
    """A composite function with events `grasped`, `missed`."""
    k = drawing("k-df", "k-cf")
    k.inst("kf", "F", id="kf")
    k.start(id="k-start")
    k.action("kf", id="k-act")
    k.terminal(terminal, id="k-term")
    k.flow("k-start", "out", "k-act")
    k.flow("k-act", "done", "k-term")
    return FunctionDecl(
        id="fn-K",
        name="K",
        events=["grasped", "missed"],
        implementation=k.implementation(),
    )


def test_terminal_of_a_function_names_its_events() -> None:
    for ok in ("missed", "grasped", "error"):
        got = flow(program(good_drawing(), functions=[grasp_like(ok)]))
        assert not any(c == "F008" for c, _e in got), ok
    got = flow(program(good_drawing(), functions=[grasp_like("done")]))
    assert ("F008", "k-term") in got


def good_drawing() -> Drawing:
    """The standard data flow; `top`."""
    dr = standard_drawing()
    top(dr)
    return dr


def device_with(other: Drawing) -> DeviceTypeDecl:
    return DeviceTypeDecl(
        id="dt-Other",
        name="Other",
        implementation=other.implementation(),
    )


def test_terminal_in_a_device_type() -> None:
    other = drawing("o-df", "o-cf")
    other.start(id="o-start")
    other.body(id="o-body")
    other.terminal("done", id="o-term")
    other.flow("o-start", "out", "o-body")
    other.flow("o-body", "out", "o-term")
    got = flow(program(good_drawing(), device_types=[device_with(other)]))
    assert ("F009", "o-term") in got
    assert ("F008", "o-term") not in got


def test_end_at_the_top_of_a_program() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af")
    dr.end(id="e")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "e")
    assert ("F010", "e") in flow(program(dr))


def test_end_in_a_path_and_at_the_top_of_a_device_type_is_fine() -> None:
    # Dev (start → body → end) and H (end inside a path) are part of every program.
    got = flow(good_program())
    assert not any(c == "F010" for c, _e in got)


def test_body_outside_a_device_type() -> None:
    dr = standard_drawing()
    top(dr)
    dr.body(id="b")
    dr.flow("af", "error", "b")
    dr.flow("b", "out", "t-done", id="b-out")
    assert ("F011", "b") in flow(program(dr))


def test_device_type_without_a_body() -> None:
    other = drawing("o-df", "o-cf")
    other.start(id="o-start")
    other.end(id="o-end")
    other.flow("o-start", "out", "o-end")
    got = flow(program(good_drawing(), device_types=[device_with(other)]))
    assert ("F012", None) in got
    (d,) = of(run(program(good_drawing(), device_types=[device_with(other)]), _flow), "F012")
    assert d.ref.view == "o-cf"


def test_device_type_with_two_bodies() -> None:
    other = drawing("o-df", "o-cf")
    other.start(id="o-start")
    other.parallel("all", id="o-par", ids=["o-p1", "o-p2"])
    other.start(id="o-s1", scope="o-p1")
    other.body(id="o-b1", scope="o-p1")
    other.end(id="o-e1", scope="o-p1")
    other.start(id="o-s2", scope="o-p2")
    other.body(id="o-b2", scope="o-p2")
    other.end(id="o-e2", scope="o-p2")
    other.end(id="o-end")
    other.flow("o-start", "out", "o-par")
    other.flow("o-s1", "out", "o-b1")
    other.flow("o-b1", "out", "o-e1")
    other.flow("o-s2", "out", "o-b2")
    other.flow("o-b2", "out", "o-e2")
    other.flow("o-par", "done", "o-end")
    diags = run(program(good_drawing(), device_types=[device_with(other)]), _flow)
    assert codes(diags) == ["F013"]
    assert diags[0].ref.element == "o-b2"
    assert [r.element for r in diags[0].related] == ["o-b1"]


# ---- event sources -------------------------------------------------------------------


def test_source_that_drives_nothing() -> None:
    dr = standard_drawing()
    top(dr)
    dr.timer("0.02", id="tm")
    assert ("F014", "tm") in flow(program(dr))


def test_source_named_by_a_wait_needs_no_action() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.timer("1.0", id="tm")
    dr.wait((None, "tm"), id="w", ids=["c1"])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "w")
    dr.flow("w", "c1", "t-done")
    assert run(program(dr), _flow) == []


def test_source_connected_to_something_else_than_an_action() -> None:
    dr = standard_drawing()
    top(dr)
    dr.timer("0.02", id="tm")
    dr.flow("tm", "event", "t-done")
    got = flow(program(dr))
    assert ("F015", "tm") in got


def test_source_driven_action_is_reached_and_needs_no_connection() -> None:
    dr = standard_drawing()
    top(dr)
    dr.timer("0.02", id="tm")
    dr.action("g", id="ag")
    dr.flow("tm", "event", "ag")
    assert run(program(dr), _flow) == []


# ---- reachability and out-ports that lead nowhere ------------------------------------


def test_unreachable_node_is_a_warning() -> None:
    dr = standard_drawing()
    top(dr)
    dr.action("g", id="ag")
    dr.flow("ag", "done", "t-done")
    dr.flow("ag", "failed", "t-done", id="ag-failed")
    diags = run(program(dr), _flow)
    assert found(diags) == {("F016", "ag")}
    assert diags[0].severity == "warning"


def test_nodes_in_paths_are_reached_through_the_parallel_block() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.parallel("first", id="p", ids=["p1"])
    dr.start(id="s1", scope="p1")
    dr.action("g", id="ag", scope="p1")
    dr.end(id="e1", scope="p1")
    dr.timer("0.02", id="tm", scope="p1")
    dr.action("f", id="af", scope="p1")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "p")
    dr.flow("s1", "out", "ag")
    dr.flow("ag", "done", "e1")
    dr.flow("ag", "failed", "e1", id="ag-failed")
    dr.flow("tm", "event", "af")
    dr.flow("p", "done", "t-done")
    assert run(program(dr), _flow) == []
    # Without the connection into the block, it is unreachable (reported once, on it).
    dr.cf.connections = [c for c in dr.cf.connections if c.source.node != "start"]
    got = flow(program(dr))
    assert ("F016", "p") in got
    assert not any(c == "F016" and e in ("s1", "ag", "e1", "tm", "af") for c, e in got)


def test_internal_event_that_leads_nowhere() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("g", id="ag")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "ag")
    dr.flow("ag", "done", "t-done")
    diags = run(program(dr), _flow)
    assert found(diags) == {("F017", "ag")}
    assert diags[0].ref.port == "failed"  # `error` is never required


def test_external_event_that_leads_nowhere() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af", external=[dr.external("stop", condition="flag")])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "t-done")
    diags = run(program(dr), _flow)
    assert found(diags) == {("F017", "af")}
    assert diags[0].ref.port == "stop"
    dr.flow("af", "stop", "t-done")
    assert run(program(dr), _flow) == []


def test_case_branches_wait_conditions_and_start_must_lead_somewhere() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.case("flag", id="c", ids=["b1"])
    dr.wait("v > 1.0", "NOW() > 2.0", id="w", ids=["c1", "c2"])
    dr.terminal("done", id="t-done")
    dr.start(id="s-other")  # a second start (F002) that leads nowhere
    dr.flow("start", "out", "c")
    dr.flow("c", "b1", "w")
    dr.flow("w", "c1", "t-done")
    diags = run(program(dr), _flow)
    ports = {(d.ref.element, d.ref.port) for d in of(diags, "F017")}
    assert ports == {("c", "else"), ("w", "c2"), ("s-other", "out")}


def test_start_of_a_scope_driven_by_its_sources_alone_may_stay_unconnected() -> None:
    # The Servo's loop: parallel(first){ [start; timer → af] ∥ [start → ag → end] }.
    dr = standard_drawing()
    dr.start(id="start")
    dr.parallel("first", id="p", ids=["p-loop", "p-main"])
    dr.start(id="s-loop", scope="p-loop")
    dr.timer("0.02", id="tm", scope="p-loop")
    dr.action("f", id="af", scope="p-loop")
    dr.start(id="s-main", scope="p-main")
    dr.action("g", id="ag", scope="p-main")
    dr.end(id="e-main", scope="p-main")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "p")
    dr.flow("tm", "event", "af")
    dr.flow("s-main", "out", "ag")
    dr.flow("ag", "done", "e-main")
    dr.flow("ag", "failed", "e-main", id="ag-failed")
    dr.flow("p", "done", "t-done")
    assert run(program(dr), _flow) == []
    dr.cf.nodes = [n for n in dr.cf.nodes if n.id != "tm"]
    dr.cf.connections = [c for c in dr.cf.connections if c.source.node != "tm"]
    got = flow(program(dr))
    assert ("F017", "s-loop") in got


def test_parallel_done_and_body_out_must_lead_somewhere() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.parallel("all", id="p", ids=["p1"])
    dr.start(id="s1", scope="p1")
    dr.end(id="e1", scope="p1")
    dr.flow("start", "out", "p")
    dr.flow("s1", "out", "e1")
    other = drawing("o-df", "o-cf")
    other.start(id="o-start")
    other.body(id="o-body")
    other.flow("o-start", "out", "o-body")
    diags = run(program(dr, device_types=[device_with(other)]), _flow)
    ports = {(d.ref.element, d.ref.port) for d in of(diags, "F017")}
    assert ports == {("p", "done"), ("o-body", "out")}


def test_parallel_without_paths_and_wait_without_conditions() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.parallel("all", id="p", ids=[])
    dr.wait(id="w")
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "p")
    dr.flow("p", "done", "w")
    got = flow(program(dr))
    assert ("F018", "p") in got
    assert ("F019", "w") in got
    assert ("F017", "w") not in got  # no conditions, no out-ports


# ---- conditions ----------------------------------------------------------------------


def one_case(condition: str) -> Document:
    dr = standard_drawing()
    dr.start(id="start")
    dr.case(condition, id="c", ids=["b1"])
    dr.terminal("done", id="t-done")
    dr.terminal("error", id="t-err")
    dr.flow("start", "out", "c")
    dr.flow("c", "b1", "t-done")
    dr.flow("c", "else", "t-err")
    return program(dr)


def test_condition_syntax_error_has_a_span() -> None:
    diags = run(one_case("v >"), _flow)
    assert found(diags) == {("F020", "c")}
    assert diags[0].ref.port == "b1"
    assert diags[0].ref.span is not None


def test_condition_must_be_boolean() -> None:
    diags = run(one_case("v + 1.0"), _flow)
    assert found(diags) == {("F021", "c")}
    assert diags[0].ref.span is not None
    assert ("F021", "c") in flow(one_case("nosuch > 1.0"))


def test_condition_may_use_now_attributes_variables_and_devices() -> None:
    for ok in ("NOW() >= 1.5", "flag", "v > tick", "(d.pos < 0.5) AND NOT flag"):
        assert run(one_case(ok), _flow) == [], ok


def test_interrupt_and_external_conditions_are_checked() -> None:
    dr = standard_drawing()
    top(dr)
    dr.interrupt("v +", id="irq")
    dr.action("g", id="ag", external=[dr.external("stop", condition="v")])
    dr.flow("irq", "event", "ag")
    got = flow(program(dr))
    assert ("F020", "irq") in got
    assert ("F021", "ag") in got


def test_condition_naming_an_unknown_source() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.action("f", id="af", external=[dr.external("late", source="af")])
    dr.wait((None, "nosuch"), id="w", ids=["c1"])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "w")
    dr.flow("af", "late", "t-done")
    dr.flow("w", "c1", "t-done")
    got = flow(program(dr))
    assert ("F022", "af") in got
    assert ("F022", "w") in got


def test_condition_needs_exactly_one_of_expression_and_source() -> None:
    dr = standard_drawing()
    dr.start(id="start")
    dr.timer("1.0", id="tm")
    dr.action("f", id="af", external=[dr.external("late", condition="flag", source="tm")])
    dr.wait((None, None), id="w", ids=["c1"])
    dr.terminal("done", id="t-done")
    dr.flow("start", "out", "af")
    dr.flow("af", "done", "w")
    dr.flow("af", "late", "t-done")
    dr.flow("w", "c1", "t-done")
    got = flow(program(dr))
    assert ("F023", "af") in got
    assert ("F023", "w") in got


def test_external_event_named_like_an_internal_one() -> None:
    dr = standard_drawing()
    top(dr)
    dr.timer("1.0", id="tm")
    dr.action(
        "g",
        id="ag",
        external=[dr.external("failed", source="tm"), dr.external("late", source="tm")],
    )
    dr.flow("af", "error", "ag")
    dr.flow("ag", "done", "t-done", id="ag-done")
    dr.flow("ag", "failed", "t-done", id="ag-failed")
    dr.flow("ag", "late", "t-done", id="ag-late")
    diags = run(program(dr), _flow)
    assert found(diags) == {("F024", "ag")}
    assert diags[0].ref.port == "failed"


# ---- broken references ---------------------------------------------------------------


def test_broken_references_are_reported_once_by_the_view_consistency_rules() -> None:
    from blocks import check

    dr = standard_drawing()
    top(dr)
    dr.end(id="lost", scope="nope")
    dr.flow("af", "error", "ghost")
    got = {(d.code, d.ref.element) for d in check(program(dr))}
    assert ("V014", "lost") in got
    assert ("V013", "af-error-ghost") in got
    assert not {e for c, e in got if c.startswith("F") and e in ("lost", "af-error-ghost")}


def test_every_code_is_documented() -> None:
    text = (Path(__file__).parent.parent / "docs" / "diagnostics" / "flow.md").read_text()
    for mod in (_flow, _causality, _timing, _conflicts):
        for code, (severity, title) in mod.CODES.items():
            assert f"\n## {code}\n" in text, code
            assert f"| [{code}](#{code.lower()}) | {severity} | {title} |" in text, code


def test_helpers_build_valid_parts() -> None:
    assert composite_h().name == "H"
    assert device_dev().name == "Dev"


# ---- robustness ----------------------------------------------------------------------

KINDS = ("start", "act", "act2", "case", "wait", "par", "timer", "term", "end", "body")


@settings(max_examples=150, deadline=None)
@given(
    kinds=st.lists(st.sampled_from(KINDS), min_size=1, max_size=10),
    scopes=st.lists(st.integers(min_value=-1, max_value=4), min_size=10, max_size=10),
    links=st.lists(
        st.tuples(
            st.integers(0, 11),
            st.sampled_from(["out", "done", "error", "failed", "else", "b", "c", "event", "x"]),
            st.integers(0, 11),
        ),
        max_size=14,
    ),
)
def test_checkers_never_fail_on_arbitrary_wiring(
    kinds: list[str], scopes: list[int], links: list[tuple[int, str, int]]
) -> None:
    dr = standard_drawing()
    for k, kind in enumerate(kinds):
        nid = f"n{k}"
        scope = None if scopes[k] < 0 else f"n{scopes[k]}.p"
        if kind == "start":
            dr.start(id=nid, scope=scope)
        elif kind == "act":
            dr.action("f", id=nid, scope=scope, external=[dr.external("x", condition="flag")])
        elif kind == "act2":
            dr.action("g", "h", "nosuch", id=nid, scope=scope)
        elif kind == "case":
            dr.case("v > 1.0", id=nid, ids=["b"], scope=scope)
        elif kind == "wait":
            dr.wait((None, f"n{k + 1}"), id=nid, ids=["c"], scope=scope)
        elif kind == "par":
            dr.parallel("first", id=nid, ids=[f"{nid}.p"], scope=scope)
        elif kind == "timer":
            dr.timer("0.02", id=nid, scope=scope)
        elif kind == "term":
            dr.terminal("done", id=nid, scope=scope)
        elif kind == "end":
            dr.end(id=nid, scope=scope)
        else:
            dr.body(id=nid, scope=scope)
    for k, (a, port, b) in enumerate(links):
        dr.flow(f"n{a}", port, f"n{b}", id=f"c{k}")
    doc = program(dr)
    for d in run(doc, _flow, _causality, _timing, _conflicts):
        assert d.code[0] in "FKSW"
