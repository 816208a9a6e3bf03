"""Random editing sessions: whatever the user does, the two views stay consistent, a
failing operation changes nothing, and the inverted diffs, applied in reverse order,
give back the document the session started from, exactly."""

from __future__ import annotations

import json
import os
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, rule

from blocks import Part, build, dumps, parts, views_consistent
from blocks._diff import Diff, apply_diff, apply_json, invert
from blocks._diff import diff as json_diff
from blocks._ops import (
    OperationError,
    apply_ops,
    out_ports,
    parse_operation,
    parse_operations,
)
from blocks.model import (
    ActionNode,
    Body,
    CaseNode,
    DeviceNode,
    Document,
    InstanceNode,
    ParallelNode,
    VariableNode,
)


def action_ports_without_external(doc: Document, part: Part, action: ActionNode) -> list[str]:
    bare = action.model_copy(update={"external": []})
    view = part.controlflow.model_copy(
        update={"nodes": [bare if n.id == action.id else n for n in part.controlflow.nodes]}
    )
    body = Body(dataflow=part.dataflow, controlflow=view)
    probe = Document(kind="program", name="probe", functions=doc.functions, body=body)
    return out_ports(probe, view.id, action.id)


SETTINGS = settings(
    max_examples=300,
    deadline=None,
    stateful_step_count=30,
    derandomize=bool(os.environ.get("CI")) or bool(os.environ.get("DUALFLOW_DERANDOMIZE")),
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    print_blob=True,
)


def start_document() -> Document:
    dr = build.Drawing()
    dr.start(id="s")
    doc = build.program("P", dr, imports=())
    port = {"type": "REAL"}
    ops = parse_operations(
        [
            {
                "op": "add_function",
                "name": "F",
                "inputs": [{"name": "u", **port}],
                "outputs": [{"name": "y", **port}],
                "events": ["done", "missed"],
            },
            {
                "op": "add_function",
                "name": "G",
                "inputs": [{"name": "u", **port}],
                "outputs": [{"name": "y", **port}],
            },
            {"op": "add_device_type", "name": "Axis", "fields": [{"name": "pos", **port}]},
            {"op": "add_instance", "view": "df", "function": "F"},
            {"op": "add_instance", "view": "df", "function": "G"},
            {"op": "add_device", "view": "df", "device_type": "Axis"},
        ]
    )
    return apply_ops(doc, ops).document


NAMES = ["A", "B", "F", "F2", "done", "missed", "abort"]


def _ids(items: Any) -> list[str]:
    return [x.id for x in items]


def _endpoint(node: Any, role: str) -> dict[str, Any]:
    if isinstance(node, InstanceNode):
        return {"node": node.id, "path": ["y" if role == "source" else "u"]}
    if isinstance(node, DeviceNode):
        return {"node": node.id, "path": ["pos"]}
    return {"node": node.id, "path": []}


