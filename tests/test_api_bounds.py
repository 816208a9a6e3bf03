"""Bounded work per request and no 500 on any input (issue #14 items 1, 3, 7, 8): every
probe of the issue answered with a 4xx naming the field and rule, job directories removed
on every failure, a hostile-document corpus through every operation of the OpenAPI, the
CPU pool's refusal, the run queue's place taken before any compile, process groups killed
on cancel. Real app, real child processes, real gcc (docs/api.md "Bounds"). The tests whose input is
stored (control characters in a comment, hostile values in valid requests, the values per
body) run on both databases (tests/conftest.py's `both_databases`): PostgreSQL's text
holds no NUL, for one."""

from __future__ import annotations

import io
import json
import os
import re
import tempfile
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from needs import need_cc
from serverlib import TestClient, error_of, make_valid_program, settings

from server.app import create_app
from server.jobs import JobLimits, JobManager
from server.settings import DEFAULT_EXAMPLES, Settings

JSON = {"content-type": "application/json"}


@pytest.fixture
def job_tmp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The temporary directory the jobs are made in, this test's own."""
    where = tmp_path / "tmp"
    where.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(where))
    return where


@pytest.fixture
def api(tmp_path: Path, job_tmp: Path) -> Iterator[TestClient]:
    app = create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES))  # seeds PickAndPlace
    with TestClient(app) as c:
        yield c


def _jobs_left(job_tmp: Path) -> list[str]:
    return sorted(p.name for p in job_tmp.glob("dualflow-job-*"))


def _refused(r: Any, status: int, code: str, rule: str | None = None) -> dict[str, Any]:
    assert r.status_code == status, r.text
    err = error_of(r)
    assert err["code"] == code, err
    if rule is not None:
        assert err["rule"] == rule, err
    return err


def _latest(api: TestClient, name: str = "PickAndPlace") -> int:
    return int(api.get(f"/api/programs/{name}").json()["revision"])


# --------------------------------------------------------------------------------------
# The probes of the issue


@pytest.mark.parametrize("mapping", ["multi:10000000", "multi:999999999", "multi:65", "multi:0"])
def test_processors_are_bounded_on_every_route(
    api: TestClient, job_tmp: Path, mapping: str
) -> None:
    started = time.monotonic()
    r = api.post("/api/programs/PickAndPlace/generate", json={"mapping": mapping})
    err = _refused(r, 422, "invalid_mapping", "max_processors")
    assert err["element"] == "mapping" and "64" in err["message"]
    r = api.get("/api/programs/PickAndPlace/generate.zip", params={"mapping": mapping})
    _refused(r, 422, "invalid_mapping", "max_processors")
    body = {"program": "PickAndPlace", "mapping": mapping, "scenario": "nominal"}
    _refused(api.post("/api/runs", json=body), 422, "invalid_mapping", "max_processors")
    assert time.monotonic() - started < 5  # refused before any work, not after it
    assert _jobs_left(job_tmp) == []


def test_the_largest_allowed_mapping_generates(api: TestClient) -> None:
    r = api.post("/api/programs/PickAndPlace/generate", json={"mapping": "multi:64"})
    assert r.status_code == 200, r.text
    assert len(r.json()["processors"]) <= 64


def test_max_processors_is_a_setting(tmp_path: Path) -> None:
    app = create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES, max_processors=2))
    with TestClient(app) as c:
        r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": "multi:3"})
        assert "from 1 to 2" in _refused(r, 422, "invalid_mapping", "max_processors")["message"]
        r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": "multi:2"})
        assert r.status_code == 200, r.text


