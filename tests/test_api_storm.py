"""Issue 16's acceptance on a real PostgreSQL: two server processes on one database,
4 writers on each with retry on 409, an editor's event stream on each; then a second
storm on the same two processes in which one is killed (SIGKILL) half-way.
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
from serverlib import ServerProcess
from stormlib import start_servers, storm, verify

WRITERS_EACH = 4
STORM_OPS = int(os.environ.get("DUALFLOW_STORM_OPS", "12"))


@pytest.fixture(scope="module")
def servers(
    pg_cluster: Any, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, ServerProcess]]:
    """Two server processes, A and B, on one fresh PostgreSQL database (both tests)."""
    url = pg_cluster.new_database()
    started = start_servers(url, tmp_path_factory.mktemp("storm"))
    yield started
    for s in started.values():
        s.stop()
    pg_cluster.drop_database(url)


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
