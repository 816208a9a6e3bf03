"""Editing operations: their effect on both views, atomicity, error codes, diffs, undo."""

from __future__ import annotations

import json
from typing import Any

import pytest

from blocks import build, dumps, views_consistent
from blocks._diff import AddRecord, Diff, DiffError, RemoveRecord, ReplaceValue, apply_diff, invert
from blocks._diff import diff as diff_of
from blocks._ops import (
    OperationError,
    OpResult,
    apply_ops,
    operations_schema,
    out_ports,
    parse_operation,
    parse_operations,
)
from blocks.model import (
    ActionNode,
    Body,
    CompositeImpl,
    ControlFlowView,
    DataFlowView,
    Document,
    EndNode,
    ParallelNode,
    StartNode,
    VariableNode,
)

REAL = {"type": "REAL"}


def empty_program() -> Document:
    dr = build.Drawing()
    dr.start(id="s")
    return build.program("P", dr, imports=())


def run(doc: Document, *ops: dict[str, Any]) -> OpResult:
    return apply_ops(doc, parse_operations(list(ops)))


def fails(doc: Document, code: str, *ops: dict[str, Any]) -> OperationError:
    before = dumps(doc)
    with pytest.raises(OperationError) as info:
        run(doc, *ops)
    assert info.value.code == code, info.value.message
    assert dumps(doc) == before
    return info.value


def base() -> Document:
    """F (u → y; done, missed), G (u → y; done), device type Axis (pos)."""
    return run(
        empty_program(),
        {
            "op": "add_function",
            "name": "F",
            "inputs": [{"name": "u", **REAL}],
            "outputs": [{"name": "y", **REAL}],
            "events": ["done", "missed"],
        },
        {
            "op": "add_function",
            "name": "G",
            "inputs": [{"name": "u", **REAL}],
            "outputs": [{"name": "y", **REAL}],
        },
        {"op": "add_device_type", "name": "Axis", "fields": [{"name": "pos", **REAL}]},
    ).document


def cf(doc: Document) -> ControlFlowView:
    assert doc.body is not None
    return doc.body.controlflow


def df(doc: Document) -> DataFlowView:
    assert doc.body is not None
    return doc.body.dataflow


def actions(doc: Document) -> list[ActionNode]:
    return [n for n in cf(doc).nodes if isinstance(n, ActionNode)]


def action_of(doc: Document, inst: str) -> ActionNode:
    return next(a for a in actions(doc) if inst in a.instances)


def flows(doc: Document) -> set[tuple[str, str, str]]:
    return {(c.source.node, c.source.port, c.target) for c in cf(doc).connections}


def conn(src: str, sink: str) -> dict[str, Any]:
    return {
        "op": "connect",
        "view": "df",
        "source": {"node": src, "path": ["y"]},
        "sinks": [{"node": sink, "path": ["u"]}],
    }


def flow(node: str, port: str, target: str) -> dict[str, Any]:
    return {
        "op": "connect_flow",
        "view": "cf",
        "source": {"node": node, "port": port},
        "target": target,
    }


class Chain:
    """start → F (a) → G (b) → terminal done; F.missed → terminal error."""

    def __init__(self) -> None:
        doc = base()
        r = run(
            doc,
            {"op": "add_instance", "view": "df", "function": "F"},
            {"op": "add_instance", "view": "df", "function": "G"},
            {"op": "add_flow_node", "view": "cf", "node": {"kind": "terminal", "event": "done"}},
            {"op": "add_flow_node", "view": "cf", "node": {"kind": "terminal", "event": "error"}},
        )
        self.f, self.a, self.g, self.b, self.t_done, self.t_err = r.created
        self.doc = run(
            r.document,
            flow("s", "out", self.a),
            flow(self.a, "done", self.b),
            flow(self.a, "missed", self.t_err),
            flow(self.b, "done", self.t_done),
        ).document
        assert views_consistent(self.doc) == []


# --------------------------------------------------------------------------------------
# Data flow and the actions that follow it


def test_add_instance_adds_its_action() -> None:
    r = run(base(), {"op": "add_instance", "view": "df", "function": "F"})
    inst, act = r.created
    assert (inst[0], act[0]) == ("i", "a")
    node = df(r.document).nodes[0]
    assert (node.id, node.name, node.kind) == (inst, "F", "instance")
    assert action_of(r.document, inst).id == act
    assert action_of(r.document, inst).scope is None
    assert r.diff.added == [inst, act]
    assert views_consistent(r.document) == []


def test_default_instance_names_count_up() -> None:
    r = run(base(), *[{"op": "add_instance", "view": "df", "function": "F"}] * 3)
    assert [n.name for n in df(r.document).nodes] == ["F", "F2", "F3"]


