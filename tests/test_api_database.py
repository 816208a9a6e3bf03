"""The database as the operator sees it (docs/deploy.md): /api/health naming it and the
process, `dualflow db upgrade` and `dualflow db copy`, and runs with several processes on
one database (the owner named with 421). On both databases where it applies."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from serverlib import TestClient, client, error_of, get_answers, settings

from server import migrations
from server.app import create_app
from server.cli import main as cli_main
from server.processes import ProcessInfo, record_run
from server.settings import DEFAULT_EXAMPLES
from server.storage import open_storage


def test_health_names_the_database_and_the_process(tmp_path: Path, both_databases: str) -> None:
    with client(tmp_path) as api:
        body = api.get("/api/health").json()
    db = body["database"]
    assert body["status"] == "ok"
    assert db["schema_version"] == migrations.LATEST
    assert body["process"]["pid"] == os.getpid()
    if both_databases.startswith("sqlite"):
        assert (db["kind"], db["server_version"]) == ("sqlite", None)
        assert db["location"].endswith("dualflow.db")
    else:
        assert db["kind"] == "postgresql" and db["server_version"]
        assert db["location"].startswith("postgresql://postgres@127.0.0.1:")


def test_health_is_503_when_the_database_is_gone(tmp_path: Path, pg_url: str) -> None:
    app = create_app(settings(tmp_path, database=pg_url))
    with TestClient(app) as api:
        assert api.get("/api/health").status_code == 200
        app.state.storage.close()  # as if the database went away: no connection
        r = api.get("/api/health")
    assert (r.status_code, error_of(r)["code"]) == (503, "database_unavailable")


def test_db_upgrade_applies_the_steps(
    database_url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli_main(["db", "upgrade", "--db", database_url]) == 0
    assert f"schema version {migrations.LATEST}" in capsys.readouterr().out
    s = open_storage(database_url)
    assert migrations.schema_version(s) == migrations.LATEST
    s.close()


def test_db_upgrade_names_a_database_it_cannot_open(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli_main(["db", "upgrade", "--db", "mysql://x/y"]) == 2
    assert "cannot open" in capsys.readouterr().err


def test_db_copy_gives_identical_answers(
    tmp_path: Path, pg_url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """A SQLite database with a history of several kinds of revision (seeded examples,
    operations by authors, a restore, a library, a user) copied into PostgreSQL."""
    source = tmp_path / "source.db"
    with TestClient(
        create_app(settings(tmp_path, database=str(source), examples_dir=DEFAULT_EXAMPLES))
    ) as api:
        assert api.post("/api/programs", json={"name": "P"}).status_code == 201
        for k in range(3):
            ops = [{"op": "set_box", "view": "cf2", "element": "s3", "box": {"x": k, "y": 1}}]
            r = api.post(
                "/api/programs/P/operations",
                json={"base_revision": k + 1, "operations": ops, "author": f"a{k}"},
            )
            assert r.status_code == 200, r.text
        r = api.post("/api/programs/P/revisions/2/restore", json={"base_revision": 4})
        assert r.status_code == 200, r.text
        assert api.post("/api/libraries", json={"name": "Lib"}).status_code == 201
        kinds = {
            "programs": [p["name"] for p in api.get("/api/programs").json()],
            "libraries": ["Lib"],
        }
    s = open_storage(str(source))
    s.set_user("ann", "hash")
    s.close()
    assert cli_main(["db", "copy", "--from", f"sqlite:///{source}", "--to", pg_url]) == 0
    assert "copied" in capsys.readouterr().out
    with TestClient(create_app(settings(tmp_path, database=str(source)))) as api:
        before = get_answers(api, kinds)
    with TestClient(create_app(settings(tmp_path, database=pg_url))) as api:
        after = get_answers(api, kinds)
    assert after == before
    # `dualflow export` reads PostgreSQL as it reads SQLite
    assert cli_main(["export", "P", "--db", pg_url]) == 0
    assert capsys.readouterr().out == before["/api/programs/P/export"]
    copied = open_storage(pg_url)
    assert copied.user_password("ann") == "hash"
    assert copied.get_meta("seeded") is not None  # a copy is not seeded again
    copied.close()
    # a second copy into the same database is refused: histories are never merged
    assert cli_main(["db", "copy", "--from", f"sqlite:///{source}", "--to", pg_url]) == 1
    assert "empty database" in capsys.readouterr().err


def test_a_run_is_answered_by_its_owner_and_named_by_the_others(
    tmp_path: Path, pg_url: str
) -> None:
    """Two apps (two server processes' worth) on one PostgreSQL database: the run started
    on A is A's; B answers 421 naming A, and 404 for a run nobody started. (The owner is
    kept in the `meta` table, the same on SQLite.)"""
    a = create_app(settings(tmp_path, database=pg_url, examples_dir=DEFAULT_EXAMPLES))
    b = create_app(settings(tmp_path, database=pg_url))
    with TestClient(a) as on_a, TestClient(b) as on_b:
        r = on_a.post("/api/runs", json={"program": "PickAndPlace", "scenario": "nominal"})
        assert r.status_code == 202, r.text
        run_id = r.json()["id"]
        assert on_a.get(f"/api/runs/{run_id}").status_code == 200
        for path in (f"/api/runs/{run_id}", f"/api/runs/{run_id}/interference"):
            r = on_b.get(path)
            err = error_of(r)
            assert (r.status_code, err["code"], err["rule"]) == (421, "run_elsewhere", "run_owner")
            assert f"process {os.getpid()}" in err["message"]
            assert a.state.process.id in err["message"] and "docs/deploy.md" in err["message"]
        assert on_b.get("/api/runs/r9-00000000").status_code == 404


def test_a_run_of_a_process_that_is_gone_is_still_named(tmp_path: Path) -> None:
    store = open_storage(str(tmp_path / "dualflow.db"))
    gone = ProcessInfo("feedfeedfeed", 1, "elsewhere", "http://10.0.0.2:8000", "2026-01-01")
    record_run(store, "r1-0badc0de", gone)
    with TestClient(create_app(settings(tmp_path), storage=store)) as api:
        r = api.get("/api/runs/r1-0badc0de")
    assert r.status_code == 421 and "http://10.0.0.2:8000" in error_of(r)["message"]
    store.close()
