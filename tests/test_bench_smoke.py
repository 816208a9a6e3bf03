"""Smoke tests of the benchmark commands in bench/: each runs with a tiny size and prints
its figures. Nothing here is timed: the performance goals are met (or not) by the
benchmarks themselves (docs/performance.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def bench(*args: str) -> tuple[str, dict[str, Any]]:
    proc = subprocess.run(
        [sys.executable, *args, "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = proc.stdout.strip().splitlines()
    return proc.stdout, json.loads(lines[-1])


def test_three_axis_program_is_rebuilt_identically(tmp_path: Path) -> None:
    out = tmp_path / "three_axis_servo.json"
    subprocess.run([sys.executable, "tools/build_three_axis.py", str(out)], cwd=ROOT, check=True)
    assert out.read_bytes() == (ROOT / "examples" / "three_axis_servo.json").read_bytes()


def test_servo_loop_prints_figures() -> None:
    text, data = bench("bench/servo_loop.py", "--axes", "3", "4", "--repeat", "1", "--ticks", "60")
    assert "ratio" in text
    assert [r["axes"] for r in data["rows"]] == [3, 4]
    for row in data["rows"]:
        assert row["ticks"] == 60
        assert row["hand_python"]["sim_s"] > 0 and row["hand_c"]["sim_s"] > 0
        assert row["dualflow_python"]["available"]
        assert row["dualflow_python"]["ratio"] > 0
        c = row["dualflow_c"]
        assert ("ratio" in c) if c["available"] else "not available" in text
        # Same equations, same machine: the two hand-written loops agree.
        for a, b in zip(row["hand_python"]["x"], row["hand_c"]["x"], strict=True):
            assert abs(a - b) <= 1e-12


def test_pick_and_place_rtf_prints_figures() -> None:
    text, data = bench(
        "bench/pick_and_place_rtf.py",
        "--repeat",
        "1",
        "--ticks",
        "100",
        "--langs",
        "python",
        "--mappings",
        "sequential",
        "multi",
    )
    assert "RTF" in text and "reference" in text
    assert [(r["lang"], r["mapping"]) for r in data["rows"]] == [
        ("python", "sequential"),
        ("python", "multi"),
    ]
    for row in data["rows"]:
        assert row["available"] and row["ticks"] == 100 and row["rtf"] > 0


def test_check_generate_prints_figures() -> None:
    text, data = bench("bench/check_generate.py", "--sizes", "5", "20", "--check-blocks", "40")
    assert "growth" in text and "target" in text and "GET …/check" in text
    assert [r["instances"] for r in data["rows"]] == [5, 20]
    for row in data["rows"]:
        assert row["total_s"] > 0 and row["per_instance_us"] > 0 and row["files"] > 0
        assert row["cpu_s"] > 0 and len(row["load_average"]) == 3
    chk = data["server_check"]
    assert chk["blocks"] == 40 and len(chk["runs_s"]) == 3 and chk["median_s"] > 0


def test_api_load_prints_figures() -> None:
    text, data = bench("bench/api_load.py", "--quick")
    assert "write storm" in text and "peak RSS" in text and "target" in text
    assert [r["ops"] for r in data["batches"]] == [20, 60]
    assert all(r["status"] == 200 and r["per_op_ms"] > 0 for r in data["batches"])
    assert set(data["big_edit"]["statuses"]) == {200} and data["big_edit"]["warm_max_s"] > 0
    assert data["big_drawing"]["status"] in (200, 413)
    assert data["storm"]["accepted"] > 0
    assert data["reads"]["loaded"]["n"] > 0 and data["reads"]["idle"]["p95_s"] > 0
    assert data["peak_rss_mb"] > 0
    steps = ["start", "batches", "first_big_edit", "big_edits", "drawing", "storm"]
    assert list(data["hwm_mb"]) == [*steps, "reads_beside"]  # peak RSS after each step
    peaks = list(data["hwm_mb"].values())
    assert peaks == sorted(peaks) and peaks[0] > 0  # VmHWM never goes down