def test_mapping_files_only_from_the_mappings_dir(tmp_path: Path, job_tmp: Path) -> None:
    # the working directory's files are never opened (it holds pyproject.toml)
    with TestClient(create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES))) as c:
        for name in ("pyproject.toml", "../pyproject", "/etc/passwd", "a/b"):
            r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": name})
            _refused(r, 422, "invalid_request")
        r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": "pyproject"})
        err = _refused(r, 404, "unknown_mapping", "mappings_dir")
        assert "Expecting value" not in err["message"]
    mappings = tmp_path / "mappings"
    mappings.mkdir()
    (mappings / "two.json").write_text(
        json.dumps({"processors": 2, "tasks": [{"name": "all", "threads": ["*"]}]})
    )
    (mappings / "huge.json").write_text(json.dumps({"processors": 10_000_000, "tasks": []}))
    (mappings / "broken.json").write_text("{")
    app = create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES, mappings_dir=str(mappings)))
    with TestClient(app) as c:
        for name in ("two", "two.json"):
            r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": name})
            assert r.status_code == 200, r.text
            assert len(r.json()["processors"]) == 2
        r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": "huge"})
        _refused(r, 422, "invalid_mapping", "max_processors")
        r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": "broken"})
        _refused(r, 422, "invalid_mapping", "mapping_file")
        r = c.post("/api/programs/PickAndPlace/generate", json={"mapping": "missing"})
        _refused(r, 404, "unknown_mapping")
    assert _jobs_left(job_tmp) == []


def test_mappings_dir_from_the_environment() -> None:
    s = Settings.from_env({"DUALFLOW_MAPPINGS": "/srv/mappings", "DUALFLOW_MAX_PROCESSORS": "8"})
    assert s.mappings_dir == "/srv/mappings" and s.max_processors == 8
    assert Settings.from_env({"DUALFLOW_MAPPINGS": ""}).mappings_dir is None


@pytest.mark.parametrize("duration", [1e308, 3601.0, 0.0, -1.0])
def test_run_durations_are_finite_and_bounded(
    api: TestClient, job_tmp: Path, duration: float
) -> None:
    body = {"program": "PickAndPlace", "scenario": {"name": "x", "duration": duration}}
    err = _refused(api.post("/api/runs", json=body), 422, "invalid_scenario")
    assert err["element"].startswith("scenario")
    assert _jobs_left(job_tmp) == []


@pytest.mark.parametrize("text", ["NaN", "Infinity", "-Infinity", "1e400", "-1e999"])
def test_non_finite_numbers_are_refused_naming_the_field(api: TestClient, text: str) -> None:
    rev = _latest(api)
    ops = '[{"op": "set_box", "view": "df1", "element": "n1", "box": {"x": @, "y": 0}}]'
    raw = f'{{"base_revision": {rev}, "operations": {ops.replace("@", text)}}}'
    r = api.post("/api/programs/PickAndPlace/operations", content=raw, headers=JSON)
    err = _refused(r, 422, "invalid_value", "finite_number")
    assert err["element"] == "body/operations/0/box/x"
    ops = '[{"op": "add_constant", "view": "df1", "type": "real", "value": @}]'
    raw = f'{{"base_revision": {rev}, "operations": {ops.replace("@", text)}}}'
    r = api.post("/api/programs/PickAndPlace/operations", content=raw, headers=JSON)
    assert _refused(r, 422, "invalid_value", "finite_number")["element"] == (
        "body/operations/0/value"
    )
    body = '{"program": "PickAndPlace", "scenario": {"name": "x", "duration": @}}'
    body = body.replace("@", text)
    r = api.post("/api/runs", content=body, headers=JSON)
    assert _refused(r, 422, "invalid_value")["element"] == "body/scenario/duration"
    assert _latest(api) == rev  # nothing stored (before: stored as null)


def _nested(depth: int) -> Any:
    value: Any = 1.0
    for _ in range(depth):
        value = [value]
    return value


