"""PickAndPlace real-time factor (not a test), per language and mapping.

    .venv/bin/python bench/pick_and_place_rtf.py [--scenario nominal] [--repeat 3]
                     [--langs python c] [--mappings sequential single multi multi:2]
                     [--ticks N] [--json]

For each language and mapping: `codegen.run` of examples/pick_and_place.json against the
scenario (`dualflow run --json`), best of --repeat, real-time factor = simulated time
(ticks x tick) / `sim_s` (the simulation loop alone, in the child process, no trace).
Reference measured in the same run: the Python machine simulator alone
(machine.Machine, `step()` for the same number of ticks, commands held at 0): the
ceiling for a Python run, since every Python run steps it. Targets: >= 200x real time in
Python, >= 10,000x in C. A language whose back end is not available is reported so.
Printed after the table, each from this run: every `multi` mapping's real-time factor
against `single`'s (issue 15 target >= 0.7) and Python `sequential`'s against the machine
alone (target >= 0.6), and the load average before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from blocks import load  # noqa: E402
from machine import Machine, load_scenario  # noqa: E402

PROGRAM = ROOT / "examples" / "pick_and_place.json"
TARGETS = {"python": 200.0, "c": 10_000.0}


def machine_alone(scenario: Path, ticks: int, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        m = Machine(load_scenario(scenario))
        step = m.step
        t0 = time.perf_counter()
        for _k in range(ticks):
            step()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--langs", nargs="+", default=["python", "c"])
    ap.add_argument("--mappings", nargs="+", default=["sequential", "single", "multi", "multi:2"])
    ap.add_argument("--ticks", type=int, default=None, help="fewer ticks (smoke tests)")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    args = ap.parse_args(argv)
    from codegen import run

    load_before = os.getloadavg()[0]
    scenario = ROOT / "examples" / "scenarios" / f"{args.scenario}.json"
    tick = load_scenario(scenario).tick
    doc = load(PROGRAM)
    rows: list[dict[str, Any]] = []
    for lang in args.langs:
        for mapping in args.mappings:
            row: dict[str, Any] = {"lang": lang, "mapping": mapping, "target": TARGETS[lang]}
            try:
                best: dict[str, Any] | None = None
                for _ in range(args.repeat):
                    out = run(doc, scenario, language=lang, mapping=mapping, ticks=args.ticks)
                    out = out.outcome
                    if best is None or out["sim_s"] < best["sim_s"]:
                        best = out
            except Exception as exc:  # the C back end may not be there yet: say so
                row.update(available=False, reason=str(exc).splitlines()[0])
                rows.append(row)
                continue
            assert best is not None
            sim_t = best["ticks"] * tick
            rtf = sim_t / best["sim_s"]
            row.update(
                available=True,
                event=best["event"],
                ticks=best["ticks"],
                simulated_s=sim_t,
                sim_s=best["sim_s"],
                us_per_tick=best["sim_s"] / best["ticks"] * 1e6,
                rtf=rtf,
                met=rtf >= TARGETS[lang],
            )
            rows.append(row)
    ticks = next((r["ticks"] for r in rows if r["available"]), None)
    ticks = ticks or args.ticks or round(load_scenario(scenario).duration / tick)
    ref_s = machine_alone(scenario, ticks, args.repeat)
    ref_rtf = ticks * tick / ref_s
    print(f"PickAndPlace, scenario {args.scenario}, sim_s best of {args.repeat}")
    print(
        f"reference: the Python machine alone, {ticks} steps: {ref_s:.4f} s, "
        f"{ref_s / ticks * 1e6:.2f} µs/tick, {ref_rtf:,.0f}x real time"
    )
    print(
        f"{'lang':>7} {'mapping':>11} {'ticks':>6} {'sim_s':>9} {'µs/tick':>8} "
        f"{'RTF':>9} {'target':>8} {'RTF/machine':>11}  verdict"
    )
    for r in rows:
        if not r["available"]:
            print(
                f"{r['lang']:>7} {r['mapping']:>11}   not available ({r['reason'][:70]}); "
                f"target {r['target']:,.0f}x"
            )
            continue
        r["rtf_vs_machine"] = r["rtf"] / ref_rtf
        print(
            f"{r['lang']:>7} {r['mapping']:>11} {r['ticks']:>6} {r['sim_s']:>9.4f} "
            f"{r['us_per_tick']:>8.2f} {r['rtf']:>8,.0f}x {r['target']:>7,.0f}x "
            f"{r['rtf_vs_machine']:>11.2f}  "
            + ("met" if r["met"] else "NOT met")
            + ("" if r["event"] == "done" else f" (run ended with {r['event']})")
        )
    # the ratios of issue 15, each measured in this run: a multi mapping's real-time
    # factor against single's (target 0.7), Python sequential against the machine alone
    # (target 0.6: the program costs less than the machine it controls)
    by = {(r["lang"], r["mapping"]): r for r in rows if r["available"]}
    ratios: list[dict[str, Any]] = []
    for lang in args.langs:
        single = by.get((lang, "single"))
        for m in args.mappings:
            if m.startswith("multi") and single is not None and (lang, m) in by:
                v = by[(lang, m)]["rtf"] / single["rtf"]
                ratios.append({"ratio": f"{lang} {m} / {lang} single", "value": v, "target": 0.7})
    if ("python", "sequential") in by:
        v = by[("python", "sequential")]["rtf_vs_machine"]
        ratios.append({"ratio": "python sequential / machine alone", "value": v, "target": 0.6})
    for q in ratios:
        q["met"] = q["value"] >= q["target"]
        print(
            f"{q['ratio']:>36}: {q['value']:6.3f}  target >= {q['target']}  "
            + ("met" if q["met"] else "NOT met")
        )
    loadavg = [load_before, os.getloadavg()[0]]
    print(f"load average (1 min) before / after: {loadavg[0]:.2f} / {loadavg[1]:.2f}")
    if args.json:
        print(
            json.dumps(
                {
                    "scenario": args.scenario,
                    "machine_alone_s": ref_s,
                    "ticks": ticks,
                    "rows": rows,
                    "ratios": ratios,
                    "load": loadavg,
                }
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
