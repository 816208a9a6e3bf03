"""A server killed with SIGKILL in the middle of a stream of writes restarts with every
acknowledged revision intact, on both databases (tests/conftest.py's `both_databases`; on
PostgreSQL, the restarted process reads what the killed one had committed)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
import serverlib
from serverlib import ServerProcess, make_valid_program

pytestmark = pytest.mark.usefixtures("both_databases")

ACKS_BEFORE_KILL = 40


def test_acknowledged_revisions_survive_sigkill(tmp_path: Path) -> None:
    db = serverlib.database(tmp_path)
    server = ServerProcess(db, log=tmp_path / "server.log")
    acked: dict[int, dict[str, Any]] = {}
    enough = threading.Event()
    stop = threading.Event()
    problems: list[str] = []
    try:
        with httpx.Client(base_url=server.url, timeout=10.0) as http:
            result = make_valid_program(http)
            acked[result["revision"]] = result["document"]

        def stream() -> None:
            base = result["revision"]
            k = 0
            with httpx.Client(base_url=server.url, timeout=10.0) as http:
                while not stop.is_set():
                    k += 1
                    ops = [
                        {
                            "op": "set_box",
                            "view": "cf2",
                            "element": "s3" if k % 2 else "t4",
                            "box": {"x": float(k), "y": float(-k)},
                        }
                    ]
                    try:
                        r = http.post(
                            "/api/programs/P/operations",
                            json={"base_revision": base, "operations": ops},
                        )
                    except httpx.HTTPError:
                        return  # the server is gone: this write was not acknowledged
                    if r.status_code != 200:
                        problems.append(f"{r.status_code}: {r.text[:300]}")
                        return
                    body = r.json()
                    acked[body["revision"]] = body["document"]
                    base = body["revision"]
                    if len(acked) >= ACKS_BEFORE_KILL:
                        enough.set()

        writer = threading.Thread(target=stream)
        writer.start()
        assert enough.wait(timeout=60), f"the writes did not get through: {problems}"
        server.kill()  # SIGKILL while the writer is still streaming
        stop.set()
        writer.join(timeout=30)
        assert not writer.is_alive()
        assert problems == []
    finally:
        server.kill()

    time.sleep(0.1)
    restarted = ServerProcess(db, log=tmp_path / "server.log")
    try:
        with httpx.Client(base_url=restarted.url, timeout=10.0) as http:
            latest = http.get("/api/programs/P").json()["revision"]
            assert latest >= max(acked)
            # At most the one write in flight when the server died is there unacknowledged.
            assert latest <= max(acked) + 1
            for number, document in sorted(acked.items()):
                stored = http.get("/api/programs/P", params={"revision": number})
                assert stored.status_code == 200, number
                assert stored.json()["document"] == document, number
            numbers = [r["revision"] for r in http.get("/api/programs/P/revisions").json()]
            assert numbers == list(range(1, latest + 1))
            # And the database takes writes again.
            r = http.post(
                "/api/programs/P/operations",
                json={
                    "base_revision": latest,
                    "operations": [
                        {"op": "set_box", "view": "cf2", "element": "s3", "box": {"x": 0, "y": 0}}
                    ],
                },
            )
            assert r.status_code == 200 and r.json()["revision"] == latest + 1
    finally:
        restarted.stop()
