"""The example of an imported C function (docs/language.md §13.6): ThreeAxisFiltered,
ThreeAxisServo with its set points through `filters.sp_filter`, runs in Python and C under
every mapping with the same traces bit for bit, and its set points are what the C function
itself computes from the original's, called directly (ctypes) on the same inputs."""

from __future__ import annotations

import ctypes
import importlib.util
import subprocess
from pathlib import Path

import numpy as np
import pytest

import blocks
from codegen import run

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "examples" / "scenarios" / "three_axis_10s.json"
VARIANT = ROOT / "examples" / "three_axis_filtered.json"
ORIGINAL = ROOT / "examples" / "three_axis_servo.json"
TICKS = 1200  # 1.2 s: the ramps and the filter's lag behind them
MAPPINGS = ("sequential", "single", "multi")


def _trace(doc: blocks.Document, tmp: Path, language: str, mapping: str) -> dict[str, np.ndarray]:
    out = tmp / f"{doc.name}-{language}-{mapping}.npz"
    result = run(doc, SCENARIO, language=language, mapping=mapping, trace=out, ticks=TICKS)
    assert result.outcome["event"] == "stopped", result.outcome
    with np.load(out) as z:
        return {k: z[k] for k in z.files if k != "meta"}


@pytest.fixture(scope="module")
def traces(
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    tmp = tmp_path_factory.mktemp("filtered")
    doc = blocks.load(VARIANT)
    return {(lang, m): _trace(doc, tmp, lang, m) for lang in ("python", "c") for m in MAPPINGS}


def test_the_variant_is_reproduced_and_checks_clean(tmp_path: Path) -> None:
    out = tmp_path / "v.json"
    script = ROOT / "tools" / "build_three_axis.py"
    subprocess.run([".venv/bin/python", str(script), "--filtered", str(out)], check=True, cwd=ROOT)
    assert out.read_bytes() == VARIANT.read_bytes()
    assert [d.format() for d in blocks.check(blocks.load(VARIANT))] == []


def test_python_and_c_traces_are_equal_bit_for_bit_under_every_mapping(
    traces: dict[tuple[str, str], dict[str, np.ndarray]],
) -> None:
    ref = traces[("python", "sequential")]
    for key, tr in traces.items():
        assert tr.keys() == ref.keys(), key
        differ = [k for k in ref if tr[k].tobytes() != ref[k].tobytes()]
        assert differ == [], (key, differ)


def _filter_library(tmp: Path) -> ctypes.CDLL:
    """The example's C function, compiled from its source as it is, called directly."""
    (src,) = (ROOT / "examples" / "libraries" / "csrc").glob("*/setpoint_filter.c")
    so = tmp / "libsp.so"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-ffp-contract=off",
            "-fPIC",
            "-shared",
            str(src),
            "-o",
            str(so),
        ],
        check=True,
    )
    lib = ctypes.CDLL(str(so))
    p = ctypes.POINTER(ctypes.c_double)
    lib.sp_filter.argtypes = [p, ctypes.c_int32, p, p, p]
    lib.sp_filter.restype = None
    return lib


def test_the_set_points_are_the_c_functions_of_the_original_ones(
    traces: dict[tuple[str, str], dict[str, np.ndarray]], tmp_path: Path
) -> None:
    variant = traces[("c", "sequential")]
    original = _trace(blocks.load(ORIGINAL), tmp_path, "python", "sequential")
    lib = _filter_library(tmp_path)
    spec = importlib.util.spec_from_file_location("b3", ROOT / "tools" / "build_three_axis.py")
    assert spec and spec.loader
    b3 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(b3)
    arr = ctypes.c_double * 3
    y, v, out = arr(*b3.STARTS), arr(0.0, 0.0, 0.0), arr()
    pos = [f"ThreeAxis{{}}/axis{k}.pos" for k in range(3)]
    orig = np.stack([original[p.format("Servo")] for p in pos], axis=1)
    filt = np.stack([variant[p.format("Filtered")] for p in pos], axis=1)
    state_y = np.stack([variant[f"ThreeAxisFiltered.y[{k}]"] for k in range(3)], axis=1)
    state_v = np.stack([variant[f"ThreeAxisFiltered.v[{k}]"] for k in range(3)], axis=1)
    # the ramp's updates, every 20 ms: the rows where the original's set points change
    # (after the Servos' start, row 0 holds the ramp at t = 0, the start positions)
    updates = [0] + [i for i in range(20, TICKS) if not np.array_equal(orig[i], orig[i - 1])]
    assert updates[:3] == [0, 20, 40] and len(updates) == (TICKS - 1) // 20 + 1
    for i, j in zip(updates, [*updates[1:], TICKS], strict=True):
        u = arr(*(b3.STARTS if i == 0 else orig[i]))
        lib.sp_filter(u, 3, out, y, v)
        # the filter's state and output hold the C function's results until the next
        # update, bit for bit
        assert (state_y[i:j] == np.array(y[:])).all(), i
        assert (state_v[i:j] == np.array(v[:])).all(), i
        if i >= 20:
            assert (filt[i:j] == np.array(out[:])).all(), i
    # and it is a different behaviour: the filtered set points lag the ramps, and so do
    # the axes (sensor positions), by what the filter says
    lag = orig - filt
    assert lag[:, 0].max() > 1e-3 and lag[:, 1].max() > 1e-3
    sensors = [f"ThreeAxis{{}}/axis{k}/sensor.x" for k in range(2)]
    moved_orig = np.stack([original[s.format("Servo")] for s in sensors], axis=1)
    moved_filt = np.stack([variant[s.format("Filtered")] for s in sensors], axis=1)
    assert (moved_orig[-1] - moved_filt[-1]).min() > 5e-4
