"""Back-to-back runs of the C back end against the simulated machine: per scenario the C
trace equals the Python back end's (1e-9 relative, every channel, every tick); the
traces of every mapping in C are identical; the acceptance physics of PickAndPlace, judged
from the trace."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from codegenlib import safe_stop_problems

import blocks
from codegen.passes import compile_program
from codegen.runs import run_directory, write_files
from machine import load_scenario

ROOT = Path(__file__).resolve().parent.parent
PP = ROOT / "examples" / "pick_and_place.json"
SCEN = ROOT / "examples" / "scenarios"
POSITIONS = ["nominal", "dx_minus10", "dx_minus5", "dx_plus5", "dx_plus10"]
HEAVY = ["heavy_2kg", "heavy_2kg_dx_plus10"]  # loads the squeeze holds (docs/machine.md §2)
FAULTS = sorted(
    p.stem
    for p in SCEN.glob("*.json")
    if p.stem not in (*POSITIONS, *HEAVY, "no_object", "three_axis_10s")
    and (load_scenario(p).expect is not None and load_scenario(p).expect.event == "error")  # type: ignore[union-attr]
)
ALL = sorted(p.stem for p in SCEN.glob("*.json") if p.stem != "three_axis_10s")
# every scenario in which the program ends with an error no node handles: the safe stop
STOPS = sorted(
    p.stem
    for p in SCEN.glob("*.json")
    if (sc := load_scenario(p)).expect is not None and sc.expect.event == "error"
)
MAPPINGS = ["sequential", "single", "multi"]
P2 = (0.30, 0.05)

pytestmark = pytest.mark.usefixtures("c_toolchain")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """(language, mapping, scenario) -> (outcome, trace arrays), computed once each."""
    doc = blocks.load(PP)
    dirs: dict[str, Path] = {}
    cache: dict[tuple[str, str, str], tuple[dict[str, Any], dict[str, np.ndarray]]] = {}
    tmp = tmp_path_factory.mktemp("runs")

    def get(lang: str, mapping: str, scenario: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        key = (lang, mapping, scenario)
        if key not in cache:
            path = SCEN / f"{scenario}.json"
            trace = tmp / f"{lang}-{mapping}-{scenario}.npz"
            sc = load_scenario(path)
            # one generated directory serves every scenario without attribute overrides
            where = f"{lang}-{mapping}-{scenario}" if sc.attributes else f"{lang}-{mapping}"
            if where not in dirs:
                d = tmp / where
                compiled = compile_program(
                    doc, language=lang, mapping=mapping, overrides=dict(sc.attributes)
                )
                write_files(compiled.files, d)
                dirs[where] = d
            out = run_directory(dirs[where], lang, path, trace=trace)
            with np.load(trace) as z:
                cache[key] = (out, {k: z[k] for k in z.files if k != "meta"})
        return cache[key]

    return get


def _compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray], rel: float) -> list[str]:
    bad: list[str] = []
    if set(a) != set(b):
        return [f"channels differ: {sorted(set(a) ^ set(b))[:8]}"]
    for k in sorted(a):
        x, y = a[k], b[k]
        if x.shape != y.shape:
            bad.append(f"{k}: {x.shape} ticks vs {y.shape}")
            continue
        if x.dtype.kind == "f" or y.dtype.kind == "f":
            xf, yf = x.astype(np.float64), y.astype(np.float64)
            same = (xf == yf) | (np.isnan(xf) & np.isnan(yf))
            same |= np.abs(xf - yf) <= rel * np.maximum(np.abs(xf), np.abs(yf))
        else:
            same = x == y
        if not same.all():
            i = int(np.argmin(same))
            bad.append(f"{k} at tick {i}: {x[i]!r} vs {y[i]!r}")
    return bad


@pytest.mark.parametrize("scenario", ALL)
def test_c_trace_equals_python_trace(runs: Any, scenario: str) -> None:
    co, ct = runs("c", "sequential", scenario)
    po, pt = runs("python", "sequential", scenario)
    bad = _compare(ct, pt, 1e-9)
    assert not bad, f"{scenario}: {bad[:5]}"
    assert co["event"] == po["event"] and co["ticks"] == po["ticks"]
    assert co["error"] == po["error"]


@pytest.mark.parametrize("mapping", MAPPINGS)
@pytest.mark.parametrize("scenario", STOPS)
def test_an_unhandled_error_holds_every_actuator_at_zero_for_the_hold(
    runs: Any, scenario: str, mapping: str
) -> None:
    """docs/runtime.md, "The safe stop", judged from the C trace of every mapping: every
    command exactly 0 from the error's tick to the end of a run that goes on for the
    scenario's hold; the faulted axis only coasts (< 0.2 mm); no command grows while its
    sensor is faulted. The traces of every mapping are identical, and the Python back
    end's trace is the same bit for bit."""
    sc = load_scenario(SCEN / f"{scenario}.json")
    out, t = runs("c", mapping, scenario)
    assert not safe_stop_problems(sc, out, t), (scenario, mapping)
    if mapping == "sequential":
        po, pt = runs("python", "sequential", scenario)
        assert not _compare(t, pt, 0.0), scenario
        assert {k: po[k] for k in ("event", "error", "ticks", "safe_stop", "actuators")} == {
            k: out[k] for k in ("event", "error", "ticks", "safe_stop", "actuators")
        }
    else:
        _o, seq = runs("c", "sequential", scenario)
        assert not _compare(seq, t, 0.0), (scenario, mapping)


