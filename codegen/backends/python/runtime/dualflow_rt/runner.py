"""Run a generated program against the simulated machine.

    python -m dualflow_rt.runner --scenario SCENARIO.json [--program program.py]
                                 [--trace OUT.npz] [--outcome OUT.json] [--ticks N]

The simulator is the package `dualflow_sim` next to the program (a copy of Dualflow's
package `machine`), else Dualflow's own `machine`. The last line printed is the outcome
as one JSON object.
"""

from __future__ import annotations

import gc
import importlib.util
import sys
import time
from pathlib import Path
from typing import Any

from .runner_cli import clean, runner_main, safe_stop


def _simulator() -> tuple[Any, Any]:
    try:
        from dualflow_sim import Machine, load_scenario  # type: ignore[import-not-found]
    except ImportError:
        from machine import Machine, load_scenario  # type: ignore[no-redef]
    return Machine, load_scenario


def load_module(path: Path) -> Any:
    spec = importlib.util.spec_from_file_location("dualflow_program", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot load {path}")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(
    program: Path,
    scenario_path: Path,
    trace: Path | None = None,
    ticks: int | None = None,
    measure: bool = False,
    rows: Any = None,
) -> dict[str, Any]:
    """`rows(names, values)`, when given, receives the plant's channels of every tick
    run (values[k, j] is channel names[j] at tick k) before the outcome is returned (a
    sweep's metrics without a trace file, codegen/sweeps/worker.py)."""
    from . import core
    from .trace import Recorder

    t_start = time.perf_counter()
    Machine, load_scenario = _simulator()
    mod = load_module(program)
    scenario = load_scenario(scenario_path)
    if abs(scenario.tick - mod.TICK) > 1e-12:
        raise SystemExit(
            f"the scenario's tick ({scenario.tick} s) differs from the program's ({mod.TICK} s)"
        )
    machine = Machine(scenario)
    prog = core.load(mod, measure=measure)
    prog.hold = scenario.hold_ticks
    rec = Recorder(prog, machine) if trace is not None or rows is not None else None
    n = scenario.ticks if ticks is None else ticks
    gc.collect()
    gc.disable()  # the loop allocates no cycles: no collector pauses in the timing
    try:
        t0 = time.perf_counter()
        ran = mod.simulate(prog, machine, n, rec)
        sim_s = time.perf_counter() - t0
    finally:
        gc.enable()
    out = prog.outcome()
    if ticks is not None and out["error"] is not None and out["error"]["code"] == "timeout":
        # the caller's own tick limit cut the run short: not an error of the program
        out = {"event": "stopped", "error": None, "end_tick": None}
    pose = machine.object_pose()
    ch = machine.channels()
    result: dict[str, Any] = {
        "event": out["event"],
        "error": out["error"],
        "ticks": ran,
        "object": None if pose is None else {"x": pose[0], "y": pose[1]},
        "fingers": machine.fingers_opening(),
        "actuators": [ch["x.u"], ch["y.u"], ch["fingers.u"]],
        "max_push": machine.max_push,
        "sim_s": sim_s,
        "program": mod.NAME,
        "mapping": mod.MAPPING,
        "scenario": scenario.name,
        "end_tick": out["end_tick"],
        "errors": prog.errors,
    }
    if prog.halt < ran:
        result["safe_stop"] = safe_stop(prog.halt, ran, scenario.tick)
    if prog.native_ids:
        result["native_thread_ids"] = prog.native_ids
    result["simulator"] = Machine.__module__
    result["dualflow_imported"] = sorted(
        m for m in sys.modules if m.split(".")[0] in ("blocks", "codegen", "machine", "server")
    )
    if measure:
        result["measured"] = {
            t["name"]: {
                "max_ns": max(s) if s else 0,
                "mean_ns": (sum(s) / len(s)) if s else 0.0,
                "releases": len(s),
            }
            for t, s in zip(mod.TASKS, prog.task_ns, strict=True)
        }
    if rec is not None and rows is not None:
        import numpy as np

        names = machine.channel_names()
        rows(names, np.array(rec.mrows, dtype=np.float64).reshape(len(rec.mrows), len(names)))
    if rec is not None and trace is not None:
        rec.save(str(trace), result)
    result["run_s"] = time.perf_counter() - t_start
    return clean(result)


def main(argv: list[str] | None = None) -> int:
    return runner_main(
        argv,
        prog="python -m dualflow_rt.runner",
        description=__doc__.split("\n")[0],
        program="module",
        default=Path(__file__).resolve().parent.parent / "program.py",
        run=run,
    )


if __name__ == "__main__":
    sys.exit(main())
