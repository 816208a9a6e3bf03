"""The task function of every engine: run a batch of a sweep's scenarios in this process
against one generated program (docs/sweeps.md "Engines").

A worker process gets the generated code once (`Code`: the generated files with their
digest), writes it into a directory of its own and, for C, builds the shared library
once (`prepare`); every scenario of every batch then runs in the same process, the C
library reopened for each run (`df_sim_open` resets program and plant) or the Python
program module loaded afresh. The outcome of a run is one flat row (`outcome_row`): the
event and error, ticks, the final object pose, the largest push, the grip and slip, the
drive forces and, per table axis, the settle time and overshoot of the last move.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SETTLE_TOL = 0.5e-3  # m: an axis has settled once it stays this close to its final position


@dataclass(frozen=True)
class Code:
    """A generated program as shipped to the workers."""

    digest: str
    language: str
    files: dict[str, str]

    @staticmethod
    def of(language: str, files: dict[str, str]) -> Code:
        h = hashlib.sha256(language.encode())
        for name in sorted(files):
            h.update(b"\0" + name.encode() + b"\0" + files[name].encode())
        return Code(h.hexdigest()[:16], language, dict(files))


_DIRS: dict[str, tuple[str, Path]] = {}  # digest -> (language, directory), per process


def materialize(code: Code, root: Path | None = None) -> Path:
    """Write the code into a directory (under `root`, else a temporary one) and build it
    (C); once per process and digest."""
    hit = _DIRS.get(code.digest)
    if hit is not None:
        return hit[1]
    base = root if root is not None else Path(tempfile.gettempdir())
    d = base / f"dualflow-sweep-{code.digest}-{os.getpid()}"
    for name, text in code.files.items():
        p = d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    adopt(code.digest, code.language, d)
    return d


def adopt(digest: str, language: str, directory: Path) -> None:
    """Use an already written directory for `digest` (the local engine's parent wrote
    and built it), building it when that was not done."""
    if language == "c":
        from codegen.backends.c._runner import build

        build(directory)  # cached by content: a no-op when the library exists
    _DIRS[digest] = (language, directory)


def forget(digest: str) -> None:
    _DIRS.pop(digest, None)


def _runner(language: str, directory: Path) -> Any:
    if language == "c":
        from codegen.backends.c import _runner

        return lambda scenario, rows: _runner.run(directory, scenario, rows=rows)
    if str(directory) not in sys.path:
        sys.path.insert(0, str(directory))  # its dualflow_rt (the same runtime in every one)
    from dualflow_rt import runner  # type: ignore[import-not-found]

    return lambda scenario, rows: runner.run(directory / "program.py", scenario, rows=rows)


def run_batch(
    code: Code | str, items: list[tuple[int, dict[str, Any]]], metrics: bool = True
) -> list[dict[str, Any]]:
    """Run the scenarios `items` ((index, scenario JSON) pairs) against the program
    `code` (a `Code`, or the digest of one this process already has); a row per run.
    `metrics`: the metrics from the plant's channels (else only the outcome's)."""
    if isinstance(code, Code):
        materialize(code)
        digest = code.digest
    else:
        digest = code
    language, directory = _DIRS[digest]
    run = _runner(language, directory)
    scen_dir = directory / "sweep-scenarios"
    scen_dir.mkdir(exist_ok=True)
    out: list[dict[str, Any]] = []
    for index, scenario in items:
        path = scen_dir / f"{index}.json"
        path.write_text(json.dumps(scenario), encoding="utf-8")
        acc = Metrics()
        t0 = time.perf_counter()
        try:
            outcome = run(path, acc.add if metrics else None)
        except (SystemExit, Exception) as exc:  # the runner's own refusal: this run failed
            outcome = {"event": "failed", "error": {"code": "run_failed", "element": str(exc)}}
        wall = time.perf_counter() - t0
        path.unlink(missing_ok=True)
        params = directory / "build" / f"{scenario['name']}.params"
        params.unlink(missing_ok=True)
        out.append(outcome_row(index, scenario, outcome, acc.result(scenario["tick"]), wall))
    return out


def outcome_row(
    index: int,
    scenario: dict[str, Any],
    outcome: dict[str, Any],
    metrics: dict[str, Any],
    wall_s: float,
) -> dict[str, Any]:
    err = outcome.get("error") or {}
    obj = outcome.get("object") or {}
    stop = outcome.get("safe_stop") or {}
    row: dict[str, Any] = {
        "index": index,
        "seed": int(scenario.get("seed", 0)),
        "event": str(outcome.get("event")),
        "error_code": err.get("code"),
        "error_element": err.get("element"),
        "error_tick": err.get("tick"),
        "ticks": outcome.get("ticks"),
        "end_tick": outcome.get("end_tick"),
        "object_x": obj.get("x"),
        "object_y": obj.get("y"),
        "fingers": outcome.get("fingers"),
        "max_push": outcome.get("max_push"),
        "safe_stop_tick": stop.get("tick"),
        "hold_s": stop.get("hold"),
    }
    for k in METRICS:
        row[k] = metrics.get(k)
    row["sim_s"] = outcome.get("sim_s")
    row["wall_s"] = wall_s
    return row


METRICS = (
    "max_grip_force",
    "slip_ticks",
    "max_force_x",
    "max_force_y",
    "max_force_fingers",
    "settle_x",
    "settle_y",
    "overshoot_x",
    "overshoot_y",
)


def _settle(pos: Any, tick: float) -> tuple[float | None, float | None]:
    """The time from which the axis stays within SETTLE_TOL of its final position, and
    how far the last move went past it (m, >= 0)."""
    import numpy as np

    if len(pos) == 0:
        return None, None
    final = float(pos[-1])
    off = np.abs(pos - final) > SETTLE_TOL
    idx = np.flatnonzero(off)
    if len(idx) == 0:
        return 0.0, 0.0
    last = int(idx[-1])
    settle = (last + 1) * tick
    # the last move: from the last time the axis was still far (10 tolerances) from its
    # end; it came from that side, so going past means the other side of `final`
    far = np.flatnonzero(np.abs(pos - final) > 10 * SETTLE_TOL)
    if len(far) == 0:
        return settle, 0.0
    start = int(far[-1])
    side = math.copysign(1.0, float(pos[start]) - final)
    tail = (pos[start:] - final) * -side
    return settle, max(0.0, float(np.max(tail)))


class Metrics:
    """The sweep's summary metrics of one run, from the plant's channels handed over in
    chunks (the runners' `rows` hook): maxima as they come, the x and y positions kept
    for the settle time and overshoot."""

    def __init__(self) -> None:
        self.max: dict[str, float] = {}
        self.slip = 0
        self.pos: dict[str, list[Any]] = {"x": [], "y": []}

    def add(self, names: list[str], values: Any) -> None:
        import numpy as np

        col = {n: j for j, n in enumerate(names)}
        v = np.asarray(values, dtype=np.float64)
        if v.ndim != 2 or v.shape[0] == 0:
            return
        for key, name, absolute in (
            ("max_grip_force", "grip.force", False),
            ("max_force_x", "x.force", True),
            ("max_force_y", "y.force", True),
            ("max_force_fingers", "fingers.force", True),
        ):
            c = v[:, col[name]]
            m = float(np.max(np.abs(c) if absolute else c))
            self.max[key] = max(self.max.get(key, m), m)
        self.slip += int(np.count_nonzero(v[:, col["grip.slip"]] > 0.5))
        for a in ("x", "y"):
            self.pos[a].append(v[:, col[f"{a}.pos"]].copy())

    def result(self, tick: float) -> dict[str, Any]:
        import numpy as np

        if not self.pos["x"]:
            return {}
        m: dict[str, Any] = {**self.max, "slip_ticks": self.slip}
        for a in ("x", "y"):
            s, o = _settle(np.concatenate(self.pos[a]), tick)
            m[f"settle_{a}"] = s
            m[f"overshoot_{a}"] = o
        return m


def channel_metrics(names: list[str], values: Any, tick: float) -> dict[str, Any]:
    """The metrics of one run from all its ticks at once."""
    acc = Metrics()
    acc.add(names, values)
    return acc.result(tick)
