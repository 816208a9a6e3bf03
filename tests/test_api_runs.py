"""Generation and runs over HTTP: the real app, real child processes (server/jobs.py). A
run and the refusals read the program and record the run's owner in the database: those
two tests run on both databases (one PostgreSQL app for the module, `api_db`)."""

from __future__ import annotations

import io
import json
import os
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from serverlib import TestClient, error_of, settings

import blocks
from codegen import generate
from server.app import create_app
from server.jobs import JobLimits, JobManager
from server.settings import DEFAULT_EXAMPLES


@pytest.fixture
def api(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES))  # seeds PickAndPlace
    with TestClient(app) as c:
        yield c


@pytest.fixture(scope="module")
def pg_api(pg_cluster: Any, tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    url = pg_cluster.new_database()
    where = tmp_path_factory.mktemp("pg")
    app = create_app(settings(where, database=url, examples_dir=DEFAULT_EXAMPLES))
    with TestClient(app) as c:
        yield c
    pg_cluster.drop_database(url)


@pytest.fixture(params=["sqlite", "postgresql"])
def api_db(request: pytest.FixtureRequest) -> TestClient:
    """`api` on SQLite, then the module's app on PostgreSQL."""
    api: TestClient = request.getfixturevalue("api" if request.param == "sqlite" else "pg_api")
    return api


def _sse(lines: Iterator[str]) -> Iterator[dict[str, Any]]:
    ev: dict[str, Any] = {}
    for line in lines:
        if not line:
            if ev:
                yield ev
            ev = {}
            continue
        key, _, value = line.partition(":")
        ev[key] = value.strip()


def _wait(api: TestClient, run_id: str, states: set[str], timeout: float = 30.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = api.get(f"/api/runs/{run_id}").json()
        if body["state"] in states:
            return body
        time.sleep(0.01)
    raise AssertionError(f"run {run_id} never reached {states}: {body}")


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_generate_files_and_zip(api: TestClient) -> None:
    r = api.post(
        "/api/programs/PickAndPlace/generate", json={"language": "python", "mapping": "single"}
    )
    assert r.status_code == 200, r.text
    body = r.json()
    paths = {f["path"] for f in body["files"]}
    assert {"README.md", "program.py"} <= paths
    assert body["tasks"] and body["processors"]
    r = api.get(
        "/api/programs/PickAndPlace/generate.zip",
        params={"language": "python", "mapping": "multi:2"},
    )
    assert r.status_code == 200
    assert r.headers["content-type"] == "application/zip"
    with zipfile.ZipFile(io.BytesIO(r.content)) as zf:
        names = zf.namelist()
        readme = next(n for n in names if n.endswith("/README.md"))
        assert readme.count("/") == 1
        assert "dualflow_rt.runner" in zf.read(readme).decode()
        assert any(n.endswith("/program.py") for n in names)


def test_bad_inputs_are_structured(api_db: TestClient) -> None:
    api = api_db
    cases: list[tuple[str, dict[str, Any], int, str]] = [
        ("/api/programs/Nope/generate", {}, 404, "not_found"),
        ("/api/programs/PickAndPlace/generate", {"language": "cobol"}, 422, "unknown_language"),
        ("/api/programs/PickAndPlace/generate", {"mapping": "weird"}, 404, "unknown_mapping"),
        ("/api/programs/PickAndPlace/generate", {"mapping": "multi:99"}, 422, "invalid_mapping"),
        ("/api/runs", {"program": "Nope", "scenario": "nominal"}, 404, "not_found"),
        ("/api/runs", {"program": "PickAndPlace", "scenario": "nope"}, 404, "unknown_scenario"),
        (
            "/api/runs",
            {"program": "PickAndPlace", "scenario": {"name": "x", "duration": -1}},
            422,
            "invalid_scenario",
        ),
    ]
    for url, body, status, code in cases:
        r = api.post(url, json=body)
        assert r.status_code == status, (url, body, r.text)
        assert error_of(r)["code"] == code, (url, body, r.text)
    assert api.post("/api/programs", json={"name": "Empty"}).status_code == 201
    r = api.post("/api/runs", json={"program": "Empty", "scenario": "nominal"})
    assert r.status_code == 422, r.text
    err = error_of(r)
    assert err["code"] == "check_failed" and err["details"], err
    assert api.get("/api/runs/nope").status_code == 404


def test_scenarios_listed(api: TestClient) -> None:
    names = {s["name"] for s in api.get("/api/scenarios").json()}
    assert {"nominal", "no_object", "dx_plus5"} <= names


def test_nominal_run_streams_progress_then_outcome(api_db: TestClient) -> None:
    api = api_db
    r = api.post(
        "/api/runs",
        json={
            "program": "PickAndPlace",
            "language": "python",
            "mapping": "sequential",
            "scenario": "nominal",
        },
    )
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    with api.stream("GET", f"/api/runs/{run_id}/events") as stream:
        assert stream.headers["content-type"].startswith("text/event-stream")
        events = list(_sse(stream.iter_lines()))
    kinds = [e["event"] for e in events]
    assert kinds[0] == "state" and kinds[-1] == "outcome", kinds
    assert "progress" in kinds and kinds.index("progress") < kinds.index("outcome")
    ids = [int(e["id"]) for e in events]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    final = json.loads(events[-1]["data"])
    assert final["state"] == "done" and final["outcome"]["event"] == "done"
    body = api.get(f"/api/runs/{run_id}").json()
    assert body["state"] == "done" and body["progress"] == 1.0
    assert _gone(body["pid"])
    # trace: the .npz, and a JSON subset
    r = api.get(f"/api/runs/{run_id}/trace")
    assert r.status_code == 200
    with np.load(io.BytesIO(r.content)) as npz:
        assert "x.pos" in npz.files
        n = npz["x.pos"].shape[0]
    r = api.get(
        f"/api/runs/{run_id}/trace",
        params={"format": "json", "channels": "t,x.pos", "every": 100},
    )
    sub = r.json()
    assert set(sub["channels"]) == {"t", "x.pos"}
    assert len(sub["channels"]["x.pos"]) == (n + 99) // 100
    obj = final["outcome"]["object"]
    assert abs(obj["x"] - 0.30) < 1e-3 and abs(obj["y"] - 0.05) < 1e-3  # P2
    r = api.get(f"/api/runs/{run_id}/trace", params={"format": "json", "channels": "nope"})
    assert error_of(r)["code"] == "unknown_channel"


def test_cancel_kills_the_child(api: TestClient) -> None:
    # Fingers that close at 1 µm/s: the grasp never ends, so the run lasts until it is
    # cancelled (without an object a normal grasp misses at 7 s and the run ends by itself).
    long_run = {
        "name": "long",
        "duration": 3000.0,
        "object": None,
        "attributes": {"Grasp.v_close": "0.000001"},
    }
    r = api.post("/api/runs", json={"program": "PickAndPlace", "scenario": long_run})
    assert r.status_code == 202, r.text
    run_id = r.json()["id"]
    running = _wait(api, run_id, {"running"})
    pid = running["pid"]
    assert pid and not _gone(pid)
    r = api.delete(f"/api/runs/{run_id}")
    assert r.status_code == 200
    assert r.json()["state"] == "cancelled"  # the state after cancelling
    body = _wait(api, run_id, {"cancelled", "done", "error", "failed"}, timeout=10)
    assert body["state"] == "cancelled", body
    deadline = time.monotonic() + 5
    while not _gone(pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert _gone(pid)
    assert api.get(f"/api/runs/{run_id}/trace").status_code == 409
    with api.stream("GET", f"/api/runs/{run_id}/events") as stream:
        events = list(_sse(stream.iter_lines()))
    assert events[-1]["event"] == "outcome"
    assert json.loads(events[-1]["data"])["state"] == "cancelled"


def test_wall_time_limit_kills_the_child(tmp_path: Path) -> None:
    root = Path(DEFAULT_EXAMPLES)
    work = tmp_path / "job"
    generate(blocks.load(root / "pick_and_place.json"), work / "program")
    jobs = JobManager(JobLimits(wall_s=0.3))
    try:
        job = jobs.submit(
            work, "program/program.py", root / "scenarios" / "nominal.json", 20.0, 20000, {}
        )
        deadline = time.monotonic() + 20
        while job.state not in ("done", "error", "failed", "cancelled"):
            assert time.monotonic() < deadline
            time.sleep(0.01)
        assert job.state == "failed" and job.failure is not None
        assert job.failure["code"] == "timeout"
        assert job.pid is not None and _gone(job.pid)
    finally:
        jobs.shutdown()
