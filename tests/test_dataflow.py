"""Data triggering (docs/language.md §7): sets joined by direct connections and their order."""

from __future__ import annotations

from blocks import execution_order, triggered_sets
from blocks._graph import cycles
from blocks.model import Connection, DataFlowView, Endpoint, InstanceNode, VariableNode


def _view(*wires: tuple[str, str]) -> DataFlowView:
    nodes = [InstanceNode(id=i, name=i.upper(), function="F") for i in "abcd"]
    nodes.append(VariableNode(id="v", type="REAL"))
    conns = [
        Connection(
            id=f"c{k}",
            source=Endpoint(node=s, path=[] if s == "v" else ["y"]),
            sinks=[Endpoint(node=t, path=[] if t == "v" else ["u"])],
        )
        for k, (s, t) in enumerate(wires)
    ]
    return DataFlowView(id="df", nodes=nodes, connections=conns)


def test_direct_connections_join_sets_and_a_variable_breaks_them() -> None:
    view = _view(("a", "b"), ("c", "v"), ("v", "d"))
    assert triggered_sets(view) == [frozenset("ab"), frozenset("c"), frozenset("d")]


def test_order_is_topological_and_a_cycle_is_reported_whole() -> None:
    view = _view(("b", "a"), ("c", "b"))
    assert execution_order(view, frozenset("abc")) == ["c", "b", "a"]
    looped = _view(("a", "b"), ("b", "c"), ("c", "a"))
    assert execution_order(looped, frozenset("abc")) == [["a", "b", "c"]]


def test_cycles_follow_the_edges() -> None:
    assert cycles(["x", "y", "z"], {"x": ["y"], "y": ["x"], "z": ["z"]}) == [["x", "y"], ["z"]]
    assert cycles(["x", "y"], {"x": ["y"]}) == []
