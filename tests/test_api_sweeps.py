"""Sweeps over HTTP (docs/sweeps.md "API"): a sweep over an attribute (Grasp.squeeze) of a
stored PickAndPlace, watched over SSE, its rows and map; a sweep cancelled with DELETE
leaves none of its processes behind; bad sweeps are 4xx naming the field."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from serverlib import error_of, settings

from server.app import create_app
from server.settings import DEFAULT_EXAMPLES


@pytest.fixture(scope="module")
def api(tmp_path_factory: pytest.TempPathFactory) -> Any:
    tmp = tmp_path_factory.mktemp("sweeps")
    app = create_app(settings(tmp, examples_dir=DEFAULT_EXAMPLES, max_sweep_runs=2000))
    with TestClient(app) as c:
        yield c


def sweep(axes: list[dict[str, Any]], **kw: Any) -> dict[str, Any]:
    return {
        "name": kw.pop("name", "api"),
        "program": {"id": "PickAndPlace"},
        "scenario": kw.pop("scenario", "heavy_weak_squeeze"),
        "language": "c",
        "mapping": "single",
        "axes": axes,
        **kw,
    }


def wait(api: Any, sid: str, timeout: float = 300) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while True:
        s = api.get(f"/api/sweeps/{sid}").json()
        if s["state"] != "running":
            return dict(s)
        assert time.monotonic() < deadline
        time.sleep(0.2)


def test_attribute_sweep_with_progress_rows_and_map(c_toolchain: None, api: Any) -> None:
    # the 2 kg object squeezed with 3 N slips out during the carry (the pads hold
    # 2 x 0.8 x 3 = 4.8 N, less than the 5.9 N it needs, docs/machine.md); 10 N holds it
    body = sweep([{"path": "attributes.Grasp.squeeze", "values": [3.0, 10.0]}])
    r = api.post("/api/sweeps", json=body)
    assert r.status_code == 202, r.text
    sid = r.json()["id"]
    assert r.json()["runs"] == 2
    events = []
    with api.stream("GET", f"/api/sweeps/{sid}/events") as s:
        for line in s.iter_lines():
            if line.startswith("event:"):
                events.append(line.split(":", 1)[1].strip())
                if events[-1] == "end":
                    break
    assert events[0] == "state" and events[-1] == "end"
    done = wait(api, sid)
    assert done["state"] == "done" and done["done"] == 2
    assert done["meta"]["program"]["revision"].startswith("PickAndPlace@")
    assert len(done["meta"]["programs"]) == 2  # one program per attribute value
    rows = api.get(f"/api/sweeps/{sid}/results").json()["rows"]
    by = {row["axis:attributes.Grasp.squeeze"]: row for row in rows}
    assert (by[3.0]["event"], by[3.0]["error_code"], by[3.0]["error_element"]) == (
        "error",
        "lost",
        "PickAndPlace/MoveP2",
    )
    assert by[3.0]["slip_ticks"] > 0  # it slipped before it was lost
    assert by[10.0]["event"] == "done" and by[10.0]["slip_ticks"] < by[3.0]["slip_ticks"]
    assert by[10.0]["max_grip_force"] == pytest.approx(10.0)
    one = api.get(f"/api/sweeps/{sid}/runs/{by[3.0]['index']}/scenario").json()
    assert one["attributes"]["Grasp.squeeze"] == "3.0" and one["object"]["mass"] == 2.0
    assert api.get(f"/api/sweeps/{sid}/runs/2/scenario").status_code == 404
    svg = api.get(f"/api/sweeps/{sid}/map.svg")
    assert svg.status_code == 200 and "<svg" in svg.text
    assert api.get(f"/api/sweeps/{sid}/map.png").content[:4] == b"\x89PNG"


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def test_delete_cancels_and_leaves_no_process(c_toolchain: None, api: Any) -> None:
    body = sweep(
        [
            {
                "path": "object.x",
                "offset": True,
                "linspace": {"start": -0.01, "stop": 0.01, "num": 40},
            },
            {
                "path": "object.y",
                "offset": True,
                "linspace": {"start": -0.01, "stop": 0.01, "num": 40},
            },
        ],
        scenario="nominal",
    )
    r = api.post("/api/sweeps", json=body)
    assert r.status_code == 202, r.text
    sid = r.json()["id"]
    second = api.post("/api/sweeps", json=body)
    assert second.status_code == 429 and error_of(second)["code"] == "sweep_running"
    job = api.app.state.sweeps.get(sid)
    deadline = time.monotonic() + 120
    while not (job.engine and job.engine.pids and job.done > 0):
        assert time.monotonic() < deadline and job.state == "running", job.snapshot()
        time.sleep(0.1)
    pids = list(job.engine.pids)
    assert all(_alive(p) for p in pids)
    out = api.delete(f"/api/sweeps/{sid}").json()
    assert out["state"] == "cancelled" and 0 < out["done"] < 1600
    assert not any(_alive(p) for p in pids)
    assert wait(api, sid)["state"] == "cancelled"


@pytest.mark.parametrize(
    ("change", "status", "element"),
    [
        ({"program": {"file": "x.json"}}, 422, "program.file"),
        ({"program": {"id": "NoSuchProgram"}}, 404, None),
        ({"axes": [{"path": "object.z", "values": [0.1]}]}, 422, "axes.0.path"),
        ({"scenario": "no_such_scenario"}, 422, "scenario"),
        ({"scenario": {"duration": 1e9}}, 422, None),
        (
            {
                "axes": [{"path": "object.x", "linspace": {"start": 0, "stop": 0.2, "num": 1000}}]
                * 1
                + [{"path": "object.y", "linspace": {"start": 0, "stop": 0.2, "num": 3}}]
            },
            422,
            "axes",
        ),
        ({"axes": [{"path": "object.x", "values": []}]}, 422, None),
        ({"mapping": "bogus"}, 422, None),
        # schema-valid, refused by the rules the schema cannot say: invalid_sweep
        ({"axes": [{"path": "object.x"}]}, 422, "axes.0"),
        ({"program": {}}, 422, "program"),
        (
            {"axes": [{"path": "seed", "distribution": {"kind": "uniform", "low": 2, "high": 1}}]},
            422,
            "axes.0.distribution",
        ),
    ],
)
def test_bad_sweeps_are_refused_naming_the_field(
    api: Any, change: dict[str, Any], status: int, element: str | None
) -> None:
    body = {**sweep([{"path": "object.x", "values": [0.1]}], scenario="nominal"), **change}
    r = api.post("/api/sweeps", json=body)
    assert r.status_code == status, r.text
    err = error_of(r)
    if element is not None:
        assert err["element"] == element, err
    assert "Traceback" not in json.dumps(err) and os.sep + "tmp" not in err["message"]