def test_explicit_name_must_be_unique() -> None:
    doc = run(base(), {"op": "add_instance", "view": "df", "function": "F", "name": "A"}).document
    err = fails(
        doc, "name_taken", {"op": "add_instance", "view": "df", "function": "G", "name": "A"}
    )
    assert err.element == df(doc).nodes[0].id


def test_add_instance_into_a_parallel_path() -> None:
    r = run(
        base(), {"op": "add_flow_node", "view": "cf", "node": {"kind": "parallel", "paths": [None]}}
    )
    _par, path, _start = r.created
    r2 = run(r.document, {"op": "add_instance", "view": "df", "function": "G", "scope": path})
    assert action_of(r2.document, r2.created[0]).scope == path
    fails(
        r.document,
        "unknown_element",
        {"op": "add_instance", "view": "df", "function": "G", "scope": "nope"},
    )


def test_add_instance_of_unknown_function() -> None:
    fails(base(), "unknown_reference", {"op": "add_instance", "view": "df", "function": "Nope"})


def test_add_device_adds_it_to_the_uses_list_and_removing_takes_it_out() -> None:
    r = run(
        base(),
        {"op": "add_device", "view": "df", "device_type": "Axis", "name": "x"},
        {"op": "add_device", "view": "df", "device_type": "Axis", "name": "y"},
    )
    x, y = r.created
    assert cf(r.document).uses == [x, y]
    r2 = run(r.document, {"op": "reorder_uses", "view": "cf", "uses": [y, x]})
    assert cf(r2.document).uses == [y, x]
    fails(r.document, "not_allowed", {"op": "reorder_uses", "view": "cf", "uses": [x]})
    r3 = run(r2.document, {"op": "remove_node", "view": "df", "node": x})
    assert cf(r3.document).uses == [y]
    assert views_consistent(r3.document) == []


def test_connecting_two_instances_merges_their_actions() -> None:
    c = Chain()
    r = run(c.doc, conn(c.f, c.g))
    doc = r.document
    merged = action_of(doc, c.f)
    assert merged.id == c.a and merged.instances == [c.f, c.g]
    assert c.b not in {n.id for n in cf(doc).nodes}
    # The connection a.done → b was between the merged actions: it goes. b's done is the
    # set's done; F's other event becomes `F.missed`.
    assert flows(doc) == {("s", "out", c.a), (c.a, "done", c.t_done), (c.a, "F.missed", c.t_err)}
    assert out_ports(doc, "cf", c.a) == ["done", "error", "F.missed"]
    assert r.diff.removed == [c.b, next(x.id for x in cf(c.doc).connections if x.target == c.b)]
    assert views_consistent(doc) == []


def test_merging_redirects_incoming_connections_and_unites_external_events() -> None:
    c = Chain()
    r = run(
        c.doc,
        {
            "op": "add_external_event",
            "view": "cf",
            "action": c.a,
            "name": "abort",
            "condition": "x",
        },
        {
            "op": "add_external_event",
            "view": "cf",
            "action": c.b,
            "name": "abort",
            "condition": "y",
        },
        {"op": "add_flow_node", "view": "cf", "node": {"kind": "end"}},
    )
    x_a, x_b, end = r.created
    doc = run(r.document, flow(c.b, "abort", end), flow(c.a, "abort", c.t_done)).document
    # Merge F's set into G's: connect G → F (the source's action comes first).
    r3 = run(doc, conn(c.g, c.f))
    merged = action_of(r3.document, c.f)
    assert merged.id == c.b
    assert merged.instances == [c.g, c.f]
    assert [(x.id, x.name) for x in merged.external] == [(x_b, "abort"), (x_a, "abort2")]
    got = flows(r3.document)
    assert (c.b, "abort", end) in got
    assert (c.b, "abort2", c.t_done) in got
    assert ("s", "out", c.b) in got  # start → a now leads to the merged action
    assert (c.b, "F.missed", c.t_err) in got
    assert views_consistent(r3.document) == []


def test_two_connections_on_one_out_port_keep_the_first_actions() -> None:
    c = Chain()
    r = run(
        c.doc,
        {"op": "add_instance", "view": "df", "function": "G"},
        {"op": "add_flow_node", "view": "cf", "node": {"kind": "end"}},
    )
    g2, a2, end = r.created
    doc = run(r.document, flow(a2, "done", end)).document
    r2 = run(doc, conn(c.g, g2))  # b.done → t_done and a2.done → end both become `done`
    assert (c.b, "done", c.t_done) in flows(r2.document)
    assert (c.b, "done", end) not in flows(r2.document)
    undone = apply_diff(r2.document, invert(r2.diff))
    assert dumps(undone) == dumps(doc)


