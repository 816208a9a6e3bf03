"""8 concurrent writers on one program, against a real server: no lost update, no
duplicated revision, every stale write refused with 409. On both databases: 100
operations each on SQLite, fewer on PostgreSQL (its full form is the two-process storm of
tests/test_api_storm.py; here one process and a read before each write)."""

from __future__ import annotations

import random
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
import serverlib
from serverlib import make_valid_program, running_server

from blocks import check, document_from_json, has_errors, parse_operations

pytestmark = pytest.mark.slow  # 8 writers, many edits (docs/testing.md)

WRITERS = 8
OPS_EACH = {"sqlite": 100, "postgresql": 8}  # the suite's budget (docs/testing.md)


def _operations(writer: int, k: int, variable: str) -> list[dict[str, Any]]:
    """Operations that keep the program valid: move a box, or rename the writer's own
    variable (names stay unique)."""
    if k % 2 == 0:
        element = "s3" if writer % 2 else "t4"
        box = {"x": float(writer * 1000 + k), "y": float(k)}
        return [{"op": "set_box", "view": "cf2", "element": element, "box": box}]
    return [{"op": "rename", "view": "df1", "element": variable, "name": f"w{writer}_{k}"}]


def test_concurrent_writers_lose_nothing(tmp_path: Path, both_databases: str) -> None:
    ops_each = OPS_EACH["postgresql" if both_databases.startswith("postgresql") else "sqlite"]
    db = serverlib.database(tmp_path)
    with running_server(db, log=tmp_path / "server.log") as server:
        with httpx.Client(base_url=server.url, timeout=30.0) as http:
            result = make_valid_program(http)
            base = result["revision"]
            ops = [
                {"op": "add_variable", "view": "df1", "type": "REAL", "name": f"w{i}"}
                for i in range(WRITERS)
            ]
            r = http.post(
                "/api/programs/P/operations", json={"base_revision": base, "operations": ops}
            )
            assert r.status_code == 200, r.text
            variables = r.json()["created"]
            start_revision = r.json()["revision"]

        acked: dict[int, tuple[list[dict[str, Any]], dict[str, Any]]] = {}
        stale: list[tuple[int, int]] = []
        problems: list[str] = []
        lock = threading.Lock()
        barrier = threading.Barrier(WRITERS)

        def writer(i: int) -> None:
            rng = random.Random(i)
            with httpx.Client(base_url=server.url, timeout=30.0) as http:
                barrier.wait()
                for k in range(ops_each):
                    ops = _operations(i, k, variables[i])
                    attempt = 0
                    while True:
                        base = http.get("/api/programs/P").json()["revision"]
                        r = http.post(
                            "/api/programs/P/operations",
                            json={"base_revision": base, "operations": ops, "author": f"w{i}"},
                        )
                        if r.status_code == 200:
                            body = r.json()
                            with lock:
                                if body["revision"] != base + 1:
                                    problems.append(f"ack {body['revision']} on base {base}")
                                if body["revision"] in acked:
                                    problems.append(f"revision {body['revision']} twice")
                                acked[body["revision"]] = (ops, body["document"])
                            break
                        if r.status_code == 409:
                            err = r.json()["error"]
                            with lock:
                                stale.append((base, err["current_revision"]))
                                if (
                                    err["code"] != "stale_revision"
                                    or err["current_revision"] <= base
                                ):
                                    problems.append(f"bad 409 {err} on base {base}")
                            # Jittered back-off, as a polite client does: fewer collisions.
                            attempt += 1
                            time.sleep(rng.uniform(0, min(0.1, 0.005 * 2**attempt)))
                            continue
                        with lock:
                            problems.append(f"{r.status_code}: {r.text[:300]}")
                        return

        started = time.monotonic()
        threads = [threading.Thread(target=writer, args=(i,)) for i in range(WRITERS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        elapsed = time.monotonic() - started
        assert problems == []
        assert len(acked) == WRITERS * ops_each
        # The acknowledged writes are exactly the revisions after the set-up, none missing.
        expected = set(range(start_revision + 1, start_revision + 1 + WRITERS * ops_each))
        assert set(acked) == expected

        verify_start = time.monotonic()
        with httpx.Client(base_url=server.url, timeout=30.0) as http:
            history = http.get("/api/programs/P/revisions").json()
            numbers = [h["revision"] for h in history]
            assert numbers == list(range(1, start_revision + 1 + WRITERS * ops_each))
            for number, (ops, document) in sorted(acked.items()):
                stored = http.get("/api/programs/P", params={"revision": number}).json()
                sent = [op.model_dump(mode="json") for op in parse_operations(ops)]
                assert stored["operations"] == sent, number
                assert stored["document"] == document, number
            final = http.get("/api/programs/P").json()["document"]
            assert http.get("/api/programs/P/check").json()["errors"] == 0
        assert not has_errors(check(document_from_json(final)))
        print(
            f"{len(acked)} writes, {len(stale)} stale (409) in {elapsed:.1f}s;"
            f" verified in {time.monotonic() - verify_start:.1f}s"
        )
