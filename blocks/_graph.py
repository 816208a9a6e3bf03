"""Directed-graph helpers shared by the checker and data triggering: strongly connected
components (iterative Tarjan, no recursion limit) and cycles in a readable order."""

from __future__ import annotations

from collections.abc import Sequence


def strongly_connected(nodes: Sequence[str], edges: dict[str, list[str]]) -> list[list[str]]:
    """Every strongly connected component, singletons included, each sorted in `nodes`
    order (edges to nodes outside `nodes` are ignored)."""
    known = set(nodes)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    comps: list[list[str]] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work: list[tuple[str, int]] = [(root, 0)]  # (node, position in its successors)
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on_stack.add(v)
            succ = [w for w in edges.get(v, []) if w in known]
            if i < len(succ):
                work.append((v, i + 1))
                w = succ[i]
                if w not in index:
                    work.append((w, 0))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comp: list[str] = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                comps.append(comp)
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    pos = {n: k for k, n in enumerate(nodes)}
    return [sorted(c, key=pos.__getitem__) for c in comps]


def cycles(nodes: Sequence[str], edges: dict[str, list[str]]) -> list[list[str]]:
    """The cycles of a graph: components of two or more nodes or with a self-loop, each
    starting at its first node in `nodes` order and following the edges where it can (so
    that a message can show the path)."""
    order = {n: k for k, n in enumerate(nodes)}
    out: list[list[str]] = []
    for comp in strongly_connected(nodes, edges):
        if len(comp) == 1 and comp[0] not in edges.get(comp[0], []):
            continue
        members = set(comp)
        path = [comp[0]]
        while len(path) < len(comp):
            nxt = next((w for w in edges.get(path[-1], []) if w in members and w not in path), None)
            if nxt is None:
                path += sorted(members - set(path), key=lambda n: order[n])
                break
            path.append(nxt)
        out.append(path)
    out.sort(key=lambda c: order[c[0]])
    return out