def test_inserting_a_variable_splits_the_action_again() -> None:
    c = Chain()
    merged = run(c.doc, conn(c.f, c.g))
    connection = merged.created[0]
    r = run(
        merged.document,
        {"op": "insert_variable", "view": "df", "connection": connection, "type": "REAL"},
    )
    var, new_conn, new_action = r.created
    doc = r.document
    assert isinstance(df(doc).nodes[-1], VariableNode) and df(doc).nodes[-1].id == var
    by_id = {x.id: x for x in df(doc).connections}
    assert by_id[connection].sinks[0].node == var
    assert by_id[new_conn].source.node == var and by_id[new_conn].sinks[0].node == c.g
    assert action_of(doc, c.f).id == c.a and action_of(doc, c.f).instances == [c.f]
    assert action_of(doc, c.g).id == new_action
    # F's action keeps its connections; `F.missed` is `missed` again.
    assert flows(doc) == {("s", "out", c.a), (c.a, "done", c.t_done), (c.a, "missed", c.t_err)}
    assert views_consistent(doc) == []


def test_disconnect_splits_and_moves_instance_events_to_the_new_action() -> None:
    c = Chain()
    merged = run(c.doc, conn(c.g, c.f))  # G first: the merged action is b
    doc = merged.document
    assert flows(doc) >= {(c.b, "F.missed", c.t_err)}
    r = run(doc, {"op": "disconnect", "view": "df", "connection": merged.created[0]})
    new = r.created[0]
    assert action_of(r.document, c.g).id == c.b
    assert action_of(r.document, c.f).id == new
    assert (new, "missed", c.t_err) in flows(r.document)
    assert views_consistent(r.document) == []


def test_add_and_remove_sink() -> None:
    c = Chain()
    r = run(c.doc, {"op": "add_variable", "view": "df", "type": "REAL", "name": "v"})
    var = r.created[0]
    r2 = run(
        r.document,
        {
            "op": "connect",
            "view": "df",
            "source": {"node": c.f, "path": ["y"]},
            "sinks": [{"node": var}],
        },
    )
    connection = r2.created[0]
    assert len(actions(r2.document)) == 2  # instance → variable: no data triggering
    r3 = run(
        r2.document,
        {
            "op": "add_sink",
            "view": "df",
            "connection": connection,
            "sink": {"node": c.g, "path": ["u"]},
        },
    )
    assert len(actions(r3.document)) == 1
    r4 = run(
        r3.document,
        {
            "op": "remove_sink",
            "view": "df",
            "connection": connection,
            "sink": {"node": c.g, "path": ["u"]},
        },
    )
    assert len(actions(r4.document)) == 2
    r5 = run(
        r4.document,
        {"op": "remove_sink", "view": "df", "connection": connection, "sink": {"node": var}},
    )
    assert df(r5.document).connections == []  # its last sink: the connection goes


def test_removing_an_instance_rejoins_the_control_flow() -> None:
    c = Chain()
    doc = run(
        c.doc, {"op": "disconnect_flow", "view": "cf", "connection": cf(c.doc).connections[2].id}
    ).document
    # a has one connected out-port (done → b): start → a becomes start → b.
    r = run(doc, {"op": "remove_node", "view": "df", "node": c.f})
    assert flows(r.document) == {("s", "out", c.b), (c.b, "done", c.t_done)}
    assert c.a in r.diff.removed and c.f in r.diff.removed
    assert views_consistent(r.document) == []


def test_removing_an_instance_with_several_connected_out_ports_drops_incoming() -> None:
    c = Chain()
    r = run(c.doc, {"op": "remove_node", "view": "df", "node": c.f})
    assert flows(r.document) == {(c.b, "done", c.t_done)}


def test_removing_an_action_removes_its_instances() -> None:
    c = Chain()
    r = run(c.doc, {"op": "remove_node", "view": "cf", "node": c.b})
    assert c.g not in {n.id for n in df(r.document).nodes}
    # b had one connected out-port: a.done, which led to b, now leads to b's target.
    assert flows(r.document) == {
        ("s", "out", c.a),
        (c.a, "done", c.t_done),
        (c.a, "missed", c.t_err),
    }


