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
    res = cli("run", *args, "--json")
    assert res.returncode == 0, res.stdout + res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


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
