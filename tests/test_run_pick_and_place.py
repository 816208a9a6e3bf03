"""PickAndPlace on the simulated machine, through `dualflow run` (the generated code runs
in a separate process): the acceptance of docs/machine.md, judged from the physics in the
trace."""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from codegenlib import (
    P2,
    PICK,
    SCENARIOS,
    cli,
    load_trace,
    max_push,
    object_error_to,
    run_json,
    safe_stop_problems,
    scenario_file,
)

from machine import load_scenario

pytestmark = pytest.mark.slow  # the whole matrix of scenarios by mappings (docs/testing.md)

GOOD = ["nominal", "dx_minus10", "dx_minus5", "dx_plus5", "dx_plus10"]
GOOD += ["noisy", "heavy_2kg", "heavy_2kg_dx_plus10"]  # a squeeze holds these (docs/machine.md §2)
MAPPINGS = ["sequential", "single", "multi"]
FAULTS = sorted(
    p.stem
    for p in SCENARIOS.glob("*.json")
    if (json.loads(p.read_text()).get("expect") or {}).get("event") == "error"
)


# The faults run here, through `dualflow run` by every mapping: one scenario of each
# fault kind. tests/test_codegen_c_runs.py judges every fault scenario by every mapping
# in C and shows each Python trace equal to the C one, bit for bit.
THREADED_FAULTS = {
    "no_object",
    "sensor_dead_moving",
    "sensor_stuck_carrying",
    "actuator_dead_carrying",
    "actuator_saturated_moving",
    "object_missing_carrying",
    "slippery",
}
assert not THREADED_FAULTS - set(FAULTS), THREADED_FAULTS - set(FAULTS)
FAULTS = sorted(THREADED_FAULTS)