def test_removing_a_node_removes_its_connections() -> None:
    c = Chain()
    r = run(
        c.doc,
        {"op": "add_variable", "view": "df", "type": "REAL"},
        {"op": "add_instance", "view": "df", "function": "G"},
    )
    var, g2, _a2 = r.created
    r2 = run(
        r.document,
        {
            "op": "connect",
            "view": "df",
            "source": {"node": c.f, "path": ["y"]},
            "sinks": [{"node": var}, {"node": g2, "path": ["u"]}],
        },
        {
            "op": "connect",
            "view": "df",
            "source": {"node": var},
            "sinks": [{"node": c.g, "path": ["u"]}],
        },
    )
    c1, c2 = r2.created
    r3 = run(r2.document, {"op": "remove_node", "view": "df", "node": var})
    kept = {x.id: x for x in df(r3.document).connections}
    assert c2 not in kept  # lost its source
    assert [s.node for s in kept[c1].sinks] == [g2]  # lost one sink, keeps the other
    assert views_consistent(r3.document) == []


def test_rename_instance_renames_its_ports_in_a_set() -> None:
    c = Chain()
    doc = run(c.doc, conn(c.f, c.g)).document
    r = run(doc, {"op": "rename", "view": "df", "element": c.f, "name": "Feed"})
    assert (c.a, "Feed.missed", c.t_err) in flows(r.document)
    fails(doc, "name_taken", {"op": "rename", "view": "df", "element": c.f, "name": "G"})


def test_instance_settings() -> None:
    c = Chain()
    r = run(
        c.doc,
        {"op": "set_attribute", "view": "df", "node": c.f, "name": "K", "value": "2.0"},
        {"op": "set_array_length", "view": "df", "node": c.f, "length": 3},
    )
    node = df(r.document).nodes[0]
    assert node.attributes == {"K": "2.0"} and node.array_length == 3
    assert r.diff.updated == [c.f]
    r2 = run(
        r.document, {"op": "set_attribute", "view": "df", "node": c.f, "name": "K", "value": None}
    )
    assert df(r2.document).nodes[0].attributes == {}
    fails(c.doc, "not_allowed", {"op": "set_generic", "view": "df", "node": c.f, "generic": {}})


# --------------------------------------------------------------------------------------
# Control flow


def test_parallel_paths_get_their_own_start_and_removal_takes_everything() -> None:
    r = run(
        base(),
        {
            "op": "add_flow_node",
            "view": "cf",
            "node": {"kind": "parallel", "paths": ["a", "b"], "join": "first"},
        },
    )
    par, p1, p2, s1, s2 = r.created
    starts = {n.id: n.scope for n in cf(r.document).nodes if isinstance(n, StartNode)}
    assert starts == {"s": None, s1: p1, s2: p2}
    r2 = run(r.document, {"op": "add_instance", "view": "df", "function": "F", "scope": p2})
    inst = r2.created[0]
    r3 = run(r2.document, {"op": "remove_node", "view": "cf", "node": par})
    assert [n.id for n in cf(r3.document).nodes] == ["s"]
    assert df(r3.document).nodes == []
    assert inst in r3.diff.removed


def test_add_and_remove_path() -> None:
    r = run(base(), {"op": "add_flow_node", "view": "cf", "node": {"kind": "parallel"}})
    par, p1, _s1 = r.created
    r2 = run(r.document, {"op": "add_path", "view": "cf", "node": par, "name": "two"})
    p2, s2 = r2.created
    r3 = run(r2.document, {"op": "remove_path", "view": "cf", "node": par, "path": p2})
    assert s2 not in {n.id for n in cf(r3.document).nodes}
    fails(r3.document, "not_allowed", {"op": "remove_path", "view": "cf", "node": par, "path": p1})


def test_one_connection_per_out_port() -> None:
    c = Chain()
    err = fails(c.doc, "port_taken", flow(c.a, "done", c.t_done))
    assert err.element == cf(c.doc).connections[1].id
    fails(c.doc, "unknown_port", flow(c.a, "finished", c.t_done))
    fails(c.doc, "not_allowed", flow(c.b, "error", "s"))
    fails(c.doc, "unknown_element", flow(c.b, "error", "nope"))


def test_source_drives_an_action() -> None:
    c = Chain()
    r = run(
        c.doc,
        {
            "op": "add_flow_node",
            "view": "cf",
            "node": {"kind": "source", "trigger": {"kind": "timer", "period": "0.02"}},
        },
    )
    src = r.created[0]
    assert out_ports(r.document, "cf", src) == ["event"]
    fails(r.document, "not_allowed", flow(src, "event", c.t_done))
    r2 = run(
        r.document,
        flow(src, "event", c.b),
        {"op": "add_external_event", "view": "cf", "action": c.a, "name": "tick", "source": src},
    )
    x = r2.created[1]
    assert out_ports(r2.document, "cf", c.a) == ["done", "missed", "error", "tick"]
    r3 = run(r2.document, {"op": "remove_node", "view": "cf", "node": src})
    assert action_of(r3.document, c.f).external == []
    assert x in r3.diff.removed


