"""Control-flow structure (F codes): one failing document per rule, and the passing side."""

from __future__ import annotations

from pathlib import Path

from flowlib import (
    CF,
    DF,
    codes,
    composite_h,
    cond,
    device_dev,
    ext,
    found,
    good_program,
    no_libraries,
    of,
    program,
    rich_program,
    run,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from blocks import parts
from blocks._check import _causality, _conflicts, _flow, _timing, check
from blocks._check import codes as codes_of_checker
from blocks.model import CompositeImpl, DataFlowView, DeviceTypeDecl, Document, FunctionDecl


def flow(doc: Document) -> set[tuple[str, str | None]]:
    return found(run(doc, _flow))


def top(cf: CF) -> None:
    """start → af (f) → terminal done."""
    cf.start()
    cf.act("af", "f")
    cf.term("t-done", "done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "t-done")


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
    cf = CF()
    cf.act("af", "f")
    cf.term("t-done")
    cf.link("af", "done", "t-done")
    assert ("F001", None) in flow(program(cf))


def test_path_without_start() -> None:
    cf = CF()
    top(cf)
    cf.par("p", "p1", "p2")
    cf.start("s1", scope="p1")
    cf.end("e1", scope="p1")
    cf.end("e2", scope="p2")
    cf.link("s1", "out", "e1")
    cf.link("af", "error", "p")
    cf.term("t-err", "error")
    cf.link("p", "done", "t-err")
    got = flow(program(cf))
    assert ("F001", "p2") in got
    assert ("F001", "p1") not in got
    (d,) = [d for d in of(run(program(cf), _flow), "F001")]
    assert [r.element for r in d.related] == ["p"]


def test_two_starts_in_one_scope() -> None:
    cf = CF()
    top(cf)
    cf.start("start2")
    cf.link("start2", "out", "af")
    got = flow(program(cf))
    assert ("F002", "start2") in got
    assert ("F002", "start") not in got


# ---- out-ports -----------------------------------------------------------------------


def test_event_the_function_does_not_have() -> None:
    cf = CF()
    top(cf)
    cf.act("ag", "g")
    cf.link("af", "finished", "ag")
    cf.link("ag", "done", "t-done", id="ag-done")
    cf.link("ag", "failed", "t-done", id="ag-failed")
    got = flow(program(cf))
    assert ("F003", "af-finished-ag") in got
    assert not any(c == "F003" and e != "af-finished-ag" for c, e in got)


def test_out_ports_of_a_data_triggered_set() -> None:
    df = DF()
    df.inst("f", "F")
    df.inst("g", "G")
    df.wire("w1", "f.y", "g.a")
    cf = CF()
    cf.start()
    cf.act("afg", "f", "g")
    cf.term("t-done", "done")
    cf.term("t-err", "error")
    cf.link("start", "out", "afg")
    cf.link("afg", "done", "t-done")
    cf.link("afg", "g.failed", "t-err")
    assert run(program(cf, df), _flow) == []
    cf.link("afg", "f.done", "t-err")  # the normal event of one member is not a port
    assert ("F003", "afg-f.done-t-err") in flow(program(cf, df))


def test_out_port_with_two_connections() -> None:
    cf = CF()
    top(cf)
    cf.term("t-err", "error")
    cf.link("af", "done", "t-err")
    got = flow(program(cf))
    assert ("F004", "af") in got
    (d,) = of(run(program(cf), _flow), "F004")
    assert d.ref.port == "done"
    assert {r.element for r in d.related} == {"af-done-t-done", "af-done-t-err"}


def test_connection_into_a_start() -> None:
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.link("start", "out", "af")
    cf.link("af", "done", "start")
    got = flow(program(cf))
    assert ("F005", "af-done-start") in got


def test_connection_into_a_source() -> None:
    cf = CF()
    top(cf)
    cf.timer("tm")
    cf.act("ag", "g")
    cf.link("tm", "event", "ag")
    cf.link("af", "error", "tm")
    got = flow(program(cf))
    assert ("F006", "af-error-tm") in got
    assert not any(c == "F006" and e != "af-error-tm" for c, e in got)


def test_connection_across_scopes() -> None:
    cf = CF()
    top(cf)
    cf.par("p", "p1")
    cf.start("s1", scope="p1")
    cf.act("ag", "g", scope="p1")
    cf.end("e1", scope="p1")
    cf.link("s1", "out", "ag")
    cf.link("ag", "done", "e1")
    cf.link("ag", "failed", "t-done")  # from inside the path to the outer terminal
    cf.link("af", "error", "p")
    cf.link("p", "done", "t-done")  # the parallel node lives in the outer scope
    got = flow(program(cf))
    assert ("F007", "ag-failed-t-done") in got
    assert [e for c, e in got if c == "F007"] == ["ag-failed-t-done"]


# ---- terminals, ends, bodies ---------------------------------------------------------


def test_terminal_with_an_event_of_no_part() -> None:
    cf = CF()
    top(cf)
    cf.term("t-odd", "finished")
    cf.link("af", "error", "t-odd")
    got = flow(program(cf))
    assert ("F008", "t-odd") in got
    assert ("F008", "t-done") not in got


def grasp_like(terminal: str) -> FunctionDecl:
    """A composite function with events `grasped`, `missed`."""
    df = DF("k-df")
    df.inst("kf", "F")
    cf = CF("k-cf")
    cf.start("k-start")
    cf.act("k-act", "kf")
    cf.term("k-term", terminal)
    cf.link("k-start", "out", "k-act")
    cf.link("k-act", "done", "k-term")
    return FunctionDecl(
        id="fn-K",
        name="K",
        events=["grasped", "missed"],
        implementation=CompositeImpl(dataflow=df.view, controlflow=cf.view),
    )


def test_terminal_of_a_function_names_its_events() -> None:
    for ok in ("missed", "grasped", "error"):
        got = flow(program(good_program_cf(), functions=[grasp_like(ok)]))
        assert not any(c == "F008" for c, _e in got), ok
    got = flow(program(good_program_cf(), functions=[grasp_like("done")]))
    assert ("F008", "k-term") in got


def good_program_cf() -> CF:
    cf = CF()
    top(cf)
    return cf


def device_with(cf: CF) -> DeviceTypeDecl:
    return DeviceTypeDecl(
        id="dt-Other",
        name="Other",
        implementation=CompositeImpl(dataflow=DataFlowView(id="o-df"), controlflow=cf.view),
    )


def test_terminal_in_a_device_type() -> None:
    cf = CF("o-cf")
    cf.start("o-start")
    cf.body("o-body")
    cf.term("o-term", "done")
    cf.link("o-start", "out", "o-body")
    cf.link("o-body", "out", "o-term")
    got = flow(program(good_program_cf(), device_types=[device_with(cf)]))
    assert ("F009", "o-term") in got
    assert ("F008", "o-term") not in got


def test_end_at_the_top_of_a_program() -> None:
    cf = CF()
    cf.start()
    cf.act("af", "f")
    cf.end("e")
    cf.link("start", "out", "af")
    cf.link("af", "done", "e")
    assert ("F010", "e") in flow(program(cf))


def test_end_in_a_path_and_at_the_top_of_a_device_type_is_fine() -> None:
    # Dev (start → body → end) and H (end inside a path) are part of every program.
    got = flow(good_program())
    assert not any(c == "F010" for c, _e in got)


def test_body_outside_a_device_type() -> None:
    cf = CF()
    top(cf)
    cf.body("b")
    cf.link("af", "error", "b")
    cf.link("b", "out", "t-done", id="b-out")
    assert ("F011", "b") in flow(program(cf))


def test_device_type_without_a_body() -> None:
    cf = CF("o-cf")
    cf.start("o-start")
    cf.end("o-end")
    cf.link("o-start", "out", "o-end")
    got = flow(program(good_program_cf(), device_types=[device_with(cf)]))
    assert ("F012", None) in got
    (d,) = of(run(program(good_program_cf(), device_types=[device_with(cf)]), _flow), "F012")
    assert d.ref.view == "o-cf"


def test_device_type_with_two_bodies() -> None:
    cf = CF("o-cf")
    cf.start("o-start")
    cf.par("o-par", "o-p1", "o-p2")
    cf.start("o-s1", scope="o-p1")
    cf.body("o-b1", scope="o-p1")
    cf.end("o-e1", scope="o-p1")
    cf.start("o-s2", scope="o-p2")
    cf.body("o-b2", scope="o-p2")
    cf.end("o-e2", scope="o-p2")
    cf.end("o-end")
    cf.link("o-start", "out", "o-par")
    cf.link("o-s1", "out", "o-b1")
    cf.link("o-b1", "out", "o-e1")
    cf.link("o-s2", "out", "o-b2")
    cf.link("o-b2", "out", "o-e2")
    cf.link("o-par", "done", "o-end")
    diags = run(program(good_program_cf(), device_types=[device_with(cf)]), _flow)
    assert codes(diags) == ["F013"]
    assert diags[0].ref.element == "o-b2"
    assert [r.element for r in diags[0].related] == ["o-b1"]


# ---- event sources -------------------------------------------------------------------


def test_source_that_drives_nothing() -> None:
    cf = CF()
    top(cf)
    cf.timer("tm")
    assert ("F014", "tm") in flow(program(cf))


def test_source_named_by_a_wait_needs_no_action() -> None:
    cf = CF()
    cf.start()
    cf.timer("tm", "1.0")
    cf.wait("w", cond("c1", source="tm"))
    cf.term("t-done")
    cf.link("start", "out", "w")
    cf.link("w", "c1", "t-done")
    assert run(program(cf), _flow) == []


def test_source_connected_to_something_else_than_an_action() -> None:
    cf = CF()
    top(cf)
    cf.timer("tm")
    cf.link("tm", "event", "t-done")
    got = flow(program(cf))
    assert ("F015", "tm") in got


def test_source_driven_action_is_reached_and_needs_no_connection() -> None:
    cf = CF()
    top(cf)
    cf.timer("tm")
    cf.act("ag", "g")
    cf.link("tm", "event", "ag")
    assert run(program(cf), _flow) == []


# ---- reachability and out-ports that lead nowhere ------------------------------------


def test_unreachable_node_is_a_warning() -> None:
    cf = CF()
    top(cf)
    cf.act("ag", "g")
    cf.link("ag", "done", "t-done")
    cf.link("ag", "failed", "t-done", id="ag-failed")
    diags = run(program(cf), _flow)
    assert found(diags) == {("F016", "ag")}
    assert diags[0].severity == "warning"


def test_nodes_in_paths_are_reached_through_the_parallel_block() -> None:
    cf = CF()
    cf.start()
    cf.par("p", "p1", join="first")
    cf.start("s1", scope="p1")
    cf.act("ag", "g", scope="p1")
    cf.end("e1", scope="p1")
    cf.timer("tm", scope="p1")
    cf.act("af", "f", scope="p1")
    cf.term("t-done")
    cf.link("start", "out", "p")
    cf.link("s1", "out", "ag")
    cf.link("ag", "done", "e1")
    cf.link("ag", "failed", "e1", id="ag-failed")
    cf.link("tm", "event", "af")
    cf.link("p", "done", "t-done")
    assert run(program(cf), _flow) == []
    # Without the connection into the block, it is unreachable (reported once, on it).
    cf.view.connections = [c for c in cf.view.connections if c.source.node != "start"]
    got = flow(program(cf))
    assert ("F016", "p") in got
    assert not any(c == "F016" and e in ("s1", "ag", "e1", "tm", "af") for c, e in got)


def test_internal_event_that_leads_nowhere() -> None:
    cf = CF()
    cf.start()
    cf.act("ag", "g")
    cf.term("t-done")
    cf.link("start", "out", "ag")
    cf.link("ag", "done", "t-done")
    diags = run(program(cf), _flow)
    assert found(diags) == {("F017", "ag")}
    assert diags[0].ref.port == "failed"  # `error` is never required


def test_external_event_that_leads_nowhere() -> None:
    cf = CF()
    cf.start()
    cf.act("af", "f", external=[ext("stop", condition="flag")])
    cf.term("t-done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "t-done")
    diags = run(program(cf), _flow)
    assert found(diags) == {("F017", "af")}
    assert diags[0].ref.port == "stop"
    cf.link("af", "stop", "t-done")
    assert run(program(cf), _flow) == []


def test_case_branches_wait_conditions_and_start_must_lead_somewhere() -> None:
    cf = CF()
    cf.start()
    cf.case("c", {"b1": "flag"})
    cf.wait("w", cond("c1", condition="v > 1.0"), cond("c2", condition="NOW() > 2.0"))
    cf.term("t-done")
    cf.start("s-other")  # a second start (F002) that leads nowhere
    cf.link("start", "out", "c")
    cf.link("c", "b1", "w")
    cf.link("w", "c1", "t-done")
    diags = run(program(cf), _flow)
    ports = {(d.ref.element, d.ref.port) for d in of(diags, "F017")}
    assert ports == {("c", "else"), ("w", "c2"), ("s-other", "out")}


def test_start_of_a_scope_driven_by_its_sources_alone_may_stay_unconnected() -> None:
    # The Servo's loop: parallel(first){ [start; timer → af] ∥ [start → ag → end] }.
    cf = CF()
    cf.start()
    cf.par("p", "p-loop", "p-main", join="first")
    cf.start("s-loop", scope="p-loop")
    cf.timer("tm", scope="p-loop")
    cf.act("af", "f", scope="p-loop")
    cf.start("s-main", scope="p-main")
    cf.act("ag", "g", scope="p-main")
    cf.end("e-main", scope="p-main")
    cf.term("t-done")
    cf.link("start", "out", "p")
    cf.link("tm", "event", "af")
    cf.link("s-main", "out", "ag")
    cf.link("ag", "done", "e-main")
    cf.link("ag", "failed", "e-main", id="ag-failed")
    cf.link("p", "done", "t-done")
    assert run(program(cf), _flow) == []
    cf.view.nodes = [n for n in cf.view.nodes if n.id != "tm"]
    cf.view.connections = [c for c in cf.view.connections if c.source.node != "tm"]
    got = flow(program(cf))
    assert ("F017", "s-loop") in got


def test_parallel_done_and_body_out_must_lead_somewhere() -> None:
    cf = CF()
    cf.start()
    cf.par("p", "p1")
    cf.start("s1", scope="p1")
    cf.end("e1", scope="p1")
    cf.link("start", "out", "p")
    cf.link("s1", "out", "e1")
    ocf = CF("o-cf")
    ocf.start("o-start")
    ocf.body("o-body")
    ocf.link("o-start", "out", "o-body")
    diags = run(program(cf, device_types=[device_with(ocf)]), _flow)
    ports = {(d.ref.element, d.ref.port) for d in of(diags, "F017")}
    assert ports == {("p", "done"), ("o-body", "out")}


def test_parallel_without_paths_and_wait_without_conditions() -> None:
    cf = CF()
    cf.start()
    cf.par("p")
    cf.wait("w")
    cf.term("t-done")
    cf.link("start", "out", "p")
    cf.link("p", "done", "w")
    got = flow(program(cf))
    assert ("F018", "p") in got
    assert ("F019", "w") in got
    assert ("F017", "w") not in got  # no conditions, no out-ports


# ---- conditions ----------------------------------------------------------------------


def one_case(condition: str) -> Document:
    cf = CF()
    cf.start()
    cf.case("c", {"b1": condition})
    cf.term("t-done")
    cf.term("t-err", "error")
    cf.link("start", "out", "c")
    cf.link("c", "b1", "t-done")
    cf.link("c", "else", "t-err")
    return program(cf)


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
    cf = CF()
    top(cf)
    cf.interrupt("irq", "v +")
    cf.act("ag", "g", external=[ext("stop", condition="v")])
    cf.link("irq", "event", "ag")
    got = flow(program(cf))
    assert ("F020", "irq") in got
    assert ("F021", "ag") in got


def test_condition_naming_an_unknown_source() -> None:
    cf = CF()
    cf.start()
    cf.act("af", "f", external=[ext("late", source="af")])
    cf.wait("w", cond("c1", source="nosuch"))
    cf.term("t-done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "w")
    cf.link("af", "late", "t-done")
    cf.link("w", "c1", "t-done")
    got = flow(program(cf))
    assert ("F022", "af") in got
    assert ("F022", "w") in got


def test_condition_needs_exactly_one_of_expression_and_source() -> None:
    cf = CF()
    cf.start()
    cf.timer("tm", "1.0")
    cf.act("af", "f", external=[ext("late", condition="flag", source="tm")])
    cf.wait("w", cond("c1"))
    cf.term("t-done")
    cf.link("start", "out", "af")
    cf.link("af", "done", "w")
    cf.link("af", "late", "t-done")
    cf.link("w", "c1", "t-done")
    got = flow(program(cf))
    assert ("F023", "af") in got
    assert ("F023", "w") in got


def test_external_event_named_like_an_internal_one() -> None:
    cf = CF()
    top(cf)
    cf.timer("tm", "1.0")
    cf.act("ag", "g", external=[ext("failed", source="tm"), ext("late", source="tm")])
    cf.link("af", "error", "ag")
    cf.link("ag", "done", "t-done", id="ag-done")
    cf.link("ag", "failed", "t-done", id="ag-failed")
    cf.link("ag", "late", "t-done", id="ag-late")
    diags = run(program(cf), _flow)
    assert found(diags) == {("F024", "ag")}
    assert diags[0].ref.port == "failed"


# ---- broken references ---------------------------------------------------------------


def test_broken_references_are_reported_once_by_the_view_consistency_rules() -> None:
    from blocks import check

    cf = CF()
    top(cf)
    cf.end("lost", scope="nope")
    cf.link("af", "error", "ghost")
    got = {(d.code, d.ref.element) for d in check(program(cf))}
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
    cf = CF()
    for k, kind in enumerate(kinds):
        nid = f"n{k}"
        scope = None if scopes[k] < 0 else f"n{scopes[k]}.p"
        if kind == "start":
            cf.start(nid, scope=scope)
        elif kind == "act":
            cf.act(nid, "f", scope=scope, external=[ext("x", condition="flag")])
        elif kind == "act2":
            cf.act(nid, "g", "h", "nosuch", scope=scope)
        elif kind == "case":
            cf.case(nid, {"b": "v > 1.0"}, scope=scope)
        elif kind == "wait":
            cf.wait(nid, cond("c", source=f"n{k + 1}"), scope=scope)
        elif kind == "par":
            cf.par(nid, f"{nid}.p", join="first", scope=scope)
        elif kind == "timer":
            cf.timer(nid, "0.02", scope=scope)
        elif kind == "term":
            cf.term(nid, scope=scope)
        elif kind == "end":
            cf.end(nid, scope=scope)
        else:
            cf.body(nid, scope=scope)
    for k, (a, port, b) in enumerate(links):
        cf.link(f"n{a}", port, f"n{b}", id=f"c{k}")
    doc = program(cf)
    for d in run(doc, _flow, _causality, _timing, _conflicts):
        assert d.code[0] in "FKSW"
