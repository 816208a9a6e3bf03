"""The 3D view's pure parts (server/view3d): geometry, poses, interference; and its 4xx.
No viser server is started here except through the API refusals that need none."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from serverlib import TestClient, error_of, settings

from machine import load_scenario, scenario_from_json
from server.app import create_app
from server.settings import DEFAULT_EXAMPLES
from server.view3d import geometry_from_scenario, interference, targets_from_document
from server.view3d.interference import runs
from server.view3d.poses import (
    CARRIAGE,
    CONTACT,
    FINGER_L,
    FINGER_R,
    OBJECT,
    RED,
    STOP_IDLE,
    STOPS,
    TABLE,
    TOUCH,
    MachineState,
    frame,
)

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "examples" / "scenarios"


def _state(**ch: float) -> MachineState:
    base = {"x.pos": 0.1, "y.pos": 0.05, "fingers.pos": 0.02, "object.present": 1.0}
    base.update({"object.x": 0.1, "object.y": 0.2})
    base.update({k.replace("_", "."): v for k, v in ch.items()})
    return MachineState.from_channels(base)


# ---------------------------------------------------------------------------- geometry


def test_geometry_comes_from_the_scenario_and_the_program() -> None:
    sc = scenario_from_json(
        {
            "name": "g",
            "machine": {
                "axes": {"x": {"stop_high": 0.33, "initial": 0.12}, "fingers": {"stop_high": 0.07}},
                "finger_thickness": 0.012,
                "finger_depth": 0.009,
            },
            "object": {"x": 0.11, "y": 0.21, "width": 0.025, "depth": 0.02},
        }
    )
    doc = json.loads((ROOT / "examples" / "pick_and_place.json").read_text(encoding="utf-8"))
    targets = targets_from_document(doc)
    assert targets["P2"] == (0.3, 0.05) and targets["P1"] == (0.1, 0.2)
    g = geometry_from_scenario(sc, targets)
    assert (g.x.low, g.x.high, g.x.initial) == (0.0, 0.33, 0.12)
    assert g.fingers.high == 0.07 and g.y.high == 0.30
    assert (g.finger_thickness, g.finger_depth) == (0.012, 0.009)
    assert g.object is not None and (g.object.width, g.object.depth) == (0.025, 0.02)
    assert g.p1 == (0.11, 0.21)  # where the object starts, not the program's P1
    assert g.p2 == (0.3, 0.05)
    none = geometry_from_scenario(load_scenario(SCENARIOS / "no_object.json"), targets)
    assert none.object is None and none.p1 == (0.1, 0.2)  # then the program's P1


def test_targets_ignore_goals_that_are_not_constant_points() -> None:
    doc = {
        "body": {
            "dataflow": {
                "nodes": [
                    {"id": "k1", "kind": "constant", "value": [0.06]},
                    {"id": "k2", "kind": "constant", "value": [0.3, "x"]},
                    {"id": "i1", "kind": "instance", "name": "OpenF", "function": "std.Move"},
                    {"id": "i2", "kind": "instance", "name": "MoveQ", "function": "std.Move"},
                ],
                "connections": [
                    {"source": {"node": "k1"}, "sinks": [{"node": "i1", "path": ["goal"]}]},
                    {"source": {"node": "k2"}, "sinks": [{"node": "i2", "path": ["goal"]}]},
                ],
            }
        }
    }
    assert targets_from_document(doc) == {}
    assert targets_from_document({}) == {}


# ---------------------------------------------------------------------------- poses


def test_frame_puts_carriage_table_fingers_and_object_where_the_state_says() -> None:
    g = geometry_from_scenario(load_scenario(SCENARIOS / "nominal.json"))
    f = frame(g, _state(x_pos=0.2, y_pos=0.15, fingers_pos=0.04, object_x=0.21, object_y=0.14))
    assert f.positions[CARRIAGE] == (0.2, 0.0, 0.0)
    assert f.positions[TABLE] == (0.0, 0.15, 0.0)
    left, right = f.positions[FINGER_L], f.positions[FINGER_R]
    # the inner faces are the opening apart, symmetric about the wrist, along x
    assert math.isclose((right[0] - left[0]) - g.finger_thickness, 0.04, abs_tol=1e-15)
    assert left[0] == -right[0] and left[1] == right[1] == 0.0
    assert f.positions[OBJECT][:2] == (0.21, 0.14) and f.visible[OBJECT]
    gone = frame(g, _state(object_x=math.nan, object_y=math.nan))
    assert gone.visible[OBJECT] is False and OBJECT not in gone.positions
    absent = frame(g, _state(object_present=0.0))
    assert absent.visible[OBJECT] is False


def test_frame_colours_touch_contact_collision_and_pressed_stops() -> None:
    g = geometry_from_scenario(load_scenario(SCENARIOS / "end_stop.json"))
    calm = frame(g, _state())
    assert all(calm.colors[n] == STOP_IDLE for n in STOPS.values())
    assert calm.colors[FINGER_L] != RED
    assert frame(g, _state(touch_left=1.0)).colors[FINGER_L] == TOUCH
    assert frame(g, _state(contact_right=1.0)).colors[FINGER_R] == CONTACT
    gripped = frame(g, _state(contact_right=1.0, object_gripped=1.0))
    assert gripped.colors[FINGER_R] != CONTACT  # squeezing a gripped object is normal
    hit = frame(g, _state(collision=1.0))
    assert hit.colors[FINGER_L] == hit.colors[FINGER_R] == RED
    high = frame(g, _state(x_pos=g.x.high, stop_x=1.0))
    assert high.colors[STOPS[("x", "high")]] == RED
    assert high.colors[STOPS[("x", "low")]] == STOP_IDLE
    low = frame(g, _state(y_pos=g.y.low, stop_y=1.0))
    assert low.colors[STOPS[("y", "low")]] == RED
    assert low.colors[STOPS[("y", "high")]] == STOP_IDLE


# ---------------------------------------------------------------------------- interference


def test_runs_are_maximal_and_inclusive() -> None:
    assert runs(np.array([0, 1, 1, 0, 1], dtype=bool)) == [(1, 2), (4, 4)]
    assert runs(np.array([1, 1], dtype=bool)) == [(0, 1)]
    assert runs(np.zeros(0, dtype=bool)) == []


def test_interference_intervals_from_synthetic_arrays() -> None:
    n = 10
    t = np.arange(n) * 0.001
    z = np.zeros(n)
    ox = np.full(n, 0.1)
    ox[3:8] = [0.1005, 0.101, 0.101, 0.101, 0.101]  # pushed at ticks 3, 4 (not gripped)
    ox[8:] = [0.102, 0.103]  # moved while gripped from tick 7: not a push
    gripped = z.copy()
    gripped[7:] = 1.0
    contact_l = z.copy()
    contact_l[2:5] = 1.0
    contact_l[8] = 1.0  # while gripped: not reported
    stop_x = z.copy()
    stop_x[5:7] = 1.0
    xpos = np.full(n, 0.2)
    xpos[5:7] = 0.25
    collision = z.copy()
    collision[6:] = 1.0  # latched
    arrays = {
        "t": t,
        "x.pos": xpos,
        "object.x": ox,
        "object.y": np.full(n, 0.2),
        "object.gripped": gripped,
        "contact.left": contact_l,
        "stop.x": stop_x,
        "collision": collision,
    }
    got = interference(arrays, stops={"x": (0.0, 0.25)})
    rows = {(iv.kind, iv.subject, iv.tick_start, iv.tick_end, iv.side) for iv in got}
    assert rows == {
        ("finger_contact", "finger_l", 2, 4, None),
        ("object_pushed", "object", 3, 4, None),
        ("end_stop", "x", 5, 6, "high"),
        ("collision", "fingers", 6, 9, None),
    }
    push = next(iv for iv in got if iv.kind == "object_pushed")
    assert (push.t_start, push.t_end) == (t[3], t[4])
    # a fault's jump is not a push
    assert not [iv for iv in interference(arrays, fault_ticks=[3, 4]) if iv.kind == "object_pushed"]


# ---------------------------------------------------------------------------- 4xx


@pytest.fixture
def api(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES, view3d_port=0))
    with TestClient(app) as c:
        yield c


def test_unknown_runs_and_bad_requests_are_structured_4xx(api: TestClient) -> None:
    for method, url, body in (
        ("post", "/api/view3d/show", {"run": "nope", "t": 1.0}),
        ("get", "/api/runs/nope/interference", None),
        ("get", "/api/runs/nope/replay.html", None),
    ):
        r = api.request(method.upper(), url, json=body)
        assert r.status_code == 404, (url, r.text)
        err = error_of(r)
        assert err["code"] == "not_found" and err["rule"] == "run", err
    for body in (
        {"run": "x", "t": -1},
        {"run": "x", "t": "soon"},
        {"run": "x"},
        {"run": "x", "t": 1, "extra": 1},
    ):
        r = api.post("/api/view3d/show", json=body)
        assert r.status_code == 422, (body, r.text)
        assert error_of(r)["code"] == "invalid_request"
    r = api.post("/api/view3d/show", content=b'{"run": "x", "t": NaN}')
    assert r.status_code in (400, 422), r.text
    error_of(r)
    assert api.get("/api/runs/nope/replay.html", params={"fps": 0}).status_code == 422


def test_a_run_without_a_trace_is_409_no_trace(api: TestClient) -> None:
    r = api.post("/api/runs", json={"program": "PickAndPlace", "scenario": "nominal"})
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    assert api.delete(f"/api/runs/{run_id}").status_code == 200  # cancelled: no trace
    for method, url, body in (
        ("POST", "/api/view3d/show", {"run": run_id, "t": 0.5}),
        ("GET", f"/api/runs/{run_id}/interference", None),
        ("GET", f"/api/runs/{run_id}/replay.html", None),
    ):
        r = api.request(method, url, json=body)
        assert r.status_code == 409, (url, r.text)
        err = error_of(r)
        assert err["code"] == "no_trace" and err["rule"] == "state", err
    assert not api.app.state.view3d.started  # refusals never start the viser server


def test_dualflow_serve_starts_the_3d_view_with_the_app(tmp_path: Path) -> None:
    """`dualflow serve` starts its viser server at start-up (not on first use): the port
    it logs answers with viser's client page before anything asked for the view."""
    import re

    import httpx
    from serverlib import ServerProcess

    server = ServerProcess(tmp_path / "v.db")
    try:
        deadline = time.monotonic() + 20
        found = None
        while found is None and time.monotonic() < deadline:
            found = re.search(
                r"3D view \(viser\) on (http://127\.0\.0\.1:\d+)", server.log.read_text()
            )
            time.sleep(0.05)
        assert found, server.log.read_text()
        page = httpx.get(found.group(1) + "/", timeout=10)
        assert page.status_code == 200 and "<!doctype html" in page.text[:200].lower()
        info = httpx.get(f"{server.url}/api/view3d", timeout=10).json()
        assert found.group(1).endswith(f":{info['port']}")
    finally:
        server.stop()
