"""A run's trace for the 3D view: loaded once, cached (a few runs), with its geometry and
interference intervals.

    cache = TraceCache(max_runs=8)
    rt = cache.get(run_id, trace_path, scenario_path, targets)   # RunTrace
    k = rt.tick_at(t); rt.state(k) -> MachineState; rt.active(k) -> [Interval]
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from machine import Scenario, load_scenario

from .geometry import Geometry, geometry_from_scenario
from .interference import Interval, interference
from .poses import STATE_CHANNELS, MachineState


def fault_ticks(scenario: Scenario) -> list[int]:
    """Ticks at which an `object_displaced` fault may show in the trace (its first tick
    at or after `at`, and the next)."""
    out: list[int] = []
    for f in scenario.faults:
        if f.kind == "object_displaced":
            k = math.ceil(f.at / scenario.tick - 1e-9)
            out += [k, k + 1]
    return out


@dataclass
class RunTrace:
    run: str
    t: np.ndarray
    channels: dict[str, np.ndarray]
    geometry: Geometry
    intervals: list[Interval]
    tick: float

    @property
    def ticks(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.ticks else 0.0

    def tick_at(self, t: float) -> int:
        """The last tick at or before t (clamped to the trace)."""
        if self.ticks == 0:
            return 0
        k = int(np.searchsorted(self.t, t + 1e-9 * self.tick, side="right")) - 1
        return min(max(k, 0), self.ticks - 1)

    def row(self, k: int) -> dict[str, float]:
        return {name: float(a[k]) for name, a in self.channels.items()}

    def state(self, k: int) -> MachineState:
        return MachineState.from_channels(self.row(k))

    def active(self, k: int) -> list[Interval]:
        return [iv for iv in self.intervals if iv.covers(k)]

    def pushed(self, k: int) -> bool:
        return any(iv.kind == "object_pushed" and iv.covers(k) for iv in self.intervals)


def load_run_trace(
    run: str,
    trace: Path,
    scenario: Scenario | Path,
    targets: Mapping[str, tuple[float, float]] | None = None,
) -> RunTrace:
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    with np.load(trace, allow_pickle=False) as data:
        t = np.asarray(data["t"], dtype=np.float64)
        channels = {
            c: np.asarray(data[c], dtype=np.float64) for c in STATE_CHANNELS if c in data.files
        }
    geometry = geometry_from_scenario(sc, targets)
    stops = {
        "x": (geometry.x.low, geometry.x.high),
        "y": (geometry.y.low, geometry.y.high),
        "fingers": (geometry.fingers.low, geometry.fingers.high),
    }
    intervals = interference({"t": t, **channels}, stops=stops, fault_ticks=fault_ticks(sc))
    return RunTrace(run, t, channels, geometry, intervals, sc.tick)


class TraceCache:
    def __init__(self, max_runs: int = 8) -> None:
        self.max_runs = max_runs
        self._items: OrderedDict[tuple[str, str, int], RunTrace] = OrderedDict()
        self._lock = threading.Lock()
        self.loads = 0  # how many times a trace file was read (tests)

    def get(
        self,
        run: str,
        trace: Path,
        scenario: Path,
        targets: Mapping[str, tuple[float, float]] | None = None,
    ) -> RunTrace:
        key = (run, str(trace), trace.stat().st_mtime_ns)
        with self._lock:
            hit = self._items.get(key)
            if hit is not None:
                self._items.move_to_end(key)
                return hit
        rt = load_run_trace(run, trace, scenario, targets)
        with self._lock:
            self.loads += 1
            self._items[key] = rt
            while len(self._items) > self.max_runs:
                self._items.popitem(last=False)
        return rt