@pytest.mark.parametrize("op", ["add_constant", "update_constant"])
def test_deeply_nested_constant_values_are_refused(api: TestClient, job_tmp: Path, op: str) -> None:
    rev = _latest(api)
    item = {"op": op, "view": "df1", "type": "real", "value": _nested(400)}
    if op == "update_constant":
        item["node"] = "n1"
    r = api.post(
        "/api/programs/PickAndPlace/operations",
        json={"base_revision": rev, "operations": [item]},
    )
    err = _refused(r, 422, "invalid_value", "max_json_depth")
    assert err["element"].startswith("body/operations/0/value/0/0")
    assert _latest(api) == rev
    assert _jobs_left(job_tmp) == []


def test_text_must_be_unicode(both_databases: str, api: TestClient) -> None:
    rev = _latest(api)
    for text in ("\\ud800", "a\\udfffb", "\\ud800\\ud800"):
        raw = f'{{"base_revision": {rev}, "operations": [], "comment": "{text}"}}'
        r = api.post("/api/programs/PickAndPlace/operations", content=raw, headers=JSON)
        err = _refused(r, 422, "invalid_value", "text")
        assert err["element"] == "body/comment" and "surrogate" in err["message"], err
    raw = '{"base_revision": 1, "document": {"\\ud800": 1}}'
    r = api.put("/api/programs/PickAndPlace", content=raw, headers=JSON)
    assert _refused(r, 422, "invalid_value", "text")["element"] == "body/document"
    # control characters are text (JSON escapes them): stored and answered as they came
    ops = [{"op": "batch", "ops": []}]
    comment = "a\x00b\x07\x1b\t\n\u2028\U0001f600"
    body = {"base_revision": rev, "operations": ops, "comment": comment}
    r = api.post("/api/programs/PickAndPlace/operations", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["info"]["comment"] == comment
    revisions = api.get("/api/programs/PickAndPlace/revisions").json()
    assert revisions[-1]["comment"] == comment


def test_values_per_body_are_bounded(tmp_path: Path, both_databases: str) -> None:
    with TestClient(create_app(settings(tmp_path, max_json_values=1000))) as c:
        make_valid_program(c)
        ops = [{"op": "add_constant", "view": "df1", "type": "real", "value": [0] * 2000}]
        r = c.post("/api/programs/P/operations", json={"base_revision": 3, "operations": ops})
        _refused(r, 422, "invalid_value", "max_json_values")


def test_runs_events_of_an_unknown_run_are_404(api: TestClient) -> None:
    r = api.get("/api/runs/nope/events")
    _refused(r, 404, "not_found", "run")
    assert not r.headers["content-type"].startswith("text/event-stream")


@pytest.mark.parametrize(
    ("path", "allow"),
    [
        ("/api/programs", "GET, HEAD, POST"),
        ("/api/programs/PickAndPlace", "GET, HEAD, PUT"),
        ("/api/libraries", "GET, HEAD, POST"),
        ("/api/libraries/std", "GET, HEAD, PUT"),
        ("/api/runs/r1", "DELETE, GET, HEAD"),
        ("/api/programs/PickAndPlace/operations", "POST"),
    ],
)
def test_405_and_options_list_every_method_of_the_path(
    api: TestClient, path: str, allow: str
) -> None:
    for method in ("OPTIONS", "PATCH", "TRACE"):
        r = api.request(method, path)
        assert r.status_code == 405, (method, r.text)
        assert r.headers["allow"] == allow, (method, r.headers)


def test_a_get_on_a_path_without_get_is_405_not_the_editors_404(api: TestClient) -> None:
    # A GET that no API route takes falls through to the editor's mount at `/`; on a
    # documented path it is still the API's 405 with the path's methods (ST204).
    r = api.get("/api/runs")
    _refused(r, 405, "method_not_allowed")
    assert r.headers["allow"] == "POST"
    assert api.get("/api/nothing").status_code == 404


def test_the_openapi_requires_every_discriminator(api: TestClient) -> None:
    schemas = api.get("/openapi.json").json()["components"]["schemas"]
    with_op = {k: v for k, v in schemas.items() if "op" in v.get("properties", {})}
    assert len(with_op) >= 40
    assert [k for k, v in with_op.items() if "op" not in v.get("required", [])] == []
    r = api.post(
        "/api/programs/PickAndPlace/operations",
        json={"base_revision": _latest(api), "operations": [{"view": "df1"}]},
    )
    _refused(r, 422, "invalid_request")


_BOUNDS = {
    "string": {"maxLength", "enum", "const", "format"},
    "array": {"maxItems"},
    "number": {"maximum", "exclusiveMaximum", "enum", "const"},
    "integer": {"maximum", "exclusiveMaximum", "enum", "const"},
}


def _unbounded(spec: dict[str, Any]) -> list[str]:
    """Every string, array, number and map a request can carry (bodies and parameters,
    through every $ref) that its schema leaves without an upper bound. A bound said on a
    union applies to its members (a header `str | None` with maxLength)."""
    comps = spec["components"]["schemas"]
    seen: set[str] = set()
    out: list[str] = []

    def walk(node: Any, where: str, inherited: set[str]) -> None:
        if isinstance(node, list):
            for i, item in enumerate(node):
                walk(item, f"{where}[{i}]", inherited)
            return
        if not isinstance(node, dict):
            return
        if "$ref" in node:
            name = node["$ref"].rsplit("/", 1)[-1]
            if name not in seen:
                seen.add(name)
                walk(comps[name], name, set())
            return
        keys = set(node) | inherited
        kind = node.get("type")
        if kind in _BOUNDS and not _BOUNDS[kind] & keys:
            out.append(f"{where}: {kind}")
        extra = node.get("additionalProperties")
        if kind == "object" and isinstance(extra, dict) and extra and "maxProperties" not in keys:
            out.append(f"{where}: map")
        for key, value in node.items():
            if key == "properties":
                for name, sub in value.items():
                    walk(sub, f"{where}.{name}", set())
            elif key in ("anyOf", "oneOf", "allOf"):
                walk(value, f"{where}/{key}", set(node) - {"type", key})
            elif isinstance(value, dict | list) and key not in ("default", "examples"):
                walk(value, f"{where}/{key}", set())

    for path, item in spec["paths"].items():
        for method, op in item.items():
            if not isinstance(op, dict):
                continue
            for p in op.get("parameters", []):
                walk(p.get("schema", {}), f"{method.upper()} {path} {p['name']}", set())
            for body in op.get("requestBody", {}).get("content", {}).values():
                walk(body.get("schema", {}), f"{method.upper()} {path} body", set())
    return out


def test_every_size_and_count_a_request_carries_has_a_bound_in_the_schema(
    api: TestClient,
) -> None:
    spec = api.get("/openapi.json").json()
    assert _unbounded(spec) == []
    # the walk sees what it must: a field without its bound is found
    spec["components"]["schemas"]["Box"]["properties"]["x"].pop("maximum")
    assert _unbounded(spec) == ["Box.x: number"]


@pytest.mark.parametrize(
    ("operation", "element"),
    [
        ({"op": "add_function", "name": "F", "doc": "d" * 10_001}, "doc"),
        ({"op": "add_function", "name": "F", "events": [f"e{i}" for i in range(1_001)]}, "events"),
        ({"op": "set_box", "view": "df1", "element": "n1", "box": {"x": 1e10, "y": 0}}, "x"),
        ({"op": "batch", "label": "l" * 201, "ops": []}, "label"),
    ],
)
def test_a_value_beyond_its_bound_is_refused_naming_the_field(
    api: TestClient, operation: dict[str, Any], element: str
) -> None:
    r = api.post(
        "/api/programs/PickAndPlace/operations",
        json={"base_revision": _latest(api), "operations": [operation]},
    )
    err = _refused(r, 422, "invalid_request")
    assert element in json.dumps(err), err


# --------------------------------------------------------------------------------------
# Runs: the queue, cancelling


def _long_run(api: TestClient, language: str = "python") -> str:
    # Fingers that close at 1 µm/s: the grasp never ends, so the run lasts until it is
    # cancelled (without an object a normal grasp misses at 7 s and the run ends by itself).
    scenario = {
        "name": "long",
        "duration": 3000.0,
        "object": None,
        "attributes": {"Grasp.v_close": "0.000001"},
    }
    body = {"program": "PickAndPlace", "language": language, "scenario": scenario}
    r = api.post("/api/runs", json=body)
    assert r.status_code == 202, r.text
    return str(r.json()["id"])


def _wait_state(api: TestClient, run_id: str, states: set[str]) -> dict[str, Any]:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        body: dict[str, Any] = api.get(f"/api/runs/{run_id}").json()
        if body["state"] in states:
            return body
        time.sleep(0.01)
    raise AssertionError(f"{run_id} never reached {states}")


def test_a_full_queue_refuses_before_any_compile(api: TestClient, job_tmp: Path) -> None:
    app: Any = api.app
    app.state.jobs.shutdown()
    app.state.jobs = JobManager(JobLimits(concurrency=1, max_queued=1))
    try:
        first, second = _long_run(api), _long_run(api)
        assert len(_jobs_left(job_tmp)) == 2
        started = time.monotonic()
        for _ in range(10):
            body = {"program": "PickAndPlace", "scenario": "nominal"}
            _refused(api.post("/api/runs", json=body), 429, "too_many_runs", "queue")
        assert time.monotonic() - started < 3  # ten refusals, no check or generation
        assert len(_jobs_left(job_tmp)) == 2  # no job directory made for them
        # a refused request took nothing: once one ends, the next is accepted
        r = api.delete(f"/api/runs/{second}")
        assert r.json()["state"] == "cancelled"
        third = _long_run(api)
        for run_id in (first, third):
            assert api.delete(f"/api/runs/{run_id}").json()["state"] == "cancelled"
    finally:
        app.state.jobs.shutdown()


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("language", ["python", "c"])
def test_cancel_answers_cancelled_and_kills_the_process_group(
    api: TestClient, language: str
) -> None:
    if language == "c":
        need_cc()
    run_id = _long_run(api, language)
    running = _wait_state(api, run_id, {"running"})
    pid = int(running["pid"])
    if language == "c":
        time.sleep(0.3)  # inside the build: the wrapper runs gcc, gcc runs cc1
    r = api.delete(f"/api/runs/{run_id}")
    assert r.status_code == 200
    assert r.json()["state"] == "cancelled", r.json()
    deadline = time.monotonic() + 2
    while _group_alive(pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not _group_alive(pid), "a process of the run outlived its cancel"


# --------------------------------------------------------------------------------------
# The CPU pool


def test_cpu_heavy_requests_beyond_the_pool_are_refused_and_reads_go_on(
    tmp_path: Path,
) -> None:
    app = create_app(settings(tmp_path, examples_dir=DEFAULT_EXAMPLES, cpu_workers=1, cpu_queue=1))
    with TestClient(app) as c:
        pool = app.state.cpu_pool
        pool.admit()  # one running …
        pool.acquire()
        pool.admit()  # … and one waiting: the pool is full
        try:
            for method, path, body in (
                ("POST", "/api/programs/PickAndPlace/generate", {}),
                ("GET", "/api/programs/PickAndPlace/generate.zip", None),
                ("GET", "/api/programs/PickAndPlace/check", None),
                ("GET", "/api/programs/PickAndPlace/drawing.svg", None),
                ("GET", "/api/programs/PickAndPlace/drawing.pdf", None),
                ("POST", "/api/runs", {"program": "PickAndPlace", "scenario": "nominal"}),
            ):
                r = c.request(method, path, json=body)
                _refused(r, 503, "server_busy", "cpu_queue")
            assert c.get("/api/programs").status_code == 200
            assert c.get("/api/programs/PickAndPlace").status_code == 200
        finally:
            pool.release(acquired=True)
            pool.release(acquired=False)
        assert pool.admitted == 0
        assert c.get("/api/programs/PickAndPlace/check").status_code == 200
        assert pool.admitted == 0


# --------------------------------------------------------------------------------------
# The hostile corpus through every operation


def _hostile_texts() -> dict[str, bytes]:
    deep = "[" * 100_000 + "]" * 100_000
    texts = {
        "deep_array": deep,
        "deep_object": '{"a":' * 20_000 + "1" + "}" * 20_000,
        "deep_in_document": '{"document": ' + '{"a":' * 500 + "1" + "}" * 500 + "}",
        "huge_array": "[" + ",".join(["0"] * 300_000) + "]",
        "nan": '{"base_revision": NaN, "x": NaN}',
        "infinity": '{"base_revision": 1, "document": {"x": Infinity}}',
        "overflow": '{"revision": 1e400, "duration": -1e400}',
        "long_int": '{"base_revision": ' + "9" * 5000 + "}",
        "surrogate": '{"name": "\\ud800", "program": "\\udfff"}',
        "surrogate_key": '{"\\ud800": 1}',
        "control": '{"name": "a\\u0000b", "comment": "\\u0007"}',
        "raw_control": '{"name": "a\x01b"}',
        "document_nan": '{"document": {"format": "dualflow", "format_version": NaN}}',
        "scenario_overflow": '{"program": "PickAndPlace", "scenario": {"name": "x",'
        ' "duration": 1e308, "tick": 1e-308}}',
        "truncated": '{"base_revision": 1, "operations": [',
        "empty": "",
        "null": "null",
        "string": '"x"',
    }
    out = {name: text.encode("utf-8") for name, text in texts.items()}
    out["not_utf8"] = b'{"name": "\xff\xfe", "program": "\xc3"}'
    return out


HOSTILE_PATH_VALUES = ["%ED%A0%80", "%00", "%FF", "a" * 5000, "..%2F..%2Fetc", "NaN"]


def _operations(api: TestClient) -> list[tuple[str, str, bool]]:
    """(method, path, whether it takes a request body) of every documented operation."""
    paths = api.get("/openapi.json").json()["paths"]
    return [
        (method.upper(), path, "requestBody" in op)
        for path, item in paths.items()
        for method, op in item.items()
        if method in ("get", "post", "put", "delete")
    ]


def _fill(path: str, value: str) -> str:
    return re.sub(r"\{[^}]+\}", value, path)


@pytest.mark.slow  # the corpus through ~40 operations (docs/testing.md)
def test_hostile_documents_through_every_endpoint(api: TestClient, job_tmp: Path) -> None:
    operations = _operations(api)
    assert len(operations) >= 30
    texts = _hostile_texts()
    seen: dict[int, int] = {}
    for method, template, takes_body in operations:
        if template.endswith("/events"):
            continue  # endless streams: their refusals are tested in test_api_events.py
        path = _fill(template, "PickAndPlace" if "programs" in template else "std")
        if method in ("POST", "PUT"):
            for name, data in texts.items():
                r = api.request(method, path, content=data, headers=JSON)
                seen[r.status_code] = seen.get(r.status_code, 0) + 1
                assert r.status_code < 500, (method, path, name, r.text[:300])
                if takes_body:  # a route without a body (a logout) may ignore one
                    assert r.status_code >= 400 or name in ("empty", "null"), (path, name)
                if r.status_code >= 400:
                    error_of(r)
        for value in HOSTILE_PATH_VALUES:
            r = api.request(method, _fill(template, value), params={"revision": value})
            assert r.status_code < 500, (method, template, value, r.text[:300])
        r = api.request(method, path, params={"mapping": "multi:10000000", "revision": "1e400"})
        assert r.status_code < 500, (method, template, r.text[:300])
    assert seen.get(422, 0) > 100, seen
    assert _jobs_left(job_tmp) == []
    assert api.get("/api/health").status_code == 200


@pytest.mark.slow
def test_hostile_values_inside_valid_requests(
    tmp_path: Path, both_databases: str, job_tmp: Path
) -> None:
    cpu = not both_databases.startswith("postgresql")  # what reads no storage: on one
    with TestClient(create_app(settings(tmp_path))) as c:
        make_valid_program(c)
        rev = 3
        values: list[Any] = [
            _nested(60),  # deep but allowed: refused or stored, never a 500
            [0.0] * 100_000,
            "x" * 1_000_000,
            {"k" * 1000: [1] * 1000},
            2**200,
            -(2**63),
        ]
        for value in values:
            ops = [{"op": "add_constant", "view": "df1", "type": "real", "value": value}]
            r = c.post("/api/programs/P/operations", json={"base_revision": rev, "operations": ops})
            assert r.status_code < 500, r.text[:300]
            if r.status_code == 200:
                rev = r.json()["revision"]
                assert c.get("/api/programs/P").json()["revision"] == rev
                if cpu:
                    assert c.get("/api/programs/P/check").status_code == 200
                    assert c.get("/api/programs/P/drawing.svg").status_code < 500
                    assert c.post("/api/programs/P/generate", json={}).status_code < 500
        many = [{"op": "batch", "ops": []}] * 10_001
        r = c.post("/api/programs/P/operations", json={"base_revision": rev, "operations": many})
        _refused(r, 422, "invalid_request")
    assert _jobs_left(job_tmp) == []


def _without_timings(answer: dict[str, Any]) -> dict[str, Any]:
    return {**answer, "passes": [p["pass"] for p in answer["passes"]]}


def test_generation_in_child_processes_answers_as_in_process(tmp_path: Path) -> None:
    # server/genpool.py: `dualflow serve` generates in child processes that open the
    # database themselves; every answer (and every refusal, in its order) is the same.
    gen = "/api/programs/PickAndPlace/generate"
    with (
        TestClient(create_app(settings(tmp_path / "here", examples_dir=DEFAULT_EXAMPLES))) as here,
        TestClient(
            create_app(
                settings(tmp_path / "pool", examples_dir=DEFAULT_EXAMPLES, generate_processes=1)
            )
        ) as pool,
    ):
        assert here.app.state.generate_pool is None and pool.app.state.generate_pool is not None
        for c in (here, pool):
            make_valid_program(c, "Fine")
            assert c.post("/api/programs", json={"name": "Empty"}).status_code == 201
        body = {"language": "python", "mapping": "multi:2"}
        a, b = here.post(gen, json=body), pool.post(gen, json=body)
        assert a.status_code == b.status_code == 200
        assert _without_timings(a.json()) == _without_timings(b.json())
        zips = [c.get("/api/programs/Fine/generate.zip") for c in (here, pool)]
        assert zips[0].status_code == zips[1].status_code == 200
        assert zips[0].headers["content-disposition"] == zips[1].headers["content-disposition"]
        listed = [
            {i.filename: z.read(i) for i in z.infolist()}
            for z in (zipfile.ZipFile(io.BytesIO(r.content)) for r in zips)
        ]
        assert listed[0] == listed[1] and listed[0]
        refusals: list[tuple[str, dict[str, Any]]] = [
            ("/api/programs/Nope/generate", {"language": "cobol"}),  # 404 before the language
            (gen, {"revision": 999}),
            (gen, {"language": "cobol", "mapping": "nofile"}),  # the mapping first
            (gen, {"language": "cobol"}),
            ("/api/programs/Empty/generate", {}),  # fails its check
        ]
        for url, req in refusals:
            r1, r2 = here.post(url, json=req), pool.post(url, json=req)
            assert r1.status_code == r2.status_code and r1.status_code in (404, 422), r1.text
            assert error_of(r1) == error_of(r2), (url, req)
        ok = pool.post("/api/programs/Fine/generate", json={})
        assert ok.status_code == 200 and ok.json()["revision"] >= 2