def test_external_event_rename_and_remove_carry_the_connection() -> None:
    c = Chain()
    r = run(
        c.doc,
        {
            "op": "add_external_event",
            "view": "cf",
            "action": c.b,
            "name": "stop",
            "condition": "x > 1",
        },
    )
    x = r.created[0]
    doc = run(r.document, flow(c.b, "stop", c.t_err)).document
    fails(
        doc,
        "name_taken",
        {"op": "add_external_event", "view": "cf", "action": c.b, "name": "done", "condition": "b"},
    )
    r2 = run(doc, {"op": "rename", "view": "cf", "element": x, "name": "halt"})
    assert (c.b, "halt", c.t_err) in flows(r2.document)
    r3 = run(r2.document, {"op": "remove_external_event", "view": "cf", "action": c.b, "event": x})
    assert (c.b, "halt", c.t_err) not in flows(r3.document)


def test_update_case_branches_drops_connections_of_removed_branches() -> None:
    c = Chain()
    r = run(
        c.doc,
        {"op": "add_flow_node", "view": "cf", "node": {"kind": "case", "branches": ["a", "b"]}},
    )
    case, b1, b2 = r.created
    doc = run(r.document, flow(case, b1, c.t_done), flow(case, "else", c.t_err)).document
    r2 = run(
        doc,
        {
            "op": "update_flow_node",
            "view": "cf",
            "node": case,
            "branches": [{"id": b2, "condition": "b"}, {"condition": "c"}],
        },
    )
    node = next(n for n in cf(r2.document).nodes if n.id == case)
    assert [b.condition for b in node.branches] == ["b", "c"]
    assert (case, b1, c.t_done) not in flows(r2.document)
    assert (case, "else", c.t_err) in flows(r2.document)
    fails(doc, "wrong_kind", {"op": "update_flow_node", "view": "cf", "node": case, "join": "all"})


def test_wrap_in_parallel() -> None:
    c = Chain()
    r = run(c.doc, {"op": "wrap_in_parallel", "view": "cf", "nodes": [c.a, c.b], "join": "first"})
    par, path, start, end = r.created[:4]
    doc = r.document
    scopes = {n.id: n.scope for n in cf(doc).nodes}
    assert scopes[c.a] == scopes[c.b] == scopes[start] == scopes[end] == path
    assert scopes[par] is None
    got = flows(doc)
    assert ("s", "out", par) in got  # incoming from outside: to the block
    assert (start, "out", c.a) in got  # the block's start leads to the entry
    assert (c.a, "missed", end) in got and (c.b, "done", end) in got
    assert (par, "done", c.t_done) not in got  # two different exits: the user decides
    assert views_consistent(doc) == []
    fails(c.doc, "not_allowed", {"op": "wrap_in_parallel", "view": "cf", "nodes": ["s"]})


def test_wrap_with_one_exit_continues_after_the_block() -> None:
    c = Chain()
    doc = run(
        c.doc, {"op": "disconnect_flow", "view": "cf", "connection": cf(c.doc).connections[2].id}
    ).document
    r = run(doc, {"op": "wrap_in_parallel", "view": "cf", "nodes": [c.a, c.b]})
    par = r.created[0]
    assert (par, "done", c.t_done) in flows(r.document)


def test_move_to_scope_drops_connections_that_would_cross_scopes() -> None:
    c = Chain()
    r = run(c.doc, {"op": "add_flow_node", "view": "cf", "node": {"kind": "parallel"}})
    par, path, _start = r.created
    r2 = run(r.document, {"op": "move_to_scope", "view": "cf", "node": c.t_err, "scope": path})
    assert (c.a, "missed", c.t_err) not in flows(r2.document)
    fails(
        r.document, "not_allowed", {"op": "move_to_scope", "view": "cf", "node": par, "scope": path}
    )
    fails(
        r.document, "not_allowed", {"op": "move_to_scope", "view": "cf", "node": "s", "scope": path}
    )


def test_start_and_body_rules() -> None:
    doc = base()
    fails(doc, "not_allowed", {"op": "add_flow_node", "view": "cf", "node": {"kind": "start"}})
    fails(doc, "not_allowed", {"op": "remove_node", "view": "cf", "node": "s"})
    fails(doc, "not_allowed", {"op": "add_flow_node", "view": "cf", "node": {"kind": "body"}})
    dt = doc.device_types[0].id
    r = run(
        doc,
        {"op": "set_implementation", "declaration": dt, "implementation": {"kind": "composite"}},
    )
    impl = r.document.device_types[0].implementation
    assert isinstance(impl, CompositeImpl)
    r2 = run(
        r.document, {"op": "add_flow_node", "view": impl.controlflow.id, "node": {"kind": "body"}}
    )
    assert out_ports(r2.document, impl.controlflow.id, r2.created[0]) == ["out"]


