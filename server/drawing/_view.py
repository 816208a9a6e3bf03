"""What the two view builders share: the drawn view, boxes from the stored layout, the
placement of elements without a box, and orthogonal routing."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Literal

from blocks import Document

from ._layout import Placed
from ._scene import Group, Point, simplify

GAP = 28.0  # between stored content and what the fallback layout adds below it
LEAD = 12.0  # straight run out of a port and into a target before the first bend


@dataclass
class ViewDrawing:
    """One view drawn in its own coordinates (the stored layout's, or the fallback's)."""

    view: str
    kind: Literal["dataflow", "controlflow"]
    frames: list[Group] = field(default_factory=list)
    nodes: list[Group] = field(default_factory=list)
    connections: list[Group] = field(default_factory=list)
    # Elements the fallback layout placed (no stored box): listed in the docs' legend.
    auto_placed: list[str] = field(default_factory=list)

    def groups(self) -> list[Group]:
        """In drawing order: frames, then connections, then nodes on top."""
        return [*self.frames, *self.connections, *self.nodes]


def stored_box(
    doc: Document, view: str, element: str, natural: tuple[float, float]
) -> Placed | None:
    """The element's stored box (x, y is its top-left corner); a missing width or height
    is the natural one."""
    box = doc.layout.get(view, {}).get(element)
    if box is None:
        return None
    w = box.w if box.w is not None and box.w >= 4 else natural[0]
    h = box.h if box.h is not None and box.h >= 4 else natural[1]
    return Placed(float(box.x), float(box.y), float(w), float(h))


def union(rects: Iterable[Placed]) -> Placed | None:
    rs = list(rects)
    if not rs:
        return None
    x0 = min(r.x for r in rs)
    y0 = min(r.y for r in rs)
    x1 = max(r.x1 for r in rs)
    y1 = max(r.y1 for r in rs)
    return Placed(x0, y0, x1 - x0, y1 - y0)


def place_below(
    group: Sequence[str],
    auto: dict[str, Placed],
    anchor: tuple[float, float],
) -> dict[str, Placed]:
    """Move the fallback positions of `group` rigidly so that their common top-left
    corner is `anchor` (they keep their relative arrangement, so they do not overlap
    each other)."""
    box = union(auto[g] for g in group)
    if box is None:
        return {}
    dx, dy = anchor[0] - box.x, anchor[1] - box.y
    return {g: Placed(auto[g].x + dx, auto[g].y + dy, auto[g].w, auto[g].h) for g in group}


# --------------------------------------------------------------------------------------
# Routing


def route(
    start: Point,
    end: Point,
    src: Placed,
    dst: Placed,
    direction: Literal["right", "down"],
    channel: float | None = None,
    detour: float = 0.0,
    obstacles: Sequence[Placed] = (),
    lead: float = LEAD,
    taken: list[tuple[float, float, float]] | None = None,
) -> tuple[Point, ...]:
    """An orthogonal path leaving `start` along `direction` and entering `end` along it,
    crossing as few `obstacles` (node boxes) as it can. Candidates, in order of
    preference: the middle segment in `channel` (between the two nodes), just after the
    source, just before the target; then round the nodes in the way, below or above
    (`detour` further out). `taken` collects the detour rows (y, x0, x1) of earlier
    paths, so that two detours never run on top of each other."""
    if direction == "down":
        # The same router with x and y swapped.
        def swap(r: Placed) -> Placed:
            return Placed(r.y, r.x, r.h, r.w)

        pts = route(
            (start[1], start[0]),
            (end[1], end[0]),
            swap(src),
            swap(dst),
            "right",
            channel,
            detour,
            [swap(o) for o in obstacles],
            lead,
            taken,
        )
        return tuple((y, x) for x, y in pts)
    (sx, sy), (tx, ty) = start, end
    candidates: list[tuple[Point, ...]] = []
    if tx - sx >= 2 * lead:
        mid = channel if channel is not None and sx + lead <= channel <= tx - lead else None
        for mx in (mid, (sx + tx) / 2, sx + lead, tx - lead):
            if mx is not None:
                candidates.append(simplify([(sx, sy), (mx, sy), (mx, ty), (tx, ty)]))
    x0, x1 = min(sx, tx) - lead, max(sx, tx) + lead
    near = [src, dst, *(o for o in obstacles if o.x < x1 and o.x1 > x0)]
    rows: list[float] = []
    if dst.y > src.y1 + 2 * lead:
        rows.append((src.y1 + dst.y) / 2)
    elif dst.y1 < src.y - 2 * lead:
        rows.append((dst.y1 + src.y) / 2)
    taken = taken if taken is not None else []

    def free(y: float, step: float) -> float:
        while any(abs(y - ty_) < 5 and a < x1 and x0 < b for ty_, a, b in taken):
            y += step
        return y

    rows.append(free(max(r.y1 for r in near) + lead + detour, 7.0))
    rows.append(free(min(r.y for r in near) - lead - detour, -7.0))
    first_detour = len(candidates)
    for my in rows:
        candidates.append(
            simplify(
                [
                    (sx, sy),
                    (sx + lead, sy),
                    (sx + lead, my),
                    (tx - lead, my),
                    (tx - lead, ty),
                    (tx, ty),
                ]
            )
        )
    scored = [(crossings(c, obstacles), i) for i, c in enumerate(candidates)]
    best = min(scored)[1]
    if best >= first_detour:
        taken.append((rows[best - first_detour], x0, x1))
    return candidates[best]


def crossings(points: Sequence[Point], boxes: Sequence[Placed]) -> int:
    """How many (segment, box) pairs cross: a segment running through a box's inside."""
    n = 0
    for (ax, ay), (bx, by) in pairwise(points):
        for r in boxes:
            across = ay == by and r.y < ay < r.y1 and max(min(ax, bx), r.x) < min(max(ax, bx), r.x1)
            down = ax == bx and r.x < ax < r.x1 and max(min(ay, by), r.y) < min(max(ay, by), r.y1)
            n += across or down
    return n


def channels(
    runs: Sequence[tuple[str, float, float, float]], lead: float = LEAD
) -> dict[tuple[str, int, int], float]:
    """Where the middle segment of each run goes: `runs` are (key, from, to, order) for
    paths crossing the gap between `from` and `to` along the main axis; runs sharing a
    key (the same source port) share a channel, runs over the same gap get distinct
    channels spread evenly over it, in `order` (their cross position). The answer is
    keyed by (key, round(from), round(to))."""
    gaps: dict[tuple[float, float], list[tuple[float, str]]] = {}
    for key, a, b, order in runs:
        if b - a < 2 * lead:
            continue
        g = gaps.setdefault((round(a), round(b)), [])
        if key not in [k for _, k in g]:
            g.append((order, key))
    out: dict[tuple[str, int, int], float] = {}
    for (a, b), keys in gaps.items():
        keys.sort()
        n = len(keys)
        lo, hi = a + lead, b - lead
        for i, (_, key) in enumerate(keys):
            out[(key, a, b)] = (lo + hi) / 2 if n == 1 else lo + (hi - lo) * (i + 0.5) / n
    return out
