"""A small deterministic layered layout (Sugiyama style) for elements without a stored
box: cycles broken by a depth-first search from the roots, longest-path layers (a node
without predecessors pulled next to its first successor), barycentre ordering sweeps,
then coordinates packed along each layer and aligned to the predecessors' centres.

The same input always gives the same positions: every choice breaks ties by the order
the nodes were given in (document order). Boxes never overlap: along a layer each box
starts after the previous one's end plus the gap, and layers are apart by their widest
box plus the layer gap.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

Direction = Literal["right", "down"]


@dataclass(frozen=True)
class Placed:
    x: float
    y: float
    w: float
    h: float

    @property
    def x1(self) -> float:
        return self.x + self.w

    @property
    def y1(self) -> float:
        return self.y + self.h


def layered(
    nodes: Sequence[str],
    sizes: dict[str, tuple[float, float]],
    edges: Sequence[tuple[str, str]],
    direction: Direction,
    layer_gap: float,
    node_gap: float,
) -> dict[str, Placed]:
    """Top-left positions (from 0, 0) for `nodes` of the given sizes, with `edges`
    flowing to the right or downwards."""
    if not nodes:
        return {}
    order = {n: i for i, n in enumerate(nodes)}
    succ: dict[str, list[str]] = defaultdict(list)
    seen: set[tuple[str, str]] = set()
    for a, b in edges:
        if a == b or a not in order or b not in order or (a, b) in seen:
            continue
        seen.add((a, b))
        succ[a].append(b)
    forward = _acyclic(nodes, succ)
    layer = _layers(nodes, forward)
    layers: list[list[str]] = [[] for _ in range(max(layer.values()) + 1)]
    for n in nodes:
        layers[layer[n]].append(n)
    preds: dict[str, list[str]] = defaultdict(list)
    succs: dict[str, list[str]] = defaultdict(list)
    for a, b in forward:
        preds[b].append(a)
        succs[a].append(b)
    _order(layers, preds, succs)

    def main(n: str) -> float:
        w, h = sizes[n]
        return w if direction == "right" else h

    def cross(n: str) -> float:
        w, h = sizes[n]
        return h if direction == "right" else w

    placed_main: dict[str, float] = {}
    placed_cross: dict[str, float] = {}
    offset = 0.0
    for nodes_of_layer in layers:
        thickness = max(main(n) for n in nodes_of_layer)
        end: float | None = None
        for n in nodes_of_layer:
            # Centre on the predecessors already placed, without overlapping.
            centres = [placed_cross[p] + cross(p) / 2 for p in preds[n] if p in placed_cross]
            if centres:
                want = sum(centres) / len(centres) - cross(n) / 2
            else:
                want = 0.0 if end is None else end + node_gap
            start = want if end is None else max(want, end + node_gap)
            placed_cross[n] = start
            placed_main[n] = offset + (thickness - main(n)) / 2
            end = start + cross(n)
        offset += thickness + layer_gap
    low = min(placed_cross.values())
    out: dict[str, Placed] = {}
    for n in nodes:
        w, h = sizes[n]
        c = placed_cross[n] - low
        m = placed_main[n]
        out[n] = Placed(m, c, w, h) if direction == "right" else Placed(c, m, w, h)
    return out


def _acyclic(nodes: Sequence[str], succ: dict[str, list[str]]) -> list[tuple[str, str]]:
    """The edges with those closing a cycle reversed (found by a DFS from the nodes
    without predecessors first, then the rest, in the given order)."""
    has_pred = {b for a in succ for b in succ[a]}
    roots = [n for n in nodes if n not in has_pred] + [n for n in nodes if n in has_pred]
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    out: list[tuple[str, str]] = []
    for root in roots:
        if root in state:
            continue
        stack: list[tuple[str, int]] = [(root, 0)]
        state[root] = 1
        while stack:
            n, i = stack[-1]
            kids = succ.get(n, [])
            if i < len(kids):
                stack[-1] = (n, i + 1)
                k = kids[i]
                if state.get(k) == 1:
                    out.append((k, n))  # a back edge: reversed
                    continue
                out.append((n, k))
                if k not in state:
                    state[k] = 1
                    stack.append((k, 0))
            else:
                state[n] = 2
                stack.pop()
    return list(dict.fromkeys(e for e in out if e[0] != e[1]))


def _layers(nodes: Sequence[str], edges: list[tuple[str, str]]) -> dict[str, int]:
    preds: dict[str, list[str]] = defaultdict(list)
    succs: dict[str, list[str]] = defaultdict(list)
    indeg = {n: 0 for n in nodes}
    for a, b in edges:
        preds[b].append(a)
        succs[a].append(b)
        indeg[b] += 1
    layer: dict[str, int] = {}
    ready = [n for n in nodes if indeg[n] == 0]
    topo: list[str] = []
    while ready:
        n = ready.pop(0)
        topo.append(n)
        layer[n] = max((layer[p] + 1 for p in preds[n]), default=0)
        for k in succs[n]:
            indeg[k] -= 1
            if indeg[k] == 0:
                ready.append(k)
    # A node without predecessors sits just before its nearest successor.
    for n in reversed(topo):
        if not preds[n] and succs[n]:
            layer[n] = max(0, min(layer[k] for k in succs[n]) - 1)
    return layer


def _order(
    layers: list[list[str]],
    preds: dict[str, list[str]],
    succs: dict[str, list[str]],
) -> None:
    """Barycentre sweeps, down then up, four times; ties keep the previous order."""
    for _ in range(4):
        for i in range(1, len(layers)):
            _sort_layer(layers[i], layers[i - 1], preds)
        for i in range(len(layers) - 2, -1, -1):
            _sort_layer(layers[i], layers[i + 1], succs)


def _sort_layer(layer: list[str], other: list[str], links: dict[str, list[str]]) -> None:
    pos = {n: i for i, n in enumerate(other)}
    here = {n: i for i, n in enumerate(layer)}

    def key(n: str) -> tuple[float, int]:
        ns = [pos[m] for m in links[n] if m in pos]
        return (sum(ns) / len(ns) if ns else float(here[n]), here[n])

    layer.sort(key=key)