# --------------------------------------------------------------------------------------
# Declarations


def test_set_implementation_creates_two_views_with_a_start() -> None:
    doc = base()
    fn = doc.functions[0].id
    r = run(
        doc,
        {"op": "set_implementation", "declaration": fn, "implementation": {"kind": "composite"}},
    )
    dfv, cfv, start = r.created
    impl = r.document.functions[0].implementation
    assert isinstance(impl, CompositeImpl)
    assert (impl.dataflow.id, impl.controlflow.id) == (dfv, cfv)
    assert impl.controlflow.nodes == [StartNode(id=start)]
    r2 = run(r.document, {"op": "add_port_node", "view": dfv, "port": "u"})
    assert r2.document.functions[0].implementation.dataflow.nodes[0].port == "u"  # type: ignore[union-attr]
    fails(r.document, "unknown_reference", {"op": "add_port_node", "view": dfv, "port": "nope"})
    fails(r.document, "not_allowed", {"op": "add_port_node", "view": "df", "port": "u"})
    fails(r.document, "wrong_view", {"op": "add_port_node", "view": cfv, "port": "u"})
    fails(
        r.document,
        "not_allowed",
        {"op": "set_implementation", "declaration": fn, "implementation": {"kind": "composite"}},
    )
    r3 = run(
        r.document,
        {
            "op": "set_implementation",
            "declaration": fn,
            "implementation": {"kind": "primitive", "symbol": "f"},
        },
    )
    assert r3.document.functions[0].implementation.symbol == "f"  # type: ignore[union-attr]


def test_renaming_a_function_and_its_ports_updates_instances() -> None:
    c = Chain()
    doc = run(c.doc, conn(c.f, c.g)).document
    fn = doc.functions[0]
    r = run(
        doc,
        {
            "op": "update_function",
            "function": fn.id,
            "name": "Feeder",
            "outputs": [{"id": fn.outputs[0].id, "name": "out", "type": "REAL"}],
        },
    )
    node = df(r.document).nodes[0]
    assert node.function == "Feeder"
    assert df(r.document).connections[0].source.path == ["out"]
    r2 = run(doc, {"op": "rename", "element": fn.inputs[0].id, "name": "w"})
    assert df(r2.document).connections[0].sinks == df(doc).connections[0].sinks  # G's input
    fails(doc, "name_taken", {"op": "rename", "element": fn.id, "name": "G"})


def test_renaming_events_carries_the_connections() -> None:
    c = Chain()
    fn = c.doc.functions[0].id
    r = run(
        c.doc,
        {
            "op": "update_function",
            "function": fn,
            "events": ["ok", "lost"],
            "events_renamed": {"done": "ok", "missed": "lost"},
        },
    )
    assert flows(r.document) == {
        ("s", "out", c.a),
        (c.a, "ok", c.b),
        (c.a, "lost", c.t_err),
        (c.b, "done", c.t_done),
    }
    r2 = run(c.doc, {"op": "update_function", "function": fn, "events": ["done"]})
    assert (c.a, "missed", c.t_err) not in flows(r2.document)  # the event is gone
    fails(
        c.doc, "not_allowed", {"op": "update_function", "function": fn, "events": ["done", "error"]}
    )


def test_declarations_add_update_remove() -> None:
    doc = base()
    r = run(
        doc,
        {"op": "add_import", "library": "std"},
        {"op": "add_type", "decl": {"kind": "enum", "name": "Mode", "values": ["off", "on"]}},
        {"op": "add_attribute", "decl": {"name": "T", "type": "REAL", "value": "0.02"}},
        {
            "op": "add_attribute",
            "owner": doc.functions[0].id,
            "decl": {"name": "K", "type": "REAL"},
        },
    )
    ty, at, at2 = r.created
    d = r.document
    assert d.imports[0].library == "std"
    assert d.types[0].id == ty and d.types[0].name == "Mode"
    assert d.attributes[0].id == at and d.functions[0].attributes[0].id == at2
    r2 = run(
        d,
        {
            "op": "update_type",
            "type": ty,
            "decl": {"kind": "subrange", "name": "Mode", "base": "INTEGER", "low": 0, "high": 1},
        },
        {
            "op": "update_attribute",
            "attribute": at2,
            "decl": {"name": "K", "type": "REAL", "value": "2.0"},
        },
    )
    assert r2.document.types[0].kind == "subrange" and r2.document.types[0].id == ty
    assert r2.document.functions[0].attributes[0].value == "2.0"
    r3 = run(
        r2.document,
        {"op": "remove_type", "type": ty},
        {"op": "remove_attribute", "attribute": at},
        {"op": "remove_import", "library": "std"},
    )
    assert r3.document.types == [] and r3.document.attributes == [] and r3.document.imports == []
    fails(
        d, "name_taken", {"op": "add_type", "decl": {"kind": "enum", "name": "F", "values": ["a"]}}
    )
    fails(d, "name_taken", {"op": "add_import", "library": "std"})
    fails(d, "name_taken", {"op": "add_attribute", "decl": {"name": "T", "type": "REAL"}})


