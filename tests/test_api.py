"""The REST API in process (TestClient), each test on its own SQLite file."""

from __future__ import annotations

import importlib.util
import json
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from serverlib import (
    TestClient,
    client,
    error_of,
    get_answers,
    make_valid_program,
    running_server,
    settings,
)

import blocks
from blocks import new_program, parse_operations
from server.app import create_app
from server.cli import main as dualflow_main
from server.cli_serve import main as cli_main
from server.settings import Settings
from server.storage import SqliteStorage

OPS_URL = "/api/programs/P/operations"
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def api(tmp_path: Path, both_databases: str) -> Iterator[Any]:
    """The app on each database: every test of this fixture runs on SQLite and PostgreSQL
    (docs/testing.md, "Both databases")."""
    with client(tmp_path) as c:
        yield c


def _box(x: float) -> list[dict[str, Any]]:
    return [{"op": "set_box", "view": "cf2", "element": "s3", "box": {"x": x, "y": 0.0}}]


def _codes(result: dict[str, Any]) -> list[str]:
    return [d["code"] for d in result["diagnostics"]]


# --------------------------------------------------------------------------------------
# Programs


def test_create_an_empty_program_answers_with_its_diagnostics(api: Any) -> None:
    r = api.post("/api/programs", json={"name": "P", "author": "ann"})
    assert r.status_code == 201
    body = r.json()
    assert (body["name"], body["kind"], body["revision"]) == ("P", "program", 1)
    assert body["info"]["change"] == "create" and body["info"]["author"] == "ann"
    assert body["document"]["kind"] == "program"
    assert "F017" in _codes(body)  # an unfinished program is a normal answer


def test_create_from_a_document_and_list(api: Any) -> None:
    doc = make_valid_program(api)["document"]
    doc["name"] = "Q"
    r = api.post("/api/programs", json={"document": doc})
    assert r.status_code == 201, r.text
    assert r.json()["info"]["change"] == "import"
    assert r.json()["document"] == doc
    listed = api.get("/api/programs").json()
    assert [(p["name"], p["latest_revision"], p["source"]) for p in listed] == [
        ("P", 3, "stored"),
        ("Q", 1, "stored"),
    ]


