"""Helpers for the code generation and run tests: in-process and command-line runs, and
judges that read the physics from a trace (programs are built with `blocks.build`).

The in-process runner (`simulate`) generates the code into a temporary directory and
imports it, for fast tests of the semantics; the acceptance tests go through the real
command (`python -m server.cli_run run ... --json`), which runs the generated code in a
separate process.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import math
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from blocks import Document
from codegen import compile_program
from codegen.runs import write_files

ROOT = Path(__file__).resolve().parent.parent
PICK = ROOT / "examples" / "pick_and_place.json"
SCENARIOS = ROOT / "examples" / "scenarios"
P2 = (0.30, 0.05)

# Attribute overrides the acceptance runs add to every scenario (none: the std defaults
# place the object; docs/codegen.md, "PickAndPlace on the machine").
GAINS: dict[str, str] = {}


def scenario_file(name: str, tmp: Path, extra: dict[str, str] | None = None) -> Path:
    """A copy of examples/scenarios/NAME.json with GAINS (and `extra`) set."""
    data = json.loads((SCENARIOS / f"{name}.json").read_text(encoding="utf-8"))
    attrs = dict(data.get("attributes") or {})
    for k, v in GAINS.items():
        attrs.setdefault(k, v)
    attrs.update(extra or {})
    data["attributes"] = attrs
    out = tmp / f"{name}.json"
    out.write_text(json.dumps(data), encoding="utf-8")
    return out


# ---------------------------------------------------------------------------- runs


@dataclass
class Sim:
    outcome: dict[str, Any]
    trace: dict[str, np.ndarray]
    module: Any
    prog: Any
    files: dict[str, str]

    def events(self) -> list[tuple[int, str]]:
        names = [f"{el}.{port}" for el, port, _t in self.module.EVENTS]
        return [
            (int(k), names[int(s)])
            for k, s in zip(self.trace["events.tick"], self.trace["events.site"], strict=True)
        ]

    def channel(self, name: str) -> np.ndarray:
        return self.trace[name]


_counter = itertools.count()


_WORK = tempfile.TemporaryDirectory(prefix="dualflow-test-")  # removed at exit


def load_generated(files: dict[str, str]) -> tuple[Any, Any]:
    out = Path(tempfile.mkdtemp(dir=_WORK.name))
    write_files(files, out)
    if str(out) not in sys.path:
        sys.path.insert(0, str(out))
    from dualflow_rt import core  # the runtime is the same in every generated directory

    spec = importlib.util.spec_from_file_location(
        f"dualflow_gen_{next(_counter)}", out / "program.py"
    )
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod, core


def simulate(
    doc: Document,
    scenario: dict[str, Any] | None = None,
    *,
    mapping: str = "sequential",
    ticks: int | None = None,
    overrides: dict[str, str] | None = None,
    check: bool = True,
) -> Sim:
    """Generate, import and run in this process (the semantics tests)."""
    from machine import Machine, scenario_from_json

    sc = scenario_from_json({"name": "test", **(scenario or {})})
    ov = {**sc.attributes, **(overrides or {})}
    compiled = compile_program(doc, mapping=mapping, overrides=ov, check=check)
    mod, core = load_generated(compiled.files)
    from dualflow_rt.trace import Recorder

    m = Machine(sc)
    prog = core.load(mod)
    prog.hold = sc.hold_ticks  # as the runner does
    rec = Recorder(prog, m)
    n = mod.simulate(prog, m, ticks if ticks is not None else sc.ticks, rec)
    out = prog.outcome()
    out["ticks"] = n
    out["errors"] = prog.errors
    return Sim(out, rec.arrays(), mod, prog, compiled.files)


def cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "server.cli_run", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=timeout,
    )


def run_json(*args: str) -> dict[str, Any]:
    """`dualflow run ... --json`: the outcome; the exit status must agree with it (0 for
    `done`, 1 for an error; README.md, "Exit status")."""
    res = cli("run", *args, "--json")
    assert res.returncode in (0, 1), res.stdout + res.stderr
    outcome: dict[str, Any] = json.loads(res.stdout.strip().splitlines()[-1])
    if outcome["event"] == "error":
        assert res.returncode == 1, outcome
    return outcome


def load_trace(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


# ---------------------------------------------------------------------------- judges


def max_push(trace: dict[str, np.ndarray]) -> float:
    """The largest displacement of the object from where it lay, before it was first
    gripped (from the trace: object.x/y and object.gripped)."""
    gripped = trace["object.gripped"] > 0.5
    first = int(np.argmax(gripped)) if gripped.any() else len(gripped)
    x, y = trace["object.x"], trace["object.y"]
    if not np.isfinite(x[0]):
        return 0.0
    upto = min(first + 1, len(x))
    d = np.hypot(x[:upto] - x[0], y[:upto] - y[0])
    return float(np.nanmax(d)) if upto else 0.0


def final(trace: dict[str, np.ndarray], name: str) -> float:
    return float(trace[name][-1])


def object_error_to(trace: dict[str, np.ndarray], target: tuple[float, float]) -> float:
    x, y = final(trace, "object.x"), final(trace, "object.y")
    return math.hypot(x - target[0], y - target[1])


AXES = ("x", "y", "fingers")
COAST = 2e-4  # m: how far the faulted axis may move after the error (coasting only)


def faulted_axis(scenario: Any, outcome: dict[str, Any]) -> str | None:
    """The axis of the scenario's first channel fault, else the one in the error's element
    (`PickAndPlace/xAxis/act` → x), else None."""
    from machine import AXIS_NAMES, CHANNEL_FAULTS

    for f in scenario.faults:
        if f.kind in CHANNEL_FAULTS:
            return str(AXIS_NAMES[f.channel])
    element = str((outcome.get("error") or {}).get("element") or "")
    for axis in AXES:
        if f"{axis}Axis" in element.split("/"):
            return axis
    return None


def safe_stop_problems(
    scenario: Any, outcome: dict[str, Any], tr: dict[str, np.ndarray]
) -> list[str]:
    """The safe stop judged from the trace (docs/runtime.md, "The safe stop"), for a run
    that ended with an error no node handled: every actuator command exactly 0 from the
    error's tick (its step 5, so its trace row) to the end; the run goes on for the
    scenario's hold; a command of the faulted axis is never larger in magnitude in the
    ticks where its sensor reports a fault than before; the faulted axis moves less than
    COAST after the error."""
    out: list[str] = []
    err = outcome.get("error") or {}
    k = outcome.get("end_tick")
    if outcome.get("event") != "error" or k is None:
        return [f"not an error of the program: {outcome.get('event')} {err}"]
    n = len(tr["t"])
    if err.get("tick") != k:
        out.append(f"the error's tick {err.get('tick')} is not the end tick {k}")
    hold = min(scenario.hold_ticks, scenario.ticks - k - 1)
    if n != k + 1 + hold:
        out.append(f"{n} ticks run, not {k + 1 + hold} (the error at {k}, a hold of {hold})")
    want = {"tick": k, "hold_ticks": hold, "hold": hold * scenario.tick}
    if outcome.get("safe_stop") != want:
        out.append(f"safe_stop {outcome.get('safe_stop')}, not {want}")
    for axis in AXES:  # from step 5 of the error's tick: its row shows the command held
        u = tr[f"{axis}.u"]
        bad = np.flatnonzero(u[k:] != 0.0)
        if bad.size:
            out.append(f"{axis}.u = {u[k + bad[0]]} at tick {k + bad[0]}, after the error")
        if tr[f"{axis}.force"][k:].any():
            out.append(f"{axis}.force not 0 after the error")
    if outcome.get("actuators") != [0.0, 0.0, 0.0]:
        out.append(f"final commands {outcome.get('actuators')}")
    axis = faulted_axis(scenario, outcome)
    if axis is not None:
        pos = tr[f"{axis}.pos"]
        moved = float(np.max(np.abs(pos[k:] - pos[k])))
        if moved >= COAST:
            out.append(f"{axis} moves {moved * 1000:.3f} mm after the error")
        status = tr[f"{axis}.sensor_status"]
        seen = np.flatnonzero(status != 0)
        if seen.size and seen[0] <= k:
            u = tr[f"{axis}.u"]
            first = int(seen[0])
            before = abs(float(u[first - 1])) if first > 0 else 0.0
            worst = float(np.max(np.abs(u[first : k + 1])))
            if worst > before:
                out.append(
                    f"{axis}.u grows from {before} to {worst} while its sensor is faulted "
                    f"(ticks {first}-{k})"
                )
    return out
