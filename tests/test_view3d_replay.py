"""The 3D view against real runs: the real app, real child processes, a real viser server
(on an ephemeral port). Live following, replay at chosen instants (through the scene
handles and headlessly over viser's websocket protocol, direct and through the
same-origin proxy), interference of the end_stop scenario judged from the trace's
physics, the HTML export."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import zstandard
from serverlib import TestClient, settings

from machine import load_scenario
from server.app import create_app
from server.settings import DEFAULT_EXAMPLES
from server.view3d.poses import CARRIAGE, FINGER_L, FINGER_R, OBJECT, STATE_CHANNELS, TABLE
from server.view3d.service import View3D

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "examples" / "scenarios"
TERMINAL = {"done", "error", "failed", "cancelled"}


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    tmp = tmp_path_factory.mktemp("view3d")
    app = create_app(settings(tmp, examples_dir=DEFAULT_EXAMPLES, view3d_port=0))
    with TestClient(app) as c:
        info = c.get("/api/view3d").json()  # starts viser: the runs below are followed live
        assert info["port"] > 0 and info["url"] == "/viser/", info
        yield c
    assert not app.state.view3d.started  # stopped with the app


def _view(api: TestClient) -> View3D:
    view: View3D = api.app.state.view3d  # type: ignore[attr-defined]
    return view


def _run(api: TestClient, scenario: str, language: str = "python") -> dict[str, Any]:
    lines: list[dict[str, Any]] = []
    jobs = api.app.state.jobs  # type: ignore[attr-defined]
    r = api.post(
        "/api/runs",
        json={
            "program": "PickAndPlace",
            "language": language,
            "mapping": "single",
            "scenario": scenario,
        },
    )
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]

    def listen(job: Any, event: str, data: dict[str, Any]) -> None:
        if job.id == run_id and event == "progress":
            lines.append(data)

    jobs.add_listener(listen)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        body = api.get(f"/api/runs/{run_id}").json()
        if body["state"] in TERMINAL:
            break
        time.sleep(0.02)
    jobs._listeners.remove(listen)
    assert body["state"] in ("done", "error") and body["trace"], body
    r = api.get(f"/api/runs/{run_id}/trace")
    assert r.status_code == 200
    path = Path(jobs.get(run_id).trace)
    with np.load(path, allow_pickle=False) as data:
        trace = {n: np.asarray(data[n]) for n in data.files if data[n].ndim == 1}
    return {"id": run_id, "body": body, "trace": trace, "lines": lines}


@pytest.fixture(scope="module")
def nominal(api: TestClient) -> dict[str, Any]:
    return _run(api, "nominal")


@pytest.fixture(scope="module")
def end_stop(api: TestClient) -> dict[str, Any]:
    return _run(api, "end_stop")


def _positions(view: View3D) -> dict[str, tuple[float, ...]]:
    assert view.scene is not None
    h = view.scene.handles
    return {
        n: tuple(float(v) for v in h[n].position) for n in (CARRIAGE, TABLE, FINGER_L, FINGER_R)
    }


def _same(a: float, b: float) -> bool:
    """Equal to viser's resolution: a pose setter ignores a value np.allclose to the
    current one (1e-8 m + 1e-5 relative), docs/view3d.md."""
    return bool(np.isclose(a, b))


def _assert_scene_is_trace(positions: dict[str, Any], obj: Any, tr: dict[str, Any], k: int) -> None:
    thickness = load_scenario(SCENARIOS / "nominal.json").machine.finger_thickness
    assert _same(positions[CARRIAGE][0], tr["x.pos"][k]), (positions, k)
    assert positions[CARRIAGE][1:] == (0.0, 0.0)
    assert _same(positions[TABLE][1], tr["y.pos"][k]) and positions[TABLE][0] == 0.0
    opening = positions[FINGER_R][0] - positions[FINGER_L][0] - thickness
    assert _same(opening, tr["fingers.pos"][k]), (opening, tr["fingers.pos"][k])
    assert positions[FINGER_L][0] == -positions[FINGER_R][0]
    assert _same(obj[0], tr["object.x"][k]) and _same(obj[1], tr["object.y"][k])


# ---------------------------------------------------------------------------- live


def test_progress_lines_carry_the_machine_state(api: TestClient, nominal: dict[str, Any]) -> None:
    lines, tr = nominal["lines"], nominal["trace"]
    assert lines, "no progress line reached the listeners"
    for line in lines:
        assert set(line["state"]) == set(STATE_CHANNELS), line
        k = line["k"]
        assert 0 <= k <= len(tr["t"]), line
        if k == len(tr["t"]):
            continue  # the machine after its last step: not a trace row
        assert math.isclose(line["t"], tr["t"][k], abs_tol=1e-9)
        # read while the loop runs: within a few ticks of the trace at k
        assert abs(line["state"]["x.pos"] - tr["x.pos"][k]) < 2e-3
        assert abs(line["state"]["y.pos"] - tr["y.pos"][k]) < 2e-3
    # the SSE progress event keeps its shape
    job = api.app.state.jobs.get(nominal["id"])  # type: ignore[attr-defined]
    shapes = {tuple(sorted(e.data)) for e in job.events if e.event == "progress"}
    assert shapes == {("duration", "id", "progress", "sim_t")}, shapes


def test_the_scene_followed_the_run_and_ends_on_its_last_tick(
    api: TestClient, nominal: dict[str, Any]
) -> None:
    view = _view(api)
    assert view.frames >= 1 and view.offered >= view.frames
    tr = nominal["trace"]
    last = len(tr["t"]) - 1
    deadline = time.monotonic() + 10
    while view.status()["tick"] != last and time.monotonic() < deadline:
        time.sleep(0.02)
    assert view.status() == {
        "mode": "replay",
        "run": nominal["id"],
        "tick": last,
        "t": tr["t"][last],
    }
    assert view.scene is not None
    obj = view.scene.handles[OBJECT].position
    _assert_scene_is_trace(_positions(view), obj, tr, last)


def test_a_c_run_reports_its_state_exactly_and_agrees_with_python(
    api: TestClient, end_stop: dict[str, Any]
) -> None:
    c = _run(api, "end_stop", language="c")
    assert c["body"]["outcome"]["error"]["code"] == "end_stop"
    assert c["lines"], "no progress line from the C run"
    for line in c["lines"]:
        k = line["k"]
        for ch in STATE_CHANNELS:
            want = c["trace"][ch][k]
            got = line["state"][ch]
            assert (got is None and math.isnan(want)) or got == want, (ch, k, got, want)
    py = api.get(f"/api/runs/{end_stop['id']}/interference").json()["intervals"]
    assert api.get(f"/api/runs/{c['id']}/interference").json()["intervals"] == py


# ---------------------------------------------------------------------------- replay


def _decode(raw: bytes) -> list[dict[str, Any]]:
    n = int.from_bytes(raw[:8], "little")
    size = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + size], max_output_size=n)
    messages: list[dict[str, Any]] = msgspec.msgpack.decode(inner)["messages"]
    return messages


CAMERA = msgspec.msgpack.encode(
    {
        "type": "ViewerCameraMessage",
        "wxyz": [1.0, 0.0, 0.0, 0.0],
        "position": [0.2, -0.4, 0.4],
        "fov": 1.0,
        "near": 0.01,
        "far": 100.0,
        "image_height": 480,
        "image_width": 640,
        "look_at": [0.2, 0.15, 0.0],
        "up_direction": [0.0, 0.0, 1.0],
    }
)


def _scene_over_websocket(recv: Any) -> dict[str, dict[str, Any]]:
    """The latest position and visibility per node, from frames until the replay of the
    backlog is done."""
    nodes: dict[str, dict[str, Any]] = {}
    for _ in range(200):
        raw = recv()
        if raw is None:
            break
        done = False
        for m in _decode(raw):
            if m["type"] == "SetPositionMessage":
                nodes.setdefault(m["name"], {})["position"] = tuple(m["position"])
            elif m["type"] == "SetSceneNodeVisibilityMessage":
                nodes.setdefault(m["name"], {})["visible"] = m["visible"]
            elif m["type"] == "ReplayDoneMessage":
                done = True
        if done:
            break
    return nodes


def test_replay_at_three_instants_matches_the_trace(
    api: TestClient, nominal: dict[str, Any]
) -> None:
    from websockets.sync.client import connect

    view, tr = _view(api), nominal["trace"]
    t = tr["t"]
    grip = int(np.flatnonzero(tr["object.gripped"] > 0)[0])
    instants = [1.0, float(t[grip]) + 0.3004, float(t[grip] + t[-1]) / 2]  # one off-tick
    loads = view.traces.loads
    for at in instants:
        r = api.post("/api/view3d/show", json={"run": nominal["id"], "t": at})
        assert r.status_code == 200, r.text
        body = r.json()
        k = int(np.searchsorted(t, at, side="right")) - 1  # the last tick at or before
        assert body["tick"] == k and body["t"] == t[k] and body["mode"] == "replay"
        assert body["state"]["x.pos"] == tr["x.pos"][k]
        assert view.scene is not None
        _assert_scene_is_trace(_positions(view), view.scene.handles[OBJECT].position, tr, k)
    assert view.traces.loads <= loads + 1  # the trace is read once
    # what a client is sent: directly over viser's websocket (with the proxy's secret,
    # which viser requires: docs/security.md) ...
    with connect(
        f"ws://127.0.0.1:{view.port}",
        subprotocols=["viser-v1.1.1"],  # type: ignore[list-item]
        open_timeout=10,
        additional_headers={"X-Dualflow-Proxy": view.secret},
    ) as ws:
        ws.send(CAMERA)
        nodes = _scene_over_websocket(lambda: ws.recv(timeout=5))
        deadline = time.monotonic() + 5
        while not view.start().get_clients() and time.monotonic() < deadline:
            time.sleep(0.02)
        clients = len(view.start().get_clients())
    assert clients == 1  # registered by its camera message
    pos = {n: nodes[n]["position"] for n in (CARRIAGE, TABLE, FINGER_L, FINGER_R)}
    _assert_scene_is_trace(pos, nodes[OBJECT]["position"], tr, k)
    assert nodes[OBJECT].get("visible", True) is True
    # ... and through the same-origin proxy
    with api.websocket_connect("/viser", subprotocols=["viser-v1.1.1"]) as ws2:
        assert ws2.accepted_subprotocol == "viser-v1.1.1"
        ws2.send_bytes(CAMERA)
        proxied = _scene_over_websocket(ws2.receive_bytes)
    assert proxied[CARRIAGE]["position"] == nodes[CARRIAGE]["position"]
    assert proxied[OBJECT]["position"] == nodes[OBJECT]["position"]


def test_the_proxy_refuses_another_subprotocol(api: TestClient) -> None:
    from starlette.websockets import WebSocketDisconnect

    with (
        pytest.raises(WebSocketDisconnect) as exc,
        api.websocket_connect("/viser", subprotocols=["viser-v0.0.1"]) as ws,
    ):
        ws.receive_bytes()
    assert exc.value.code == 1002


def test_replay_past_the_end_shows_the_last_tick(api: TestClient, nominal: dict[str, Any]) -> None:
    r = api.post("/api/view3d/show", json={"run": nominal["id"], "t": 1e6})
    assert r.status_code == 200 and r.json()["tick"] == len(nominal["trace"]["t"]) - 1


# ---------------------------------------------------------------------------- interference


def test_end_stop_hit_starts_when_x_reaches_its_stop(
    api: TestClient, end_stop: dict[str, Any]
) -> None:
    tr = end_stop["trace"]
    high = load_scenario(SCENARIOS / "end_stop.json").machine.axes[0].stop_high
    first = int(np.flatnonzero(tr["x.pos"] >= high)[0])  # the physics: x on its stop
    assert tr["x.pos"][first - 1] < high
    r = api.get(f"/api/runs/{end_stop['id']}/interference")
    assert r.status_code == 200, r.text
    body = r.json()
    hits = [iv for iv in body["intervals"] if iv["kind"] == "end_stop" and iv["subject"] == "x"]
    assert hits, body
    assert hits[0]["t_start"] == tr["t"][first] and hits[0]["tick_start"] == first
    assert hits[0]["side"] == "high"
    # shown in the scene while active: the x high stop zone turns red
    r = api.post("/api/view3d/show", json={"run": end_stop["id"], "t": hits[0]["t_start"]})
    body = r.json()
    assert any(iv["kind"] == "end_stop" for iv in body["active"]), body
    view = _view(api)
    assert view.scene is not None
    assert tuple(view.scene.handles["/m/stops/x_high"].color) == (220, 30, 30)
    assert tuple(view.scene.handles["/m/stops/x_low"].color) != (220, 30, 30)
    before = api.post(
        "/api/view3d/show", json={"run": end_stop["id"], "t": float(tr["t"][first - 1])}
    ).json()
    assert not before["active"]
    assert tuple(view.scene.handles["/m/stops/x_high"].color) != (220, 30, 30)


def test_nominal_run_has_no_interference(api: TestClient, nominal: dict[str, Any]) -> None:
    body = api.get(f"/api/runs/{nominal['id']}/interference").json()
    assert body["ticks"] == len(nominal["trace"]["t"])
    assert body["intervals"] == [], body  # PickAndPlace pushes by 0 mm (docs/machine.md §9)


# ---------------------------------------------------------------------------- export


def test_replay_html_is_a_quick_self_contained_download(
    api: TestClient, nominal: dict[str, Any]
) -> None:
    t0 = time.monotonic()
    r = api.get(f"/api/runs/{nominal['id']}/replay.html")
    took = time.monotonic() - t0
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/html")
    assert r.headers["content-disposition"].startswith("attachment;")
    html = r.text
    assert "window.__VISER_EMBED_DATA__=" in html and len(html) > 100_000
    assert took < 15, took
    view = _view(api)
    # the app's own scene was not recorded into it: still the last replayed state
    assert view.status()["mode"] == "replay"
    json.dumps(view.status())