def test_function_in_use_cannot_be_removed() -> None:
    c = Chain()
    err = fails(c.doc, "in_use", {"op": "remove_function", "function": c.doc.functions[0].id})
    assert err.element == c.f
    r = run(base(), {"op": "remove_function", "function": base().functions[1].id})
    assert [f.name for f in r.document.functions] == ["F"]


# --------------------------------------------------------------------------------------
# Layout


def test_layout_is_kept_apart_and_follows_removals() -> None:
    c = Chain()
    r = run(
        c.doc,
        {"op": "set_box", "view": "df", "element": c.f, "box": {"x": 10, "y": 20}},
        {"op": "set_box", "view": "cf", "element": c.a, "box": {"x": 1, "y": 2, "w": 3, "h": 4}},
    )
    assert r.document.layout["df"][c.f].x == 10
    assert r.diff.updated == [c.f, c.a]
    r2 = run(r.document, {"op": "remove_node", "view": "df", "node": c.f})
    assert r2.document.layout == {}
    fails(
        c.doc,
        "unknown_element",
        {"op": "set_box", "view": "df", "element": c.a, "box": {"x": 0, "y": 0}},
    )
    fails(c.doc, "unknown_element", {"op": "clear_box", "view": "df", "element": c.f})


# --------------------------------------------------------------------------------------
# Atomicity, errors, diffs, undo/redo, ids


def test_a_failing_operation_leaves_the_document_untouched() -> None:
    c = Chain()
    before = dumps(c.doc)
    with pytest.raises(OperationError) as info:
        run(
            c.doc,
            {"op": "add_instance", "view": "df", "function": "G"},
            conn(c.f, c.g),
            {"op": "remove_node", "view": "df", "node": "nope"},
        )
    assert info.value.code == "unknown_element" and info.value.element == "nope"
    assert dumps(c.doc) == before
    with pytest.raises(OperationError):
        run(
            c.doc, {"op": "batch", "ops": [conn(c.f, c.g), {"op": "remove_import", "library": "x"}]}
        )
    assert dumps(c.doc) == before


def test_a_number_is_no_boolean_at_any_depth() -> None:
    # The schema says boolean: 0 or 1 are refused as in the schema, in a batch too (a
    # lax parse took 0 for false, which schemathesis reported as ST201).
    for ops in (
        [{"op": "add_function", "name": "F", "generic": 0}],
        [{"op": "batch", "ops": [{"op": "add_function", "name": "F", "generic": 1}]}],
    ):
        with pytest.raises(OperationError) as info:
            parse_operations(ops)
        assert info.value.code == "invalid" and "generic" in str(info.value)
    assert parse_operations([{"op": "add_function", "name": "F", "generic": True}])


def test_views_are_checked() -> None:
    c = Chain()
    fails(c.doc, "unknown_view", {"op": "add_variable", "view": "nope", "type": "REAL"})
    fails(c.doc, "wrong_view", {"op": "add_variable", "view": "cf", "type": "REAL"})
    fails(c.doc, "wrong_view", {"op": "add_flow_node", "view": "df", "node": {"kind": "end"}})
    fails(c.doc, "wrong_kind", {"op": "update_variable", "view": "df", "node": c.f, "type": "REAL"})


def test_wire_form_round_trips() -> None:
    op = parse_operation({"op": "add_instance", "view": "df", "function": "F", "name": "A"})
    again = parse_operation(json.loads(op.model_dump_json()))
    assert again == op
    schema = operations_schema()
    assert "add_instance" in json.dumps(schema)
    with pytest.raises(OperationError) as info:
        parse_operation({"op": "no_such_op"})
    assert info.value.code == "invalid"


def test_diff_addresses_records_by_id() -> None:
    c = Chain()
    r = run(c.doc, conn(c.f, c.g))
    paths = [ch.path for ch in r.diff.changes]
    assert ["body", "dataflow", "connections"] in paths
    assert ["body", "controlflow", "nodes", c.a, "instances"] in paths
    assert ["next_id"] in paths
    kinds = {type(ch) for ch in r.diff.changes}
    assert kinds == {AddRecord, RemoveRecord, ReplaceValue}
    assert Diff.model_validate_json(r.diff.model_dump_json()) == r.diff