def _draw_op(data: st.DataObject, doc: Document) -> dict[str, Any]:
    all_parts = list(parts(doc))
    # Mostly the program, sometimes a composite function's own views.
    part: Part = all_parts[0]
    if len(all_parts) > 1 and data.draw(st.integers(0, 3)) == 0:
        part = all_parts[data.draw(st.integers(1, len(all_parts) - 1))]
    df, cf = part.dataflow, part.controlflow
    dnodes = list(df.nodes)
    cnodes = list(cf.nodes)
    paths = [p.id for n in cnodes if isinstance(n, ParallelNode) for p in n.paths]
    scopes: list[str | None] = [None, *paths]
    actions = [n for n in cnodes if isinstance(n, ActionNode)]

    def pick(items: list[Any], junk: Any = None) -> Any:
        if not items:
            return junk
        return items[data.draw(st.integers(0, len(items) - 1))]

    kind = data.draw(
        st.sampled_from(
            [
                "add_instance",
                "add_instance",
                "add_device",
                "add_variable",
                "remove_node_df",
                "remove_node_cf",
                "connect",
                "connect",
                "connect",
                "disconnect",
                "add_sink",
                "remove_sink",
                "insert_variable",
                "rename",
                "add_flow_node",
                "connect_flow",
                "connect_flow",
                "disconnect_flow",
                "add_external_event",
                "remove_external_event",
                "wrap",
                "move",
                "reorder_uses",
                "add_path",
                "remove_path",
                "update_case",
                "set_box",
                "clear_box",
                "composite",
                "update_function",
                "batch",
            ]
        )
    )
    view_df, view_cf = df.id, cf.id
    if kind == "add_instance":
        return {
            "op": "add_instance",
            "view": view_df,
            "function": pick(["F", "G", "F", "Nope"]),
            "scope": pick(scopes),
        }
    if kind == "add_device":
        return {"op": "add_device", "view": view_df, "device_type": "Axis"}
    if kind == "add_variable":
        return {"op": "add_variable", "view": view_df, "type": "REAL", "name": pick(NAMES)}
    if kind == "remove_node_df":
        return {"op": "remove_node", "view": view_df, "node": pick(_ids(dnodes), "zz")}
    if kind == "remove_node_cf":
        return {"op": "remove_node", "view": view_cf, "node": pick(_ids(cnodes), "zz")}
    if kind == "connect":
        if not dnodes:
            return {"op": "connect", "view": view_df, "source": {"node": "zz"}, "sinks": []}
        insts = [n for n in dnodes if isinstance(n, InstanceNode)]
        # Mostly instance to instance: that is what merges actions.
        pool = insts if insts and data.draw(st.integers(0, 3)) else dnodes
        src = pick(pool)
        n = data.draw(st.integers(1, 2))
        sinks = [_endpoint(pick(pool), "sink") for _ in range(n)]
        return {
            "op": "connect",
            "view": view_df,
            "source": _endpoint(src, "source"),
            "sinks": sinks,
        }
    conns = list(df.connections)
    if kind == "disconnect":
        return {"op": "disconnect", "view": view_df, "connection": pick(_ids(conns), "zz")}
    if kind in ("add_sink", "remove_sink"):
        conn = pick(conns)
        if conn is None:
            return {"op": kind, "view": view_df, "connection": "zz", "sink": {"node": "zz"}}
        if kind == "add_sink":
            sink = _endpoint(pick(dnodes), "sink")
        else:
            sink = pick(conn.sinks).model_dump()
        return {"op": kind, "view": view_df, "connection": conn.id, "sink": sink}
    if kind == "insert_variable":
        inst_ids = {n.id for n in dnodes if isinstance(n, InstanceNode)}
        direct = [c for c in conns if c.source.node in inst_ids]
        return {
            "op": "insert_variable",
            "view": view_df,
            "connection": pick(_ids(direct or conns), "zz"),
            "type": "REAL",
        }
    if kind == "rename":
        named = [n for n in dnodes if isinstance(n, (InstanceNode, DeviceNode, VariableNode))]
        exts = [x for a in actions for x in a.external]
        if data.draw(st.booleans()) or not exts:
            return {
                "op": "rename",
                "view": view_df,
                "element": pick(_ids(named), "zz"),
                "name": pick(NAMES),
            }
        return {"op": "rename", "view": view_cf, "element": pick(exts).id, "name": pick(NAMES)}
    if kind == "add_flow_node":
        node = pick(
            [
                {"kind": "end"},
                {"kind": "terminal", "event": "done"},
                {"kind": "case", "branches": ["TRUE"]},
                {"kind": "wait", "conditions": [{"condition": "TRUE"}]},
                {"kind": "parallel", "paths": [None, "p"]},
                {"kind": "source", "trigger": {"kind": "timer", "period": "0.02"}},
                {"kind": "start"},
                {"kind": "body"},
            ]
        )
        return {"op": "add_flow_node", "view": view_cf, "node": node, "scope": pick(scopes)}
    if kind == "connect_flow":
        src = pick(cnodes)
        if src is None:
            return {"op": "connect_flow", "view": view_cf, "source": {"node": "zz", "port": "x"}}
        ports = out_ports(doc, view_cf, src.id) or ["out"]
        same = [n for n in cnodes if n.scope == src.scope and n.kind not in ("start", "source")]
        target = pick(same if data.draw(st.integers(0, 4)) else cnodes)
        return {
            "op": "connect_flow",
            "view": view_cf,
            "source": {"node": src.id, "port": pick(ports)},
            "target": target.id if target is not None else "zz",
        }
    if kind == "disconnect_flow":
        return {
            "op": "disconnect_flow",
            "view": view_cf,
            "connection": pick(_ids(cf.connections), "zz"),
        }
    if kind == "add_external_event":
        sources = [n.id for n in cnodes if n.kind == "source"]
        use_source = bool(sources) and data.draw(st.booleans())
        return {
            "op": "add_external_event",
            "view": view_cf,
            "action": pick(_ids(actions), "zz"),
            "name": pick(NAMES),
            **({"source": pick(sources)} if use_source else {"condition": "FALSE"}),
        }
    if kind == "remove_external_event":
        action = pick([a for a in actions if a.external] or actions)
        if action is None:
            return {"op": kind, "view": view_cf, "action": "zz", "event": "zz"}
        return {
            "op": kind,
            "view": view_cf,
            "action": action.id,
            "event": pick(_ids(action.external), "zz"),
        }
    if kind == "wrap":
        scope = pick(scopes)
        inside = [n.id for n in cnodes if n.scope == scope and n.kind != "start"]
        if not inside:
            inside = ["zz"]
        chosen = data.draw(st.lists(st.sampled_from(inside), min_size=1, max_size=3, unique=True))
        return {"op": "wrap_in_parallel", "view": view_cf, "nodes": chosen}
    if kind == "move":
        return {
            "op": "move_to_scope",
            "view": view_cf,
            "node": pick(_ids(cnodes), "zz"),
            "scope": pick(scopes),
        }
    if kind == "reorder_uses":
        uses = list(cf.uses)
        perm = data.draw(st.permutations(uses)) if uses else []
        if data.draw(st.integers(0, 5)) == 0:
            perm = [*perm, "zz"]
        return {"op": "reorder_uses", "view": view_cf, "uses": list(perm)}
    parallels = [n for n in cnodes if isinstance(n, ParallelNode)]
    if kind == "add_path":
        return {"op": "add_path", "view": view_cf, "node": pick(_ids(parallels), "zz")}
    if kind == "remove_path":
        block = pick(parallels)
        if block is None:
            return {"op": "remove_path", "view": view_cf, "node": "zz", "path": "zz"}
        return {
            "op": "remove_path",
            "view": view_cf,
            "node": block.id,
            "path": pick(_ids(block.paths)),
        }
    if kind == "update_case":
        cases = [n for n in cnodes if isinstance(n, CaseNode)]
        case = pick(cases)
        if case is None:
            return {"op": "update_flow_node", "view": view_cf, "node": "zz", "join": "all"}
        kept = [{"id": b.id, "condition": "x > 1"} for b in case.branches[1:]]
        return {
            "op": "update_flow_node",
            "view": view_cf,
            "node": case.id,
            "branches": [*kept, {"condition": "TRUE"}],
        }
    if kind == "set_box":
        view = pick([view_df, view_cf])
        elements = _ids(dnodes) if view == view_df else _ids(cnodes)
        return {
            "op": "set_box",
            "view": view,
            "element": pick(elements, "zz"),
            "box": {"x": 1.0, "y": 2.0},
        }
    if kind == "clear_box":
        boxes = [(v, e) for v, b in doc.layout.items() for e in b]
        if not boxes:
            return {"op": "clear_box", "view": view_cf, "element": "zz"}
        v, e = pick(boxes)
        return {"op": "clear_box", "view": v, "element": e}
    if kind == "composite":
        fn = pick(doc.functions)
        impl = pick([{"kind": "composite"}, None, {"kind": "primitive", "symbol": "x"}])
        return {"op": "set_implementation", "declaration": fn.id, "implementation": impl}
    if kind == "update_function":
        fn = pick([f for f in doc.functions if f.name == "F"] or doc.functions)
        events = pick([["done", "missed"], ["ok", "missed"], ["done"], ["done", "late"]])
        return {
            "op": "update_function",
            "function": fn.id,
            "events": events,
            "events_renamed": pick([{}, {"done": "ok"}, {"ok": "done"}]),
        }
    # batch: two operations, one gesture
    first = _draw_op(data, doc)
    return {"op": "batch", "label": "two", "ops": [first, _draw_op(data, doc)]}


