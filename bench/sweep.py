"""Sweep throughput (docs/sweeps.md "Throughput", docs/performance.md): PickAndPlace in C
(`single`) over a grid of object displacements.

    .venv/bin/python bench/sweep.py [--runs 1000] [--sample 20] [--no-ray] [--json OUT]

Reports runs per second of the local engine with 1 and 2 workers, the outcome alone
(`"metrics": false`), and with 2 workers with the metrics from every tick's plant
channels (the program generated and built once, outside the timing: `generate_s`);
against separate `dualflow run` calls (each generating, compiling and running one
scenario in its own processes: measured on `--sample` of them and extrapolated to
`--runs`, as the output says); and the same sweep on a local Ray (`ray.init(num_cpus=2)`)
with Ray's overhead per task (no-op tasks).
Target (issue 17): the local engine at least 20 times faster than separate calls.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import blocks  # noqa: E402
from codegen.sweeps import (  # noqa: E402
    LocalEngine,
    RayEngine,
    Sweep,
    base_scenario,
    execute,
    prepare,
)
from codegen.sweeps.execute import batches  # noqa: E402

PROGRAM = ROOT / "examples" / "pick_and_place.json"


def grid_sweep(runs: int, metrics: bool) -> Sweep:
    nx = max(1, int(math.sqrt(runs)))
    ny = math.ceil(runs / nx)
    return Sweep.model_validate(
        {
            "name": "bench",
            "program": {"file": str(PROGRAM)},
            "scenario": "nominal",
            "language": "c",
            "mapping": "single",
            "metrics": metrics,
            "axes": [
                {
                    "path": "object.x",
                    "offset": True,
                    "linspace": {"start": -0.012, "stop": 0.012, "num": nx},
                },
                {
                    "path": "object.y",
                    "offset": True,
                    "linspace": {"start": -0.010, "stop": 0.010, "num": ny},
                },
            ],
        }
    )


def separate_calls(sample: int, base: dict[str, Any]) -> float:
    """Seconds per `dualflow run` (generate, compile, run), the mean of `sample` calls,
    each on its own displaced scenario; no build cache (as a user's separate calls)."""
    env = {k: v for k, v in os.environ.items() if k != "DUALFLOW_C_CACHE"}
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(sample):
            sc = dict(base)
            sc["object"] = {**base["object"], "x": base["object"]["x"] + 1e-4 * i}
            sc["name"] = f"sep{i}"
            sc["expect"] = None
            path = Path(tmp) / f"sep{i}.json"
            path.write_text(json.dumps(sc), encoding="utf-8")
            cmd = [sys.executable, "-m", "server.cli", "run", str(PROGRAM), "--lang", "c"]
            cmd += ["--mapping", "single", "--scenario", str(path), "--json"]
            t0 = time.perf_counter()
            subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, check=True)
            times.append(time.perf_counter() - t0)
    return sum(times) / len(times)


def ray_overhead(ray: Any, n: int = 200) -> float:
    """Seconds per no-op Ray task, submitted all at once and waited for."""

    def noop(x: int) -> int:
        return x

    f = ray.remote(num_cpus=1)(noop)
    ray.get([f.remote(i) for i in range(20)])  # workers up
    t0 = time.perf_counter()
    ray.get([f.remote(i) for i in range(n)])
    return (time.perf_counter() - t0) / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--sample", type=int, default=20)
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--json", help="write the numbers here")
    args = ap.parse_args()
    sweep = grid_sweep(args.runs, False)
    doc = blocks.load(PROGRAM)
    base = base_scenario("nominal")
    load = os.getloadavg()[0]
    out: dict[str, Any] = {"runs": sweep.size(), "cores": os.cpu_count(), "load_before": load}
    prep = prepare(sweep, doc, base, revision="bench")
    out["generate_s"] = prep.generate_s
    try:
        for w, metrics in ((1, False), (2, False), (2, True)):
            prep.sweep = grid_sweep(args.runs, metrics)
            t0 = time.perf_counter()
            res = execute(prep, LocalEngine(w))
            wall = time.perf_counter() - t0
            assert len(res.rows) == sweep.size()
            key = f"local_{w}" + ("_metrics" if metrics else "")
            out[key] = {
                "wall_s": wall,
                "runs_per_s": sweep.size() / wall,
                "done": sum(r["event"] == "done" for r in res.rows),
                "mean_run_s": sum(r["wall_s"] for r in res.rows) / len(res.rows),
                "mean_sim_s": sum(r["sim_s"] for r in res.rows) / len(res.rows),
            }
            print(
                f"local, {w} worker(s), {'with' if metrics else 'without'} metrics: "
                f"{sweep.size()} runs in {wall:.1f} s = {sweep.size() / wall:.1f} runs/s",
                flush=True,
            )
        prep.sweep = sweep
        if not args.no_ray:
            import ray

            t0 = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            out["ray_init_s"] = time.perf_counter() - t0
            try:
                per_task = ray_overhead(ray)
                t0 = time.perf_counter()
                res = execute(prep, RayEngine())
                wall = time.perf_counter() - t0
                tasks = len(batches(prep.points, prep.digests, 2))
                out["ray_2"] = {
                    "wall_s": wall,
                    "runs_per_s": sweep.size() / wall,
                    "noop_task_s": per_task,
                    "tasks": tasks,
                }
                print(
                    f"ray (local, 2 CPUs): {sweep.size()} runs in {wall:.1f} s = "
                    f"{sweep.size() / wall:.1f} runs/s; a no-op task costs "
                    f"{per_task * 1e3:.2f} ms ({tasks} tasks of up to 50 runs)",
                    flush=True,
                )
            finally:
                ray.shutdown()
    finally:
        prep.close()
    per_call = separate_calls(args.sample, base)
    out["separate"] = {
        "sample": args.sample,
        "per_call_s": per_call,
        "extrapolated_wall_s": per_call * sweep.size(),
    }
    best = max(out["local_1"]["runs_per_s"], out["local_2"]["runs_per_s"])
    out["speedup_vs_separate"] = best * per_call
    out["scaling_2_over_1"] = out["local_2"]["runs_per_s"] / out["local_1"]["runs_per_s"]
    out["load_after"] = os.getloadavg()[0]
    print(
        f"separate `dualflow run` calls: {per_call:.2f} s each (mean of {args.sample}, "
        f"extrapolated to {sweep.size()}: {per_call * sweep.size():.0f} s)"
    )
    print(
        f"local engine vs separate calls: {out['speedup_vs_separate']:.0f}x faster "
        f"(target >= 20x); 2 workers / 1 worker: {out['scaling_2_over_1']:.2f}x; "
        f"load average {load:.1f} -> {out['load_after']:.1f} on {os.cpu_count()} cores"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0 if out["speedup_vs_separate"] >= 20 else 1


if __name__ == "__main__":
    sys.exit(main())