def test_undo_and_redo_are_operations() -> None:
    c = Chain()
    r = run(c.doc, conn(c.f, c.g))
    undo = run(r.document, {"op": "apply_diff", "diff": invert(r.diff).model_dump()})
    expect = c.doc.model_copy(update={"next_id": r.document.next_id})
    assert dumps(undo.document) == dumps(expect)  # ids are never handed out twice
    redo = run(undo.document, {"op": "apply_diff", "diff": r.diff.model_dump()})
    assert dumps(redo.document) == dumps(r.document)
    # A stale diff does not apply.
    fails(c.doc, "diff_mismatch", {"op": "apply_diff", "diff": invert(r.diff).model_dump()})
    # A new id after undo is a new id.
    after = run(undo.document, {"op": "add_instance", "view": "df", "function": "G"})
    assert not set(after.created) & set(r.created)


def test_ids_are_not_reused_even_if_taken_by_hand() -> None:
    doc = base()
    taken = f"i{doc.next_id}"
    doc = doc.model_copy(
        update={"body": Body(dataflow=DataFlowView(id=taken), controlflow=cf(doc))}
    )
    r = run(doc, {"op": "add_instance", "view": taken, "function": "F"})
    assert r.created[0] != taken


def test_diff_and_invert_round_trip() -> None:
    a = Chain().doc
    b = run(a, conn(a.body.dataflow.nodes[0].id, a.body.dataflow.nodes[1].id)).document  # type: ignore[union-attr]
    b = run(b, {"op": "set_box", "view": "cf", "element": "s", "box": {"x": 1, "y": 1}}).document
    d = diff_of(a, b)
    assert dumps(apply_diff(a, d)) == dumps(b)
    assert dumps(apply_diff(b, invert(d))) == dumps(a)
    with pytest.raises(DiffError):
        apply_diff(a, invert(d))


def test_diff_reorders_and_types_exactly() -> None:
    a = {
        "xs": [{"id": "a", "v": 1}, {"id": "b", "v": 2}, {"id": "c", "v": 3}],
        "m": {"p": 1, "q": 2},
    }
    b = {"xs": [{"id": "c", "v": 3}, {"id": "a", "v": 1.0}, {"id": "d"}], "m": {"q": 2, "p": 1}}
    from blocks._diff import apply_json

    d = diff_of(a, b)
    assert json.dumps(apply_json(a, d)) == json.dumps(b)
    assert json.dumps(apply_json(b, invert(d))) == json.dumps(a)


def test_end_node_kind() -> None:
    r = run(base(), {"op": "add_flow_node", "view": "cf", "node": {"kind": "end"}})
    assert isinstance(cf(r.document).nodes[-1], EndNode)
    assert not any(isinstance(n, ParallelNode) for n in cf(r.document).nodes)


def test_undo_applies_when_a_client_wrote_numbers_back_without_their_point() -> None:
    # JavaScript reads 200.0 as 200; the inverted diff it sends back must still apply.
    from blocks import new_program
    from blocks._diff import invert
    from blocks._ops import ApplyDiff, Diff, SetBox, apply_ops

    doc = new_program("P")
    moved = apply_ops(doc, SetBox(view="cf2", element="s3", box={"x": 200.0, "y": 10.0}))
    wire = invert(moved.diff).model_dump(mode="json")

    def strip(v: object) -> object:
        if isinstance(v, float) and v.is_integer():
            return int(v)
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items()}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    undone = apply_ops(moved.document, ApplyDiff(diff=Diff.model_validate(strip(wire))))
    assert undone.document.layout == doc.layout


def test_every_operation_kind_has_exactly_one_handler() -> None:
    """The editor's table (blocks/_ops/editor.py) against the operation schema: one handler
    per kind of `Operation`, each taking that kind's model, none for anything else, and
    every handler method of the editor in the table once."""
    from typing import get_args, get_type_hints

    from blocks._ops import HANDLERS, Editor, Operation

    models = get_args(get_args(Operation)[0])
    kinds = {m.model_fields["op"].default: m for m in models}
    assert len(kinds) == len(models)
    assert sorted(operations_schema()["discriminator"]["mapping"]) == sorted(kinds)
    assert sorted(HANDLERS) == sorted(kinds)
    for kind, handler in HANDLERS.items():
        assert get_type_hints(handler)["op"] is kinds[kind], kind
    handlers = list(HANDLERS.values())
    assert len(set(handlers)) == len(handlers)
    methods = {getattr(Editor, n) for n in dir(Editor) if n.startswith("_op_")}
    assert methods == set(handlers)
