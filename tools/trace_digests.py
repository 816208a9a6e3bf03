"""Digests of the traces of every example on its scenarios, in both languages and every
built-in mapping: a restructuring of the code generator must leave them bit-identical.

    .venv/bin/python tools/trace_digests.py --write var/trace-digests.json   # before
    .venv/bin/python tools/trace_digests.py --compare var/trace-digests.json # after

Each run goes through the command line (`dualflow run … --trace`), so the tool does not
depend on the code's inner layout. A digest is the SHA-256 of every channel's name,
dtype, shape and bytes, in name order (the metadata without its
wall-clock times and thread ids), and
the outcome's event.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DUALFLOW = ROOT / ".venv" / "bin" / "dualflow"
LANGUAGES = ("python", "c")
MAPPINGS = ("sequential", "single", "multi")
# Which scenarios each example runs on (the three-axis scenarios drive three_axis_servo
# and its variant three_axis_filtered).
SCENARIOS = ROOT / "examples" / "scenarios"
RUN_LOCAL = {"native_thread_ids", "task_thread_ids"}


def combinations() -> list[tuple[str, str, str, str]]:
    out = []
    for scenario in sorted(SCENARIOS.glob("*.json")):
        programs = (
            ("three_axis_servo", "three_axis_filtered")
            if scenario.stem.startswith("three_axis")
            else ("pick_and_place",)
        )
        for program in programs:
            for lang in LANGUAGES:
                for mapping in MAPPINGS:
                    out.append((program, scenario.stem, lang, mapping))
    return out


def _without_times(meta: str) -> str:
    """The trace's metadata without what differs between two runs of the same code: the
    outcome's wall-clock figures (`sim_s`, any `*_s`) and the processes' thread ids."""
    data = json.loads(meta)
    outcome = data.get("outcome")
    if isinstance(outcome, dict):
        data["outcome"] = {
            k: v for k, v in outcome.items() if not k.endswith("_s") and k not in RUN_LOCAL
        }
    return json.dumps(data, sort_keys=True)


def digest_of(program: str, scenario: str, lang: str, mapping: str) -> dict[str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "t.npz"
        cmd = [
            str(DUALFLOW),
            "run",
            str(ROOT / "examples" / f"{program}.json"),
            "--lang",
            lang,
            "--mapping",
            mapping,
            "--scenario",
            str(SCENARIOS / f"{scenario}.json"),
            "--trace",
            str(trace),
            "--json",
        ]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        last = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else "{}"
        try:
            outcome = json.loads(last)
        except json.JSONDecodeError:
            outcome = {"event": f"unreadable: {last[:80]}"}
        event = str(outcome.get("event", outcome.get("error", "?")))
        if not trace.exists():
            return {"event": event, "trace": f"none (exit {done.returncode})"}
        h = hashlib.sha256()
        with np.load(trace, allow_pickle=False) as data:
            for name in sorted(data.files):
                a = data[name]
                if name == "meta":
                    a = np.array(_without_times(str(a)))
                h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
                h.update(np.ascontiguousarray(a).tobytes())
        return {"event": event, "trace": h.hexdigest()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path)
    group.add_argument("--compare", type=Path)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    combos = combinations()
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda c: digest_of(*c), combos))
    table = {"/".join(c): r for c, r in zip(combos, results, strict=True)}
    if args.write:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        args.write.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
        print(f"{len(table)} traces written to {args.write}")
        return 0
    before = json.loads(args.compare.read_text())
    differ = [k for k in sorted(set(before) | set(table)) if before.get(k) != table.get(k)]
    for k in differ:
        print(f"differs: {k}: before {before.get(k)}, now {table.get(k)}")
    print(f"{len(table) - len(differ)} of {len(table)} traces identical")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
