"""Interference in a trace, as intervals of ticks (pure; numpy only).

    interference(arrays, fault_ticks=()) -> [Interval]

Kinds (docs/view3d.md), per tick k of the trace:

- `collision`, subject `fingers`: `collision` = 1, a finger overlapped the object outside
  the contact model (the machine latches it).
- `finger_contact`, subject `finger_l` / `finger_r`: `contact.left/right` = 1 while the
  object is not gripped, a rigid face pushes it.
- `object_pushed`, subject `object`: the object moved from k-1 to k while not gripped at
  k-1 (the moves `max_push` counts, the centring squeeze at the grip included; jumps made
  by an `object_displaced` fault excluded).
- `end_stop`, subject `x` / `y` / `fingers`: `stop.<axis>` = 1, the axis was pressed into
  an end stop in the step that ended at k; `side` low or high.

An interval is a maximal run of consecutive ticks: `tick_start` … `tick_end` inclusive,
`t_start`/`t_end` their times.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

PUSH_EPS = 1e-9  # m: smaller moves are rounding, not pushes


@dataclass(frozen=True)
class Interval:
    kind: str
    subject: str
    tick_start: int
    tick_end: int
    t_start: float
    t_end: float
    side: str | None = None

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    def covers(self, tick: int) -> bool:
        return self.tick_start <= tick <= self.tick_end


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of True as (first, last) index pairs, inclusive."""
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate(([0], m.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _flag(arrays: Mapping[str, Any], name: str, n: int) -> np.ndarray:
    if name not in arrays:
        return np.zeros(n, dtype=bool)
    a = np.asarray(arrays[name], dtype=np.float64)
    return np.nan_to_num(a, nan=0.0) != 0.0


def interference(
    arrays: Mapping[str, Any],
    *,
    stops: Mapping[str, tuple[float, float]] | None = None,
    fault_ticks: Iterable[int] = (),
) -> list[Interval]:
    """`arrays`: trace channels (at least `t`). `stops`: axis → (low, high), to name the
    side of an end-stop hit (else judged from nothing: `side` None). `fault_ticks`: ticks
    at which a fault displaced the object (not pushes). Sorted by tick_start, kind."""
    t = np.asarray(arrays["t"], dtype=np.float64)
    n = int(t.shape[0])
    out: list[Interval] = []

    def add(kind: str, subject: str, mask: np.ndarray, side_of: Any = None) -> None:
        for a, b in runs(mask):
            side = side_of(a) if side_of is not None else None
            out.append(Interval(kind, subject, a, b, float(t[a]), float(t[b]), side))

    gripped = _flag(arrays, "object.gripped", n)
    add("collision", "fingers", _flag(arrays, "collision", n))
    add("finger_contact", "finger_l", _flag(arrays, "contact.left", n) & ~gripped)
    add("finger_contact", "finger_r", _flag(arrays, "contact.right", n) & ~gripped)

    if "object.x" in arrays and "object.y" in arrays and n > 1:
        ox = np.asarray(arrays["object.x"], dtype=np.float64)
        oy = np.asarray(arrays["object.y"], dtype=np.float64)
        with np.errstate(invalid="ignore"):
            moved = (np.abs(np.diff(ox)) > PUSH_EPS) | (np.abs(np.diff(oy)) > PUSH_EPS)
        pushed = np.zeros(n, dtype=bool)
        pushed[1:] = moved & ~gripped[:-1]
        for k in fault_ticks:
            if 0 <= k < n:
                pushed[k] = False
        add("object_pushed", "object", pushed)

    for axis in ("x", "y", "fingers"):
        pos = np.asarray(arrays.get(f"{axis}.pos", np.zeros(n)), dtype=np.float64)
        rng = (stops or {}).get(axis)

        def side_of(k: int, pos: np.ndarray = pos, rng: Any = rng) -> str | None:
            if rng is None:
                return None
            low, high = rng
            return "high" if abs(pos[k] - high) <= abs(pos[k] - low) else "low"

        add("end_stop", axis, _flag(arrays, f"stop.{axis}", n), side_of)

    out.sort(key=lambda iv: (iv.tick_start, iv.kind, iv.subject))
    return out


def active(intervals: Iterable[Interval], tick: int) -> list[Interval]:
    return [iv for iv in intervals if iv.covers(tick)]
