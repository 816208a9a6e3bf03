"""Servo-loop benchmark (not a test): the three-axis-servo workload as the Dualflow
program, against hand-written loops of the same equations, in the same run.

    .venv/bin/python bench/servo_loop.py [--axes 3 100] [--repeat 3] [--ticks N] [--json]

Workload: N `std.Servo` axes with ramp set points (examples/three_axis_servo.json, built by
tools/build_three_axis.py; the N-axis variant is built into a temporary directory), 1 ms
tick, scenario examples/scenarios/three_axis_10s.json (10 s simulated). The machine has
three axes: Servo i drives machine axis i mod 3 (with N > 3 several controllers share an
axis, with the same set point).

Measured, each the best of --repeat:
- Dualflow Python / C: `codegen.run` (`dualflow run --json`), its `sim_s` — the simulation
  loop alone in the child process (no generation, compilation or start-up), the machine
  simulator included (Python's for Python, the C plant for C);
- hand-written Python: one function, plain floats and lists, the same equations: every
  20 ms the set point LIMIT(x0 + rate·t, 0, top), the quantised position, PI
  u = Kp·e + I, I := I + Ki·T·e, force gain·sat(u); every tick the machine's exact
  discretised axis update (machine.discretise) with the end stops;
- hand-written C: bench/servo_loop_ref.c, the same loop, compiled here with gcc -O2.
The hand-written loops run as many ticks as the Dualflow run did. Ratios: Dualflow time /
hand-written time of the same language; targets (issue 15): Python within 3x, C within 2x.
Also printed: µs per tick per axis (the growth with the number of axes) and the machine's
load average before and after the run (the figures move with it; the ratios, measured
side by side, move less).
`--lang c` is measured when the C back end is available, else reported "not available".
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

import build_three_axis  # noqa: E402

from blocks import load  # noqa: E402
from machine import SERVO_KI, SERVO_KP, SERVO_T, discretise, load_scenario  # noqa: E402

SCENARIO = ROOT / "examples" / "scenarios" / "three_axis_10s.json"
PROGRAM = ROOT / "examples" / "three_axis_servo.json"
REF_C = Path(__file__).resolve().parent / "servo_loop_ref.c"
TARGETS = {"python": 3.0, "c": 2.0}


def plant(scenario: Path) -> dict[str, Any]:
    sc = load_scenario(scenario)
    mp = sc.machine
    q = mp.quantum
    cpm = 1.0 / q if q else 0.0
    cpm = float(round(cpm)) if q and abs(cpm - round(cpm)) < 1e-6 * cpm else cpm
    return {
        "dt": sc.tick,
        "cpm": cpm,
        "mats": [discretise(a.mass, a.friction, sc.tick) for a in mp.axes],
        "lo": [a.stop_low for a in mp.axes],
        "hi": [a.stop_high for a in mp.axes],
        "x0": [a.initial for a in mp.axes],
        "gain": [a.gain for a in mp.axes],
        "umax": [a.u_max for a in mp.axes],
    }


def hand_python(n: int, ticks: int, p: dict[str, Any]) -> tuple[float, list[float]]:
    """The hand-written pure-Python loop; returns (loop seconds, final positions)."""
    dt = p["dt"]
    cpm = p["cpm"]
    flat = [c for m in p["mats"] for c in m]
    (a11, a12, a21, a22, g1, g2, b11, b12, b21, b22, h1, h2,
     c11, c12, c21, c22, k1, k2) = flat  # fmt: skip
    lo0, lo1, lo2 = p["lo"]
    hi0, hi1, hi2 = p["hi"]
    x0, x1, x2 = p["x0"]
    v0 = v1 = v2 = 0.0
    chans = [i % 3 for i in range(n)]
    starts = build_three_axis.STARTS
    rates = build_three_axis.RATES
    tops = build_three_axis.TOPS
    gain = p["gain"]
    umax = p["umax"]
    integ = [0.0] * n
    f = [0.0, 0.0, 0.0]
    kp, kit = SERVO_KP, SERVO_KI * SERVO_T
    period = round(SERVO_T / dt)
    floor = math.floor
    t0 = time.perf_counter()
    for k in range(ticks):
        if k % period == 0:
            t = k * dt
            pos = (x0, x1, x2)
            for i in range(n):
                c = chans[i]
                sp = starts[c] + rates[c] * t
                sp = 0.0 if sp < 0.0 else (tops[c] if sp > tops[c] else sp)
                e = sp - floor(pos[c] * cpm + 0.5) / cpm
                u = kp * e + integ[i]
                integ[i] += kit * e
                lim = umax[c]
                u = lim if u > lim else (-lim if u < -lim else u)
                f[c] = gain[c] * u
        f0, f1, f2 = f
        y = a11 * x0 + a12 * v0 + g1 * f0
        w = a21 * x0 + a22 * v0 + g2 * f0
        if not lo0 <= y <= hi0:
            y, w = (hi0 if y > hi0 else lo0), 0.0
        x0, v0 = y, w
        y = b11 * x1 + b12 * v1 + h1 * f1
        w = b21 * x1 + b22 * v1 + h2 * f1
        if not lo1 <= y <= hi1:
            y, w = (hi1 if y > hi1 else lo1), 0.0
        x1, v1 = y, w
        y = c11 * x2 + c12 * v2 + k1 * f2
        w = c21 * x2 + c22 * v2 + k2 * f2
        if not lo2 <= y <= hi2:
            y, w = (hi2 if y > hi2 else lo2), 0.0
        x2, v2 = y, w
    return time.perf_counter() - t0, [x0, x1, x2]


def build_ref_c(work: Path) -> Path:
    exe = work / "servo_loop_ref"
    cmd = ["gcc", "-O2", "-std=c99", "-o", str(exe), str(REF_C), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


def hand_c(exe: Path, n: int, ticks: int, p: dict[str, Any]) -> tuple[float, list[float]]:
    args = [str(n), str(ticks), repr(p["dt"]), str(round(SERVO_T / p["dt"]))]
    args += [repr(SERVO_KP), repr(SERVO_KI), repr(SERVO_T), repr(p["cpm"])]
    for c in range(3):
        args += [repr(v) for v in p["mats"][c]]
        args += [repr(p[key][c]) for key in ("lo", "hi", "x0", "gain", "umax")]
        args += [repr(build_three_axis.STARTS[c]), repr(build_three_axis.RATES[c])]
        args += [repr(build_three_axis.TOPS[c])]
    out = subprocess.run([str(exe), *args], check=True, capture_output=True, text=True)
    res = json.loads(out.stdout)
    return float(res["sim_s"]), list(res["x"])


def dualflow(doc: Any, lang: str, ticks: int | None) -> dict[str, Any]:
    from codegen import run

    return run(doc, SCENARIO, language=lang, mapping="sequential", ticks=ticks).outcome


def measure(n: int, repeat: int, ticks: int | None, work: Path, exe: Path) -> dict[str, Any]:
    if n == 3:
        doc = load(PROGRAM)
    else:
        path = work / f"servo_{n}_axes.json"
        build_three_axis.main(["--axes", str(n), str(path)])
        doc = load(path)
    p = plant(SCENARIO)
    row: dict[str, Any] = {"axes": n}
    ran: int | None = None
    for lang in ("python", "c"):
        best: dict[str, Any] | None = None
        try:
            for _ in range(repeat):
                out = dualflow(doc, lang, ticks)
                if best is None or out["sim_s"] < best["sim_s"]:
                    best = out
        except Exception as exc:  # the C back end may not be there yet: say so
            row[f"dualflow_{lang}"] = {"available": False, "reason": str(exc).splitlines()[0]}
            continue
        assert best is not None
        ran = ran or int(best["ticks"])
        row[f"dualflow_{lang}"] = {
            "available": True,
            "event": best["event"],
            "ticks": best["ticks"],
            "sim_s": best["sim_s"],
            "us_per_tick": best["sim_s"] / best["ticks"] * 1e6,
            "us_per_tick_axis": best["sim_s"] / best["ticks"] * 1e6 / n,
            "fingers": best["fingers"],
        }
    n_ticks = ran or ticks or round(load_scenario(SCENARIO).duration / p["dt"])
    row["ticks"] = n_ticks
    for lang, fn in (
        ("python", lambda: hand_python(n, n_ticks, p)),
        ("c", lambda: hand_c(exe, n, n_ticks, p)),
    ):
        s, x = min((fn() for _ in range(repeat)), key=lambda r: r[0])
        row[f"hand_{lang}"] = {
            "sim_s": s,
            "us_per_tick": s / n_ticks * 1e6,
            "us_per_tick_axis": s / n_ticks * 1e6 / n,
            "x": x,
        }
        dual = row[f"dualflow_{lang}"]
        if dual["available"]:
            dual["ratio"] = dual["sim_s"] / s
            dual["target"] = TARGETS[lang]
            dual["met"] = dual["ratio"] <= TARGETS[lang]
    return row


def report(rows: list[dict[str, Any]], repeat: int) -> None:
    print(f"servo loop: sim_s, best of {repeat}; ratio = Dualflow / hand-written, same language")
    head = f"{'axes':>5} {'ticks':>6} {'lang':>7} {'Dualflow s':>11} {'hand s':>10} "
    print(
        head + f"{'µs/tick D':>10} {'µs/tick h':>10} {'µs/t/ax D':>10} {'ratio':>7} "
        f"{'target':>7}  verdict"
    )
    for r in rows:
        for lang in ("python", "c"):
            d, h = r[f"dualflow_{lang}"], r[f"hand_{lang}"]
            start = f"{r['axes']:>5} {r['ticks']:>6} {lang:>7}"
            if not d["available"]:
                print(
                    f"{start} {'n/a':>11} {h['sim_s']:>10.5f} {'n/a':>10} "
                    f"{h['us_per_tick']:>10.3f} {'n/a':>10} {'n/a':>7} {TARGETS[lang]:>6g}x  "
                    f"Dualflow {lang}: not available ({d['reason'][:70]})"
                )
                continue
            print(
                f"{start} {d['sim_s']:>11.5f} {h['sim_s']:>10.5f} {d['us_per_tick']:>10.3f} "
                f"{h['us_per_tick']:>10.3f} {d['us_per_tick_axis']:>10.4f} "
                f"{d['ratio']:>7.2f} {TARGETS[lang]:>6g}x  "
                + ("met" if d["met"] else "NOT met")
                + ("" if d["event"] == "done" else f" (run ended with {d['event']})")
            )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--axes", type=int, nargs="+", default=[3, 100])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--ticks", type=int, default=None, help="fewer ticks (smoke tests)")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="dualflow-bench-"))
    load_before = os.getloadavg()[0]
    try:
        exe = build_ref_c(work)
        rows = [measure(n, args.repeat, args.ticks, work, exe) for n in args.axes]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load = [load_before, os.getloadavg()[0]]
    report(rows, args.repeat)
    print(f"load average (1 min) before / after: {load[0]:.2f} / {load[1]:.2f}")
    if args.json:
        print(json.dumps({"rows": rows, "load": load}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
