"""Data triggering (docs/language.md §7.5): direct connections between function instances, the
maximal sets they join, and the order of execution inside a set."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from ._graph import cycles
from ._model import DataFlowView, InstanceNode


@dataclass(frozen=True)
class DirectEdge:
    source: str
    sink: str
    connection: str


def instance_ids(view: DataFlowView) -> list[str]:
    return [n.id for n in view.nodes if isinstance(n, InstanceNode)]


def direct_edges(view: DataFlowView) -> list[DirectEdge]:
    """Every (source instance, sink instance) pair joined by one connection."""
    inst = set(instance_ids(view))
    edges: list[DirectEdge] = []
    for conn in view.connections:
        if conn.source.node not in inst:
            continue
        for sink in conn.sinks:
            if sink.node in inst:
                edges.append(DirectEdge(conn.source.node, sink.node, conn.id))
    return edges


def triggered_sets(view: DataFlowView) -> list[frozenset[str]]:
    """Connected components of the instances under direct connections, singletons
    included, in the order of their first instance in the view."""
    ids = instance_ids(view)
    parent = {i: i for i in ids}

    def find(x: str) -> str:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for e in direct_edges(view):
        a, b = find(e.source), find(e.sink)
        if a != b:
            parent[b] = a
    groups: dict[str, list[str]] = defaultdict(list)
    for i in ids:
        groups[find(i)].append(i)
    seen: list[frozenset[str]] = []
    order = {i: k for k, i in enumerate(ids)}
    for members in sorted(groups.values(), key=lambda m: order[m[0]]):
        seen.append(frozenset(members))
    return seen


def set_of(view: DataFlowView, instance: str) -> frozenset[str]:
    for s in triggered_sets(view):
        if instance in s:
            return s
    return frozenset()


def execution_order(view: DataFlowView, members: frozenset[str]) -> list[str] | list[list[str]]:
    """Topological order of a set (ties broken by view order). A cycle returns the list
    of cycles found instead (each a list of instance ids), for the checker to report."""
    return DataTriggering(view).order(members)


class DataTriggering:
    """The direct edges and instance order of one view, computed once, for callers that
    order many sets of the same view (the code generator: one per action)."""

    def __init__(self, view: DataFlowView) -> None:
        self.position = {i: k for k, i in enumerate(instance_ids(view))}
        self.succ: dict[str, list[str]] = defaultdict(list)
        for e in direct_edges(view):
            if e.sink not in self.succ[e.source]:
                self.succ[e.source].append(e.sink)

    def order(self, members: frozenset[str]) -> list[str] | list[list[str]]:
        ids = sorted((i for i in members if i in self.position), key=self.position.__getitem__)
        succ = {i: [j for j in self.succ.get(i, []) if j in members] for i in ids}
        indeg = dict.fromkeys(ids, 0)
        for i in ids:
            for j in succ[i]:
                indeg[j] += 1
        ready = [i for i in ids if indeg[i] == 0]
        out: list[str] = []
        while ready:
            i = ready.pop(0)
            out.append(i)
            for j in succ[i]:
                indeg[j] -= 1
                if indeg[j] == 0:
                    ready.append(j)
        if len(out) == len(ids):
            return out
        return _cycles({i for i in ids if i not in out}, succ)


def _cycles(nodes: set[str], succ: dict[str, list[str]]) -> list[list[str]]:
    """The knots left after the topological sort, each in cycle order."""
    return cycles(sorted(nodes), {k: v for k, v in succ.items() if k in nodes})