@pytest.mark.slow  # the matrix of mappings by scenarios (docs/testing.md)
@pytest.mark.parametrize("mapping", ["single", "multi"])
@pytest.mark.parametrize("scenario", [*POSITIONS, "no_object"])
def test_every_mapping_gives_the_same_trace(runs: Any, mapping: str, scenario: str) -> None:
    _o, seq = runs("c", "sequential", scenario)
    out, other = runs("c", mapping, scenario)
    bad = _compare(seq, other, 0.0)
    assert not bad, f"{mapping} vs sequential, {scenario}: {bad[:5]}"
    if mapping == "multi":
        assert len(set(out["native_thread_ids"].values())) > 1


def _end(t: dict[str, np.ndarray], name: str) -> float:
    return float(t[name][-1])


@pytest.mark.parametrize("scenario", [*POSITIONS, *HEAVY])
def test_pick_and_place_physics(runs: Any, scenario: str) -> None:
    out, t = runs("c", "sequential", scenario)
    assert out["event"] == "done", out["error"]
    assert out["max_push"] <= 1e-3
    assert _end(t, "fingers.pos") >= 0.05  # open again
    assert _end(t, "object.gripped") == 0.0
    d = math.hypot(_end(t, "object.x") - P2[0], _end(t, "object.y") - P2[1])
    assert d <= 1e-3, f"the object ends {d * 1000:.2f} mm from P2"


def test_no_object_ends_with_missed_and_actuators_at_zero(runs: Any) -> None:
    out, t = runs("c", "sequential", "no_object")
    assert out["event"] == "error"
    assert out["error"]["code"] == "missed" and out["error"]["via"].endswith(".missed")
    for ch in ("x.u", "y.u", "fingers.u"):
        assert _end(t, ch) == 0.0


@pytest.mark.parametrize("scenario", FAULTS)
def test_faults_end_with_their_error(runs: Any, scenario: str) -> None:
    sc = load_scenario(SCEN / f"{scenario}.json")
    out, t = runs("c", "sequential", scenario)
    assert out["event"] == "error"
    assert sc.expect is not None
    if sc.expect.code:
        assert out["error"]["code"] == sc.expect.code
    if sc.expect.element:
        assert sc.expect.element in out["error"]["element"].split("/")
    for ch in ("x.u", "y.u", "fingers.u"):
        assert _end(t, ch) == 0.0, ch


def _carry(t: dict[str, np.ndarray]) -> np.ndarray:
    """The ticks of the carry: the object gripped and the wrist moving toward P2 (the
    only move to lower y with the object)."""
    return (t["object.gripped"] == 1.0) & (t["y.vel"] < -1e-3)


@pytest.mark.parametrize("scenario", ["nominal", "noisy", *HEAVY])
def test_the_grip_holds_the_object_by_force_during_the_carry(runs: Any, scenario: str) -> None:
    """From the trace physics (docs/machine.md §2): during the carry the pads press with
    the Grasp's squeeze, the object follows the fingers exactly, and the pads' friction
    2·μ_g·N covers the y force the object's motion needs (inertia plus sliding friction)."""
    sc = load_scenario(SCEN / f"{scenario}.json")
    assert sc.object is not None
    _o, t = runs("c", "sequential", scenario)
    carry = _carry(t)
    assert carry.sum() > 1000  # more than a second of carrying
    force = t["grip.force"][carry]
    assert (force > 0.0).all() and np.allclose(force, 10.0)  # Grasp.squeeze's default
    assert (t["grip.slip"][carry] == 0.0).all()
    for axis in ("x", "y"):  # the object keeps its offset from the wrist
        off = (t[f"object.{axis}"] - t[f"{axis}.pos"])[carry]
        assert np.ptp(off) <= 1e-9, axis
    k = np.flatnonzero(carry[:-1])
    vx, vy = t["x.vel"], t["y.vel"]
    m, g = sc.object.mass, sc.machine.gravity
    need = m * (vy[k + 1] - vy[k]) / sc.tick + sc.object.mu * m * g * vy[k] / np.hypot(vx[k], vy[k])
    cap = 2.0 * sc.object.grip_mu * t["grip.force"][k]
    assert (np.abs(need) <= cap).all()
    assert np.abs(need).max() > 0.1 * np.abs(need).mean() > 0.0  # the check is not vacuous


@pytest.mark.parametrize("scenario", ["slippery", "heavy_weak_squeeze"])
def test_a_grip_too_weak_loses_the_object_and_the_program_says_so(runs: Any, scenario: str) -> None:
    out, t = runs("c", "sequential", scenario)
    assert out["event"] == "error"
    assert out["error"]["code"] == "lost" and out["error"]["element"].endswith("MoveP2")
    # the pads pressed on it and it slipped, then it was lost: left behind, far from P2
    pressed = t["grip.force"] > 0.0
    assert pressed.any() and (t["grip.slip"][pressed] == 1.0).any()
    assert _end(t, "object.gripped") == 0.0
    d = math.hypot(_end(t, "object.x") - P2[0], _end(t, "object.y") - P2[1])
    assert d > 0.05
    # the error came when a touch sensor lost the object, during the move to P2
    tick = out["error"]["tick"]
    assert not (t["touch.left"][tick] and t["touch.right"][tick])
    assert t["touch.left"][: tick - 1].max() == 1.0
