"""Issue 16's acceptance on a real PostgreSQL: the two-process set-up of docs/deploy.md
(without its proxy: the client switches), then on it two server processes on one
database, 4 writers on each with retry on 409, an editor's event stream on each; then a
second storm on the same two processes in which one is killed (SIGKILL) half-way.
tests/stormlib.py says what is checked.

The default run writes STORM_OPS operations per writer (kept small: the suite's budget);
the acceptance's 500 per writer is `DUALFLOW_STORM_OPS=500` (docs/testing.md, "Both
databases"), and bench/write_storm_db.py measures the throughput on both databases.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from serverlib import ServerProcess, make_valid_program
from stormlib import start_servers, storm, verify

from server.cli import main as cli_main

pytestmark = pytest.mark.slow  # two server processes, storms of writes (docs/testing.md)

WRITERS_EACH = 4
STORM_OPS = int(os.environ.get("DUALFLOW_STORM_OPS", "12"))


@pytest.fixture(scope="module")
def servers(
    pg_cluster: Any, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, ServerProcess]]:
    """Two server processes, A and B, on one fresh PostgreSQL database, started as
    docs/deploy.md starts them (`dualflow db upgrade`, then `dualflow serve --db`)."""
    url = pg_cluster.new_database()
    assert cli_main(["db", "upgrade", "--db", url]) == 0
    started = start_servers(url, tmp_path_factory.mktemp("storm"))
    yield started
    for s in started.values():
        s.stop()
    pg_cluster.drop_database(url)


def test_the_two_process_example_of_the_deploy_page(servers: dict[str, ServerProcess]) -> None:
    with (
        httpx.Client(base_url=servers["A"].url, timeout=60) as a,
        httpx.Client(base_url=servers["B"].url, timeout=60) as b,
    ):
        health = [a.get("/api/health").json(), b.get("/api/health").json()]
        assert [h["database"]["kind"] for h in health] == ["postgresql"] * 2
        assert health[0]["database"]["location"] == health[1]["database"]["location"]
        assert health[0]["process"]["pid"] != health[1]["process"]["pid"]
        assert a.post("/api/programs", json={"name": "Shared"}).status_code == 201
        ops = [{"op": "set_box", "view": "cf2", "element": "s3", "box": {"x": 5, "y": 5}}]
        r = b.post("/api/programs/Shared/operations", json={"base_revision": 1, "operations": ops})
        assert r.status_code == 200, r.text
        assert a.get("/api/programs/Shared").json() == b.get("/api/programs/Shared").json()
        stale = a.post(
            "/api/programs/Shared/operations", json={"base_revision": 1, "operations": ops}
        )
        assert stale.status_code == 409 and stale.json()["error"]["current_revision"] == 2
        # a run started on A is A's: B names A (docs/deploy.md, "Runs")
        make_valid_program(a, "Runnable")
        r = a.post("/api/runs", json={"program": "Runnable", "scenario": "nominal"})
        assert r.status_code == 202, r.text
        run = r.json()["id"]
        assert a.get(f"/api/runs/{run}").status_code == 200
        elsewhere = b.get(f"/api/runs/{run}").json()["error"]
        assert elsewhere["code"] == "run_elsewhere" and servers["A"].url in elsewhere["message"]


def test_two_processes_lose_no_update_and_stream_every_change_once(
    servers: dict[str, ServerProcess],
) -> None:
    result = storm(servers, WRITERS_EACH, STORM_OPS, program="Storm")
    assert len(result.acked) == 2 * WRITERS_EACH * STORM_OPS and result.unacked == []
    final = verify(result, servers["B"].url)
    assert final == result.start_revision + 2 * WRITERS_EACH * STORM_OPS
    print(
        f"{len(result.acked)} operations, {result.stale} refused with 409,"
        f" {result.ops_per_s:.1f} accepted/s"
    )


def test_a_process_killed_in_the_storm_loses_nothing_acknowledged(
    servers: dict[str, ServerProcess],
) -> None:
    half = WRITERS_EACH * STORM_OPS  # SIGKILL to A once half the operations went through
    result = storm(servers, WRITERS_EACH, STORM_OPS, program="Killed", kill=("A", half))
    assert servers["A"].proc.returncode == -9
    # B's writers (numbered 4..7) all finished: the other process kept serving
    on_b = [name for name, _ in result.acked.values() if int(name[1:].split("_")[0]) >= 4]
    assert len(on_b) == WRITERS_EACH * STORM_OPS
    assert len(result.acked) >= half and len(result.unacked) <= WRITERS_EACH
    verify(result, servers["B"].url, dead="A")
    with httpx.Client(base_url=servers["B"].url, timeout=30) as http:
        assert http.get("/api/health").json()["database"]["kind"] == "postgresql"