def test_create_refusals(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    err = error_of(r := api.post("/api/programs", json={"name": "P"}))
    assert r.status_code == 409 and err["code"] == "already_exists"
    assert err["current_revision"] == 1
    err = error_of(r := api.post("/api/programs", json={"name": "not a name"}))
    assert r.status_code == 422 and err["code"] == "invalid_request"
    assert err["element"] == "body/name"
    err = error_of(r := api.post("/api/programs", json={}))
    assert r.status_code == 422
    lib = {"kind": "library", "name": "L"}
    err = error_of(r := api.post("/api/programs", json={"document": lib}))
    assert (r.status_code, err["code"], err["rule"]) == (422, "invalid_document", "kind_mismatch")
    prog = {"kind": "program", "name": "A"}
    r = api.post("/api/programs", json={"name": "B", "document": prog})
    assert r.status_code == 422 and error_of(r)["code"] == "invalid_request"
    err = error_of(r := api.post("/api/programs", json={"document": {**prog, "name": "A b"}}))
    assert (r.status_code, err["rule"], err["element"]) == (422, "name_pattern", "name")


def test_an_invalid_document_names_the_location(api: Any) -> None:
    doc = {
        "kind": "program",
        "name": "P",
        "body": {"dataflow": {"id": "df", "nodes": [{"kind": "variable", "id": "v"}]}},
    }
    r = api.post("/api/programs", json={"document": doc})
    err = error_of(r)
    assert (r.status_code, err["code"]) == (422, "invalid_document")
    assert err["element"] == "body/dataflow/nodes/0/variable/type"
    locations = [d["location"] for d in err["details"]]
    assert "body/controlflow" in locations
    assert api.get("/api/programs").json() == []


def test_read_latest_and_any_revision(api: Any) -> None:
    make_valid_program(api)
    latest = api.get("/api/programs/P").json()
    assert (latest["revision"], latest["latest_revision"], latest["source"]) == (3, 3, "stored")
    first = api.get("/api/programs/P", params={"revision": 1}).json()
    assert (first["revision"], first["latest_revision"]) == (1, 3)
    assert first["operations"] is None
    assert first["document"]["body"]["controlflow"]["connections"] == []
    second = api.get("/api/programs/P", params={"revision": 2}).json()
    assert second["operations"] == [
        {
            "op": "add_flow_node",
            "view": "cf2",
            "node": {"kind": "terminal", "event": "done"},
            "scope": None,
        }
    ]
    revisions = api.get("/api/programs/P/revisions").json()
    assert [(r["revision"], r["change"], r["operation_count"]) for r in revisions] == [
        (1, "create", 0),
        (2, "operations", 1),
        (3, "operations", 1),
    ]


def test_unknown_programs_and_revisions_are_404(api: Any) -> None:
    make_valid_program(api)
    for url in (
        "/api/programs/Nope",
        "/api/programs/Nope/revisions",
        "/api/programs/Nope/check",
        "/api/programs/Nope/export",
        "/api/programs/P?revision=99",
        "/api/programs/P/check?revision=99",
        "/api/programs/P/export?revision=99",
        "/api/libraries/Nope",
        "/api/nowhere",
    ):
        r = api.get(url)
        assert r.status_code == 404, url
        assert error_of(r)["code"] == "not_found"
    r = api.post("/api/programs/Nope/operations", json={"base_revision": 1, "operations": _box(1)})
    assert r.status_code == 404 and error_of(r)["element"] == "Nope"
    r = api.post("/api/programs/P/revisions/99/restore", json={"base_revision": 3})
    assert r.status_code == 404


# --------------------------------------------------------------------------------------
# Operations and revisions


def test_apply_operations(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    ops = [{"op": "add_variable", "view": "df1", "type": "REAL", "name": "x"}]
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": ops, "comment": "x"})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["revision"] == 2 and body["info"]["comment"] == "x"
    (vid,) = body["created"]
    nodes = body["document"]["body"]["dataflow"]["nodes"]
    assert [n["id"] for n in nodes] == [vid]
    assert any(c["kind"] == "add" and c["key"] == vid for c in body["diff"]["changes"])
    assert "F017" in _codes(body)
    stored = api.get("/api/programs/P").json()
    assert stored["document"] == body["document"]
    assert stored["operations"] == [op.model_dump(mode="json") for op in parse_operations(ops)]


def test_a_stale_base_gets_409_with_the_current_revision(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    assert api.post(OPS_URL, json={"base_revision": 1, "operations": _box(1)}).status_code == 200
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": _box(2)})
    err = error_of(r)
    assert r.status_code == 409
    assert (err["code"], err["current_revision"], err["rule"]) == (
        "stale_revision",
        2,
        "base_revision",
    )
    r = api.post(OPS_URL, json={"base_revision": 5, "operations": _box(2)})
    assert r.status_code == 409 and error_of(r)["current_revision"] == 2
    assert [x["revision"] for x in api.get("/api/programs/P/revisions").json()] == [1, 2]
    # Re-read, retry: accepted.
    assert api.post(OPS_URL, json={"base_revision": 2, "operations": _box(2)}).status_code == 200


def test_a_failing_operation_names_element_and_rule(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    ops = [{"op": "rename", "view": "df1", "element": "ghost", "name": "g"}]
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": ops})
    err = error_of(r)
    assert (r.status_code, err["code"]) == (422, "operation_rejected")
    assert (err["element"], err["rule"]) == ("ghost", "unknown_element")
    # All or nothing: a good operation before a failing one is not stored either.
    ops = [_box(1)[0], {"op": "remove_node", "view": "cf2", "node": "ghost"}]
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": ops})
    assert r.status_code == 422
    assert api.get("/api/programs/P").json()["revision"] == 1


def test_an_unknown_operation_is_a_validation_error(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": [{"op": "explode"}]})
    err = error_of(r)
    assert (r.status_code, err["code"]) == (422, "invalid_request")
    assert err["element"].startswith("body/operations/0")


def test_undo_with_a_diff_that_no_longer_applies_is_a_conflict(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    first = api.post(OPS_URL, json={"base_revision": 1, "operations": _box(1)}).json()
    api.post(OPS_URL, json={"base_revision": 2, "operations": _box(2)})
    undo = [{"op": "apply_diff", "diff": {"changes": first["diff"]["changes"][::-1]}}]
    r = api.post(OPS_URL, json={"base_revision": 3, "operations": undo})
    assert r.status_code in (409, 422)
    assert error_of(r)["code"] == "operation_rejected"


def test_import_a_whole_document_as_a_new_revision(api: Any) -> None:
    doc = make_valid_program(api)["document"]
    doc["doc"] = "edited by hand"
    r = api.put("/api/programs/P", json={"base_revision": 3, "document": doc})
    assert r.status_code == 200, r.text
    assert (r.json()["revision"], r.json()["info"]["change"]) == (4, "import")
    assert r.json()["diagnostics"] == []
    r = api.put("/api/programs/P", json={"base_revision": 3, "document": doc})
    assert r.status_code == 409 and error_of(r)["current_revision"] == 4
    other = {**doc, "name": "Other"}
    r = api.put("/api/programs/P", json={"base_revision": 4, "document": other})
    assert r.status_code == 422 and error_of(r)["rule"] == "name_mismatch"
    r = api.put("/api/programs/Nope", json={"base_revision": 1, "document": doc})
    assert r.status_code == 404


def test_restore_makes_an_old_revision_the_latest(api: Any) -> None:
    make_valid_program(api)
    one = api.get("/api/programs/P", params={"revision": 1}).json()["document"]
    r = api.post("/api/programs/P/revisions/1/restore", json={"base_revision": 3})
    assert r.status_code == 200, r.text
    body = r.json()
    assert (body["revision"], body["info"]["restored_from"]) == (4, 1)
    assert body["document"] == one
    assert "F017" in _codes(body)
    r = api.post("/api/programs/P/revisions/2/restore", json={"base_revision": 3})
    assert r.status_code == 409


def test_check_any_revision(api: Any) -> None:
    make_valid_program(api)
    now = api.get("/api/programs/P/check").json()
    assert (now["revision"], now["errors"], now["diagnostics"]) == (3, 0, [])
    then = api.get("/api/programs/P/check", params={"revision": 1}).json()
    assert then["revision"] == 1 and then["errors"] >= 1
    assert then["diagnostics"][0]["code"] == "F017"
    assert then["diagnostics"][0]["ref"]["element"] == "s3"


def test_export_is_the_canonical_text_as_a_download(api: Any) -> None:
    make_valid_program(api)
    r = api.get("/api/programs/P/export")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("application/json")
    assert r.headers["content-disposition"] == 'attachment; filename="P.json"'
    assert r.text == blocks.dumps(blocks.loads(r.text))
    assert json.loads(r.text) == api.get("/api/programs/P").json()["document"]
    r1 = api.get("/api/programs/P/export", params={"revision": 1})
    assert r1.headers["content-disposition"] == 'attachment; filename="P.r1.json"'
    assert json.loads(r1.text)["body"]["controlflow"]["connections"] == []


# --------------------------------------------------------------------------------------
# Libraries


def test_every_document_answered_carries_its_ports(api: Any) -> None:
    # The editor draws the handles from this table (docs/api.md, "Ports"): the out-ports
    # of each control-flow node, the lengths of the instances' open arrays.
    api.post("/api/programs", json={"name": "P"})
    ops = [
        {"op": "add_import", "library": "std"},
        {"op": "add_instance", "view": "df1", "function": "std.Move", "name": "M"},
        {"op": "add_constant", "view": "df1", "type": "ARRAY 3 OF REAL", "value": [0, 0, 0]},
    ]
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": ops}).json()
    inst, action, konst = r["created"]
    assert r["ports"]["out_ports"]["cf2"] == {
        "s3": [{"name": "out", "role": "out"}],
        action: [{"name": "done", "role": "event"}, {"name": "error", "role": "error"}],
    }
    assert r["ports"]["open_lengths"] == {}  # nothing gives M's arrays a length yet
    # the types of the texts: the constant's, written here, and Move's ports, written in std
    types = r["ports"]["types"]
    assert types["texts"][""]["ARRAY 3 OF REAL"] == "ARRAY 3 OF REAL"
    assert types["texts"]["std"]["ARRAY OF REAL"] == "ARRAY OF REAL"
    assert "ARRAY OF REAL" in types["types"]["ARRAY 3 OF REAL"]["into"]
    assert types["types"]["ARRAY OF REAL"]["element"] == "REAL"
    wire = {"op": "connect", "view": "df1", "source": {"node": konst, "path": []}}
    wire["sinks"] = [{"node": inst, "path": ["goal"]}]
    r = api.post(OPS_URL, json={"base_revision": 2, "operations": [wire]}).json()
    assert r["ports"]["open_lengths"] == {"df1": {inst: 3}}
    for url in ("/api/programs/P", "/api/programs/P?revision=3"):
        assert api.get(url).json()["ports"] == r["ports"]
    assert api.get("/api/programs/P?revision=2").json()["ports"]["open_lengths"] == {}
    std = api.get("/api/libraries/std").json()
    move = next(f for f in std["document"]["functions"] if f["name"] == "Move")
    assert move["implementation"]["controlflow"]["id"] in std["ports"]["out_ports"]


def test_a_library_changed_elsewhere_changes_the_ports_of_its_importers(tmp_path: Path) -> None:
    # The table of a revision is kept (server/ports.py) only while the libraries it was
    # computed from are still the latest, whichever process changed them.
    with client(tmp_path) as one, client(tmp_path) as other:
        url = "/api/libraries/mylib/operations"
        one.post("/api/libraries", json={"name": "mylib"})
        add = [{"op": "add_function", "name": "F", "events": ["done", "missed"]}]
        r = one.post(url, json={"base_revision": 1, "operations": add})
        fn = next(f["id"] for f in r.json()["document"]["functions"] if f["name"] == "F")
        one.post("/api/programs", json={"name": "P"})
        ops = [
            {"op": "add_import", "library": "mylib"},
            {"op": "add_instance", "view": "df1", "function": "mylib.F", "name": "f"},
        ]
        r = one.post(OPS_URL, json={"base_revision": 1, "operations": ops})
        action = r.json()["created"][1]

        def names(http: Any) -> list[str]:
            got = http.get("/api/programs/P").json()["ports"]["out_ports"]["cf2"][action]
            return [p["name"] for p in got]

        assert names(one) == ["done", "missed", "error"]
        events = [{"op": "update_function", "function": fn, "events": ["done", "late"]}]
        r = other.post(url, json={"base_revision": 2, "operations": events})
        assert r.status_code == 200, r.text
        assert names(one) == ["done", "late", "error"]


def test_libraries_list_shipped_and_stored(api: Any) -> None:
    listed = {lib["name"]: lib for lib in api.get("/api/libraries").json()}
    assert listed["std"]["source"] == "shipped" and listed["std"]["latest_revision"] == 0
    std = api.get("/api/libraries/std").json()
    assert (std["source"], std["revision"], std["document"]["name"]) == ("shipped", 0, "std")
    assert api.get("/api/libraries/std/check").json()["revision"] == 0
    assert api.get("/api/libraries/std/export").json()["name"] == "std"
    r = api.post("/api/libraries", json={"name": "mylib"})
    assert r.status_code == 201 and r.json()["document"]["kind"] == "library"
    listed = {lib["name"]: lib for lib in api.get("/api/libraries").json()}
    assert listed["mylib"]["source"] == "stored"


def test_shipped_libraries_are_read_only(api: Any) -> None:
    doc = api.get("/api/libraries/std").json()["document"]
    r = api.put("/api/libraries/std", json={"base_revision": 1, "document": doc})
    assert (r.status_code, error_of(r)["code"]) == (409, "read_only")


def test_imports_resolve_from_stored_libraries_first(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    ops = [{"op": "add_import", "library": "mylib"}]
    r = api.post(OPS_URL, json={"base_revision": 1, "operations": ops})
    assert "R001" in _codes(r.json())
    assert api.post("/api/libraries", json={"name": "mylib"}).status_code == 201
    assert "R001" not in _codes(api.get("/api/programs/P/check").json())


def test_library_operations(api: Any) -> None:
    api.post("/api/libraries", json={"name": "mylib"})
    ops = [{"op": "add_function", "name": "Twice"}]
    r = api.post("/api/libraries/mylib/operations", json={"base_revision": 1, "operations": ops})
    assert r.status_code == 200, r.text
    assert [f["name"] for f in r.json()["document"]["functions"]] == ["Twice"]


# --------------------------------------------------------------------------------------
# Schema, OpenAPI, errors


def test_schema_of_the_document_format(api: Any) -> None:
    assert api.get("/api/schema").json() == blocks.json_schema()


def test_openapi_has_stable_operation_ids(api: Any) -> None:
    spec = api.get("/openapi.json").json()
    ids = {op["operationId"] for path in spec["paths"].values() for op in path.values()}
    for expected in (
        "listPrograms", "createProgram", "getProgram", "listProgramRevisions",
        "applyOperations", "importProgram", "restoreProgramRevision", "checkProgram",
        "exportProgram", "listLibraries", "createLibrary", "getLibrary", "getDocumentSchema",
    ):  # fmt: skip
        assert expected in ids
    assert api.get("/docs").status_code == 200


def test_malformed_json_is_400(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    r = api.post(
        OPS_URL, content=b'{"base_revision": 1, ', headers={"content-type": "application/json"}
    )
    err = error_of(r)
    assert (r.status_code, err["code"]) == (400, "malformed_json")


def test_wrong_types_are_422_naming_the_field(api: Any) -> None:
    api.post("/api/programs", json={"name": "P"})
    r = api.post(OPS_URL, json={"base_revision": "one", "operations": "all"})
    err = error_of(r)
    assert (r.status_code, err["code"]) == (422, "invalid_request")
    assert {d["location"] for d in err["details"]} == {"body/base_revision", "body/operations"}
    r = api.get("/api/programs/P", params={"revision": "last"})
    assert r.status_code == 422 and error_of(r)["element"] == "query/revision"
    r = api.post(OPS_URL, content=b"[]", headers={"content-type": "application/json"})
    assert r.status_code == 422 and error_of(r)["code"] == "invalid_request"


def test_oversized_bodies_are_413(tmp_path: Path) -> None:
    with client(tmp_path, max_body_bytes=2048) as api:
        api.post("/api/programs", json={"name": "P"})
        big = {"base_revision": 1, "operations": _box(1), "comment": "x" * 3000}
        r = api.post(OPS_URL, json=big)
        assert (r.status_code, error_of(r)["code"]) == (413, "payload_too_large")

        def chunks() -> Iterator[bytes]:  # no Content-Length: counted as it streams
            yield b'{"base_revision": 1, "comment": "'
            for _ in range(10):
                yield b"y" * 500
            yield b'"}'

        r = api.post(OPS_URL, content=chunks(), headers={"content-type": "application/json"})
        assert (r.status_code, error_of(r)["code"]) == (413, "payload_too_large")
        assert api.get("/api/programs/P").json()["revision"] == 1


def test_method_not_allowed_is_structured(api: Any) -> None:
    r = api.delete("/api/programs")
    assert r.status_code == 405 and error_of(r)["code"] == "method_not_allowed"


class _BrokenStorage(SqliteStorage):
    def list_documents(self, kind: Any) -> Any:
        raise RuntimeError("secret internals")


def test_an_unexpected_failure_is_a_bare_500(tmp_path: Path) -> None:
    store = _BrokenStorage(tmp_path / "x.db")
    app = create_app(settings(tmp_path), storage=store)
    with TestClient(app, raise_server_exceptions=False) as api:
        r = api.get("/api/programs")
    err = error_of(r)
    assert (r.status_code, err["code"]) == (500, "internal_error")
    assert "secret" not in r.text and "RuntimeError" not in r.text
    store.close()


# --------------------------------------------------------------------------------------
# Settings, seeding, CLI


def test_settings_are_strict_with_safe_defaults() -> None:
    s = Settings()
    assert (s.host, s.port, s.database) == ("127.0.0.1", 8000, "var/dualflow.db")
    assert s.max_body_bytes == 5 * 1024 * 1024
    with pytest.raises(ValueError):
        Settings(port="8000")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        Settings(colour="red")  # type: ignore[call-arg]
    env = {"DUALFLOW_DB": "sqlite:///x.db", "DUALFLOW_PORT": "9000"}
    s = Settings.from_env(env, port=9001, host=None)
    assert (s.database, s.port, s.host) == ("sqlite:///x.db", 9001, "127.0.0.1")
    assert Settings.from_env({"DUALFLOW_EXAMPLES": ""}).examples_dir is None


@pytest.mark.parametrize(
    ("variable", "value"),
    [
        ("DUALFLOW_PORT", "eighty"),
        ("DUALFLOW_PORT", "65536"),
        ("DUALFLOW_VIEW3D_PORT", "-1"),
        ("DUALFLOW_DB", ""),
        ("DUALFLOW_MAX_BODY_BYTES", "1023"),
        ("DUALFLOW_MAX_EVENT_REPLAY", "1e9"),
    ],
)
def test_a_bad_variable_is_an_error_naming_it(variable: str, value: str) -> None:
    with pytest.raises(ValueError, match=variable):
        Settings.from_env({variable: value})


def test_only_the_documented_variables_are_read() -> None:
    # the timings and view3d_at_startup have no variable; names are case-sensitive
    env = {
        "DUALFLOW_EVENT_POLL_S": "5",
        "DUALFLOW_VIEW3D_AT_STARTUP": "true",
        "DUALFLOW_DATABASE": "other.db",
        "dualflow_port": "1",
        "port": "2",
    }
    assert Settings.from_env(env) == Settings()
    # Settings(...) itself takes only its arguments and the defaults
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DUALFLOW_PORT", "9000")
        assert (Settings().port, Settings.from_env().port) == (8000, 9000)


def test_a_fresh_database_is_seeded_once(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    examples = tmp_path / "examples"
    examples.mkdir()
    (examples / "good.json").write_text(
        json.dumps({"kind": "program", "name": "Good"}), encoding="utf-8"
    )
    (examples / "lib.json").write_text(json.dumps({"kind": "library", "name": "Lib"}))
    (examples / "bad.json").write_text('{"kind": "program"}', encoding="utf-8")
    (examples / "broken.json").write_text("{", encoding="utf-8")
    with caplog.at_level(logging.WARNING, logger="dualflow.server"):
        app = create_app(settings(tmp_path, examples_dir=str(examples)))
    assert "bad.json" in caplog.text and "broken.json" in caplog.text
    with TestClient(app) as api:
        assert [p["name"] for p in api.get("/api/programs").json()] == ["Good"]
        assert api.get("/api/programs/Good").json()["info"]["change"] == "seed"
        assert api.get("/api/libraries/Lib").json()["source"] == "stored"
    (examples / "later.json").write_text(json.dumps({"kind": "program", "name": "Later"}))
    with TestClient(create_app(settings(tmp_path, examples_dir=str(examples)))) as api:
        assert [p["name"] for p in api.get("/api/programs").json()] == ["Good"]


def test_the_project_examples_seed_cleanly(tmp_path: Path) -> None:
    examples = Path(__file__).resolve().parent.parent / "examples"
    expected = sorted(blocks.load(p).name for p in examples.glob("*.json"))
    with TestClient(create_app(settings(tmp_path, examples_dir=str(examples)))) as api:
        names = [p["name"] for p in api.get("/api/programs").json()]
        names += [x["name"] for x in api.get("/api/libraries").json() if x["source"] == "stored"]
    assert sorted(names) == expected


def test_cli_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "dualflow.db"
    with client(tmp_path) as api:
        make_valid_program(api)
        latest = api.get("/api/programs/P/export").text
        first = api.get("/api/programs/P/export", params={"revision": 1}).text
    out = tmp_path / "p.json"
    assert cli_main(["export", "P", "--db", str(db), "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == latest
    capsys.readouterr()
    assert cli_main(["export", "P", "--rev", "1", "--db", f"sqlite:///{db}"]) == 0
    assert capsys.readouterr().out == first
    assert cli_main(["export", "Nope", "--db", str(db)]) == 1
    assert cli_main(["export", "P", "--db", str(tmp_path / "missing.db")]) == 2
    assert not (tmp_path / "missing.db").exists()


# --------------------------------------------------------------------------------------
# The reference program, built over HTTP


def _build_script() -> Any:
    path = ROOT / "tools" / "build_pick_and_place.py"
    spec = importlib.util.spec_from_file_location("build_pick_and_place", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_pick_and_place_built_over_http_equals_the_example(
    tmp_path: Path, pg_url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Then `dualflow db copy` of that SQLite file, PickAndPlace's full history, into
    PostgreSQL: identical GET answers (issue 16; docs/deploy.md)."""
    script = _build_script()
    gestures: list[list[dict[str, Any]]] = script.operations()
    start = new_program(script.NAME, script.DOC)
    example = (ROOT / "examples" / "pick_and_place.json").read_text(encoding="utf-8")
    with (
        running_server(tmp_path / "dualflow.db") as server,
        httpx.Client(base_url=server.url, timeout=30.0) as http,
    ):
        r = http.post("/api/programs", json={"document": blocks.document_to_json(start)})
        assert r.status_code == 201, r.text
        revision = r.json()["revision"]
        name = r.json()["name"]
        for ops in gestures:
            r = http.post(
                f"/api/programs/{name}/operations",
                json={"base_revision": revision, "operations": ops},
            )
            assert r.status_code == 200, (ops, r.text)
            revision = r.json()["revision"]
        assert revision == 1 + len(gestures)
        assert r.json()["diagnostics"] == []
        exported = http.get(f"/api/programs/{name}/export").text
    assert exported == example
    db = tmp_path / "dualflow.db"
    assert dualflow_main(["db", "copy", "--from", f"sqlite:///{db}", "--to", pg_url]) == 0
    assert "copied 1 programs" in capsys.readouterr().out
    kinds = {"programs": [name], "libraries": []}
    with TestClient(create_app(settings(tmp_path, database=str(db)))) as api:
        before = get_answers(api, kinds)
    with TestClient(create_app(settings(tmp_path, database=pg_url))) as api:
        after = get_answers(api, kinds)
    assert len(before[f"/api/programs/{name}/revisions"]) == 1 + len(gestures)
    assert after == before
