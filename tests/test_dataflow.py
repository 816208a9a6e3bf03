"""Data triggering (docs/language.md §7): sets joined by direct connections and their order."""

from __future__ import annotations

from blocks import execution_order, triggered_sets
from blocks._graph import cycles
from blocks.build import Drawing
from blocks.model import DataFlowView


def _view(*wires: tuple[str, str]) -> DataFlowView:
    """Instances a…d of F (input `u`, output `y`), a variable `v`, and the wires given."""
    dr = Drawing()
    for i in "abcd":
        dr.inst(i.upper(), "F", id=i)
    dr.var(None, "REAL", id="v")
    for k, (s, t) in enumerate(wires):
        dr.conn((s,) if s == "v" else (s, "y"), (t,) if t == "v" else (t, "u"), id=f"c{k}")
    return dr.df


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