@pytest.fixture(scope="module")
def runs(
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[tuple[str, str], tuple[dict[str, Any], dict[str, np.ndarray]]]:
    """Every (scenario, mapping) the tests look at, run once."""
    tmp = tmp_path_factory.mktemp("runs")
    out: dict[tuple[str, str], tuple[dict[str, Any], dict[str, np.ndarray]]] = {}
    todo = [(s, m) for s in GOOD for m in MAPPINGS] + [("no_object", m) for m in MAPPINGS]
    todo += [(f, m) for f in FAULTS if f != "no_object" for m in MAPPINGS]
    files = {name: scenario_file(name, tmp) for name, _m in todo}

    def one(job: tuple[str, str]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        name, mapping = job
        trace = tmp / f"{name}-{mapping}.npz"
        outcome = run_json(
            str(PICK), "--mapping", mapping, "--scenario", str(files[name]), "--trace", str(trace)
        )
        return outcome, load_trace(trace)

    with ThreadPoolExecutor(max_workers=2) as pool:
        for job, result in zip(todo, pool.map(one, todo), strict=True):
            out[job] = result
    return out


@pytest.mark.parametrize("mapping", MAPPINGS)
@pytest.mark.parametrize("scenario", GOOD)
def test_pick_and_place_places_the_object_at_p2(runs: Any, scenario: str, mapping: str) -> None:
    outcome, tr = runs[(scenario, mapping)]
    assert outcome["event"] == "done", outcome["error"]
    assert outcome["error"] is None
    # from the physics in the trace
    assert object_error_to(tr, P2) <= 0.001
    assert max_push(tr) <= 0.001
    assert tr["fingers.pos"][-1] >= 0.05  # open (the object is 30 mm wide)
    assert tr["object.gripped"][-1] == 0.0
    assert tr["collision"].max() == 0.0
    # and the outcome says the same
    assert (
        abs(outcome["object"]["x"] - P2[0]) <= 0.001
        and abs(outcome["object"]["y"] - P2[1]) <= 0.001
    )
    assert outcome["max_push"] <= 0.001
    assert outcome["actuators"] == [0.0, 0.0, 0.0]
    for key in ("ticks", "fingers", "wall_s", "sim_s"):
        assert key in outcome


@pytest.mark.parametrize("scenario", [*GOOD, "no_object"])
def test_every_mapping_gives_the_same_trace_element_for_element(runs: Any, scenario: str) -> None:
    _o, base = runs[(scenario, "sequential")]
    for mapping in MAPPINGS[1:]:
        _o2, other = runs[(scenario, mapping)]
        assert sorted(other) == sorted(base)
        for name in base:
            if name == "meta":
                continue
            assert np.array_equal(base[name], other[name], equal_nan=True), (mapping, name)


def test_multi_runs_its_tasks_on_separate_os_threads(runs: Any) -> None:
    outcome, _tr = runs[("nominal", "multi")]
    ids = outcome["native_thread_ids"]
    assert len(ids) == 4  # the fingers', x and y servo loops each on a processor, the rest on 0
    assert len(set(ids.values())) == len(ids)


@pytest.mark.parametrize("mapping", MAPPINGS)
def test_no_object_ends_with_error_raised_by_the_grasps_missed(runs: Any, mapping: str) -> None:
    outcome, tr = runs[("no_object", mapping)]
    assert outcome["event"] == "error"
    err = outcome["error"]
    assert err["code"] == "missed" and err["element"] == "PickAndPlace/Grasp"
    assert err["via"].endswith(".missed")
    assert outcome["actuators"] == [0.0, 0.0, 0.0]
    for axis in ("x", "y", "fingers"):
        assert tr[f"{axis}.u"][-1] == 0.0
    # the servos finished outward: every thread ended, none left running
    assert all(tr[n][-1] != 1 for n in tr if n.startswith("thread:"))


@pytest.mark.parametrize("scenario", [f for f in FAULTS if f != "no_object"])
def test_every_fault_ends_with_error_its_code_and_element_and_every_actuator_at_zero(
    runs: Any, scenario: str
) -> None:
    expect = json.loads((SCENARIOS / f"{scenario}.json").read_text())["expect"]
    outcome, tr = runs[(scenario, "sequential")]
    assert outcome["event"] == "error"
    err = outcome["error"]
    assert err["code"] == expect["code"]
    assert expect["element"] in err["element"].split("/")
    assert isinstance(err["tick"], int) and err["tick"] >= 0
    assert outcome["actuators"] == [0.0, 0.0, 0.0]
    for axis in ("x", "y", "fingers"):
        assert tr[f"{axis}.u"][-1] == 0.0


@pytest.mark.parametrize("mapping", MAPPINGS)
@pytest.mark.parametrize("scenario", FAULTS)
def test_every_fault_stops_the_machine_from_the_error_tick_for_the_hold(
    runs: Any, scenario: str, mapping: str
) -> None:
    """docs/runtime.md, "The safe stop", judged from the Python trace of every mapping (a
    fault of each kind, shipped and in the middle of moves): every command exactly 0 from the
    error's tick to the end, the run held for the scenario's hold, the faulted axis
    coasting less than 0.2 mm, no command growing while its sensor is faulted; the
    mappings' traces identical."""
    sc = load_scenario(SCENARIOS / f"{scenario}.json")
    outcome, tr = runs[(scenario, mapping)]
    assert not safe_stop_problems(sc, outcome, tr)
    if mapping != "sequential":
        _o, base = runs[(scenario, "sequential")]
        assert sorted(tr) == sorted(base)
        for name in base:
            if name != "meta":
                assert np.array_equal(base[name], tr[name], equal_nan=True), (mapping, name)


def test_the_trace_has_device_fields_by_path_threads_and_events(runs: Any) -> None:
    _o, tr = runs[("nominal", "sequential")]
    n = len(tr["t"])
    for name in (
        "x.pos",
        "object.x",
        "touch.left",
        "PickAndPlace/xAxis.pos",
        "PickAndPlace/xAxis/act.u",
        "PickAndPlace/xAxis/sensor.x",
        "thread:PickAndPlace/xAxis/loop",
    ):
        assert len(tr[name]) == n, name
    meta = json.loads(str(tr["meta"]))
    names = meta["events"]
    taken = {names[s] for s in tr["events.site"]}
    assert {"PickAndPlace:a20.grasped", "PickAndPlace:a32.done"} <= taken


def test_run_json_last_line_on_a_broken_program(tmp_path: Path) -> None:
    data = json.loads(PICK.read_text())
    data["body"]["controlflow"]["connections"] = []
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    res = cli("run", str(bad), "--scenario", str(SCENARIOS / "nominal.json"), "--json")
    assert res.returncode == 1
    last = json.loads(res.stdout.strip().splitlines()[-1])
    assert last["event"] == "error" and last["error"]["code"] == "check"