class EditingSession(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.start = start_document()
        self.doc = self.start
        self.history: list[Diff] = []

    @rule(data=st.data())
    def edit(self, data: st.DataObject) -> None:
        raw = _draw_op(data, self.doc)
        before = dumps(self.doc)
        try:
            op = parse_operation(raw)
            result = apply_ops(self.doc, [op])
        except OperationError:
            assert dumps(self.doc) == before  # nothing changed
            return
        assert dumps(self.doc) == before  # the input is never changed
        assert dumps(apply_diff(self.doc, result.diff)) == dumps(result.document)
        assert result.document.next_id >= self.doc.next_id
        self.doc = result.document
        self.history.append(result.diff)

    @rule()
    def undo(self) -> None:
        if not self.history:
            return
        last = self.history[-1]
        previous = apply_diff(self.doc, invert(last))
        result = apply_ops(self.doc, [parse_operation({"op": "apply_diff", "diff": invert(last)})])
        # The same document as before the last edit, except that ids are never reused.
        expect = previous.model_copy(update={"next_id": self.doc.next_id})
        assert dumps(result.document) == dumps(expect)
        self.doc = result.document
        self.history.append(result.diff)

    @invariant()
    def views_consistent(self) -> None:
        assert views_consistent(self.doc) == []

    @invariant()
    def flow_well_formed(self) -> None:
        """What the operations promise beyond the V rules: every flow connection leaves
        an out-port its node has, one per out-port, inside one scope; external events
        are named apart from the other out-ports."""
        for part in parts(self.doc):
            cf = part.controlflow
            nodes = {n.id: n for n in cf.nodes}
            used: set[tuple[str, str]] = set()
            for c in cf.connections:
                key = (c.source.node, c.source.port)
                assert key not in used
                used.add(key)
                assert c.source.port in out_ports(self.doc, cf.id, c.source.node)
                assert nodes[c.source.node].scope == nodes[c.target].scope
            for n in cf.nodes:
                if isinstance(n, ActionNode):
                    ports = [
                        *action_ports_without_external(self.doc, part, n),
                        *(x.name for x in n.external),
                    ]
                    assert len(ports) == len(set(ports)), ports

    def teardown(self) -> None:
        doc = self.doc
        for d in reversed(self.history):
            doc = apply_diff(doc, invert(d))
        assert dumps(doc) == dumps(self.start)


TestEditingSession = pytest.mark.slow(EditingSession.TestCase)  # docs/testing.md
TestEditingSession.settings = SETTINGS


# --------------------------------------------------------------------------------------
# Diffs of arbitrary JSON trees with keyed collections

_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 3),
    st.sampled_from([0.0, 1.0, 2.5]),
    st.text("ab", max_size=2),
)


def _records(children: st.SearchStrategy[Any]) -> st.SearchStrategy[list[dict[str, Any]]]:
    record = st.fixed_dictionaries({"id": st.sampled_from("pqrstu"), "v": children})
    return st.lists(record, max_size=4, unique_by=lambda r: r["id"])


_trees = st.recursive(
    _scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=3),
        st.dictionaries(st.sampled_from("xyz"), children, max_size=3),
        _records(children),
    ),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None, derandomize=SETTINGS.derandomize)
@given(a=_trees, b=_trees)
def test_diff_of_json_trees_is_exact_both_ways(a: Any, b: Any) -> None:
    d = json_diff(a, b)
    assert json.dumps(apply_json(a, d)) == json.dumps(b)
    assert json.dumps(apply_json(b, invert(d))) == json.dumps(a)
    assert Diff.model_validate_json(d.model_dump_json()) == d
