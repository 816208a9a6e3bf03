"""GET /api/programs/{name}/events: every accepted revision pushed to the open streams.

Real parts only: the app served by uvicorn on a free 127.0.0.1 port (in a thread, or as
`python -m server.cli_serve serve` processes sharing one SQLite file) and httpx reading the
stream as it comes. Every wait is on an event arriving, with a generous read deadline.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest
from fastapi import FastAPI
from serverlib import ServerProcess, error_of, free_port, settings

from server.app import create_app
from server.serving import Server, server_for

# The tests of one server run on SQLite and PostgreSQL (docs/testing.md, "Both
# databases"): on PostgreSQL the streams are woken by the database's notifications instead
# of polling it. Two processes on PostgreSQL: tests/test_api_storm.py.
both = pytest.mark.usefixtures("both_databases")

DEADLINE_S = 60.0  # the machine may be loaded: a deadline, never a measure
TIMEOUT = httpx.Timeout(DEADLINE_S)


# --------------------------------------------------------------------------------------
# A live app and a stream reader


@dataclass
class Live:
    app: FastAPI
    server: Server
    url: str


@contextmanager
def live_app(tmp_path: Path, **overrides: Any) -> Iterator[Live]:
    """The app on a real uvicorn server in a thread; stopped as `dualflow serve` stops."""
    port = free_port()  # the app's own port: its Host check (server/guard.py) names it
    app = create_app(settings(tmp_path, port=port, **overrides))
    server = server_for(app, host="127.0.0.1", port=port)
    thread = threading.Thread(target=server.run, name="uvicorn-test", daemon=True)
    thread.start()
    deadline = time.monotonic() + DEADLINE_S
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "the server did not start"
        time.sleep(0.02)
    try:
        yield Live(app, server, f"http://127.0.0.1:{port}")
    finally:
        server.should_exit = True
        thread.join(DEADLINE_S)
        assert not thread.is_alive(), "the server did not stop"


@dataclass
class Event:
    event: str | None
    id: str | None
    data: Any


@dataclass
class Stream:
    """The events of one SSE response, parsed as they arrive (each read waits at most the
    client's read timeout)."""

    response: httpx.Response
    comments: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._lines = self.response.iter_lines()

    def next(self) -> Event:
        name: str | None = None
        ident: str | None = None
        data: list[str] = []
        for line in self._lines:
            if line == "":
                if name is None and ident is None and not data:
                    continue  # the end of a comment block
                return Event(name, ident, json.loads("\n".join(data)) if data else None)
            if line.startswith(":"):
                self.comments.append(line[1:].strip())
                continue
            key, _, value = line.partition(":")
            value = value[1:] if value.startswith(" ") else value
            if key == "event":
                name = value
            elif key == "id":
                ident = value
            elif key == "data":
                data.append(value)
        raise EOFError("the stream ended")

    def next_comment(self) -> str:
        """The next comment line (a heartbeat), skipping the lines before it."""
        for line in self._lines:
            if line.startswith(":"):
                return line[1:].strip()
        raise EOFError("the stream ended")

    def revisions(self, count: int) -> list[Event]:
        out = [self.next() for _ in range(count)]
        assert [e.event for e in out] == ["revision"] * count, out
        return out

    def ended(self) -> bool:
        try:
            event = self.next()
        except EOFError:
            return True
        raise AssertionError(f"an event after the end: {event}")


@contextmanager
def stream(
    http: httpx.Client, path: str, *, headers: dict[str, str] | None = None, **params: Any
) -> Iterator[Stream]:
    with http.stream("GET", path, headers=headers, params=params or None) as response:
        assert response.status_code == 200, response.read()
        assert response.headers["content-type"].startswith("text/event-stream")
        yield Stream(response)


def _box(x: float) -> list[dict[str, Any]]:
    return [{"op": "set_box", "view": "cf2", "element": "s3", "box": {"x": x, "y": 0.0}}]


def _write(http: httpx.Client, x: float, **extra: Any) -> dict[str, Any]:
    """One operation on the latest revision of P, retried on 409 until it is accepted."""
    base = http.get("/api/programs/P").json()["revision"]
    while True:
        body = {"base_revision": base, "operations": _box(x), **extra}
        r = http.post("/api/programs/P/operations", json=body)
        if r.status_code == 200:
            result: dict[str, Any] = r.json()
            return result
        assert r.status_code == 409, r.text
        base = error_of(r)["current_revision"]


def _ready(s: Stream, after: int, latest: int) -> None:
    first = s.next()
    assert (first.event, first.id) == ("ready", str(after)), first
    assert first.data == {"name": "P", "kind": "program", "after": after, "latest_revision": latest}


# --------------------------------------------------------------------------------------
# One server


@both
def test_an_applied_operation_arrives_as_its_revision(tmp_path: Path) -> None:
    with live_app(tmp_path) as live, httpx.Client(base_url=live.url, timeout=TIMEOUT) as http:
        assert http.post("/api/programs", json={"name": "P"}).status_code == 201
        with stream(http, "/api/programs/P/events") as s:
            _ready(s, after=1, latest=1)  # without a resumption point: after the latest
            written = _write(http, 40.0, author="ann", comment="move the start")
            (event,) = s.revisions(1)
            stored = http.get("/api/programs/P", params={"revision": 2}).json()
            assert event.id == "2" == str(written["revision"])
            assert event.data == {
                "name": "P",
                "kind": "program",
                "revision": 2,
                "created_at": written["info"]["created_at"],
                "change": "operations",
                "author": "ann",
                "comment": "move the start",
                "operations": stored["operations"],
                "operation_count": 1,
                "restored_from": None,
            }
            assert event.data["operations"][0]["box"]["x"] == 40.0
            # revisions made without operations: operations null, restored_from kept
            r = http.post("/api/programs/P/revisions/1/restore", json={"base_revision": 2})
            assert r.status_code == 200, r.text
            doc = http.get("/api/programs/P").json()["document"]
            r = http.put("/api/programs/P", json={"base_revision": 3, "document": doc})
            assert r.status_code == 200, r.text
            restore, imported = s.revisions(2)
            assert (restore.id, restore.data["change"]) == ("3", "restore")
            assert (restore.data["operations"], restore.data["restored_from"]) == (None, 1)
            assert (imported.id, imported.data["change"]) == ("4", "import")
            assert imported.data["operations"] is None
            assert imported.data["operation_count"] == 0


@both
def test_a_large_documents_diagnostics_arrive_after_its_revision(tmp_path: Path) -> None:
    # every document is "large" here: its edits are answered before it is checked
    # (docs/api.md, "Large documents"), and the check's result follows on the stream
    with (
        live_app(tmp_path, inline_check_max_bytes=0) as live,
        httpx.Client(base_url=live.url, timeout=TIMEOUT) as http,
    ):
        assert http.post("/api/programs", json={"name": "P"}).status_code == 201
        with stream(http, "/api/programs/P/events") as s:
            _ready(s, after=1, latest=1)
            written = _write(http, 40.0, answer="diff")
            assert (written["diagnostics_status"], written["diagnostics"]) == ("pending", [])
            (revision,) = s.revisions(1)
            event = s.next()
            assert (event.event, event.id) == ("diagnostics", None)
            assert event.data["revision"] == 2 == int(revision.id)
            check = http.get("/api/programs/P/check", params={"revision": 2}).json()
            assert event.data == check and check["diagnostics"]  # the empty program's


@both
def test_resume_replays_the_revisions_after_the_last_event_id_in_order(tmp_path: Path) -> None:
    with live_app(tmp_path) as live, httpx.Client(base_url=live.url, timeout=TIMEOUT) as http:
        http.post("/api/programs", json={"name": "P"})
        for i in range(5):
            _write(http, float(i))  # revisions 2..6
        with stream(http, "/api/programs/P/events", headers={"Last-Event-ID": "2"}) as s:
            _ready(s, after=2, latest=6)
            replayed = s.revisions(4)
            assert [e.id for e in replayed] == ["3", "4", "5", "6"]
            assert [e.data["operations"][0]["box"]["x"] for e in replayed] == [1.0, 2.0, 3.0, 4.0]
            _write(http, 99.0)
            (new,) = s.revisions(1)
            assert new.id == "7" and new.data["operations"][0]["box"]["x"] == 99.0
        with stream(http, "/api/programs/P/events", after=4) as s:
            _ready(s, after=4, latest=7)
            assert [e.id for e in s.revisions(3)] == ["5", "6", "7"]
        # what an EventSource sends when it reconnects: the header wins over the URL's after
        headers = {"Last-Event-ID": "5"}
        with stream(http, "/api/programs/P/events", headers=headers, after=1) as s:
            _ready(s, after=5, latest=7)
            assert [e.id for e in s.revisions(2)] == ["6", "7"]
        with stream(http, "/api/programs/P/events", headers={"Last-Event-ID": ""}, after=0) as s:
            _ready(s, after=0, latest=7)  # an empty Last-Event-ID is none
            everything = s.revisions(7)
            assert [e.id for e in everything] == [str(n) for n in range(1, 8)]
            assert everything[0].data["change"] == "create"
            _write(http, 100.0)
            assert [e.id for e in s.revisions(1)] == ["8"]


@both
def test_a_replay_past_the_limit_is_a_reset_to_the_latest_revision(tmp_path: Path) -> None:
    with (
        live_app(tmp_path, max_event_replay=3) as live,
        httpx.Client(base_url=live.url, timeout=TIMEOUT) as http,
    ):
        http.post("/api/programs", json={"name": "P"})
        for i in range(5):
            _write(http, float(i))  # latest: 6
        with stream(http, "/api/programs/P/events", after=3) as s:  # 3 to replay: allowed
            _ready(s, after=3, latest=6)
            assert [e.id for e in s.revisions(3)] == ["4", "5", "6"]
        with stream(http, "/api/programs/P/events", headers={"Last-Event-ID": "2"}) as s:
            reset = s.next()
            assert (reset.event, reset.id) == ("reset", "6")
            assert reset.data == {
                "name": "P",
                "kind": "program",
                "after": 2,
                "latest_revision": 6,
                "reason": "replay_limit",
                "max_replay": 3,
            }
            _write(http, 7.0)  # then it follows from the latest revision
            assert [e.id for e in s.revisions(1)] == ["7"]
        with stream(http, "/api/programs/P/events", after=40) as s:
            reset = s.next()
            assert (reset.event, reset.id) == ("reset", "7")
            assert reset.data["reason"] == "unknown_revision"
            assert reset.data["after"] == 40


@both
def test_a_hundred_interleaved_writes_arrive_once_each_in_order(tmp_path: Path) -> None:
    with live_app(tmp_path) as live, httpx.Client(base_url=live.url, timeout=TIMEOUT) as http:
        http.post("/api/programs", json={"name": "P"})
        base = 1
        accepted: list[int] = []
        lock = threading.Lock()
        failures: list[BaseException] = []

        def writer(k: int) -> None:
            try:
                with httpx.Client(base_url=live.url, timeout=TIMEOUT) as own:
                    for i in range(50):
                        revision = _write(own, float(k * 1000 + i))["revision"]
                        with lock:
                            accepted.append(revision)
            except BaseException as exc:  # reported by the main thread
                failures.append(exc)

        with stream(http, "/api/programs/P/events") as s:
            _ready(s, after=base, latest=base)
            writers = [threading.Thread(target=writer, args=(k,)) for k in (1, 2)]
            for w in writers:
                w.start()
            events = s.revisions(100)
            for w in writers:
                w.join(DEADLINE_S)
        assert failures == []
        assert sorted(accepted) == list(range(base + 1, base + 101))
        assert [int(e.id or 0) for e in events] == list(range(base + 1, base + 101))
        assert [e.data["revision"] for e in events] == list(range(base + 1, base + 101))
        xs = sorted(e.data["operations"][0]["box"]["x"] for e in events)
        assert xs == sorted(float(k * 1000 + i) for k in (1, 2) for i in range(50))
        latest = http.get("/api/programs/P").json()["revision"]
        assert latest == base + 100


@both
def test_heartbeats_keep_an_idle_stream_open(tmp_path: Path) -> None:
    with (
        live_app(tmp_path, event_heartbeat_s=0.2) as live,
        httpx.Client(base_url=live.url, timeout=TIMEOUT) as http,
    ):
        http.post("/api/programs", json={"name": "P"})
        with stream(http, "/api/programs/P/events") as s:
            _ready(s, after=1, latest=1)
            assert s.next_comment() == "heartbeat"
            _write(http, 1.0)
            assert [e.id for e in s.revisions(1)] == ["2"]  # still following


@both
def test_a_library_has_its_stream_too(tmp_path: Path) -> None:
    with live_app(tmp_path) as live, httpx.Client(base_url=live.url, timeout=TIMEOUT) as http:
        assert http.post("/api/libraries", json={"name": "L"}).status_code == 201
        with stream(http, "/api/libraries/L/events", after=0) as s:
            ready = s.next()
            assert (ready.event, ready.data["kind"], ready.data["latest_revision"]) == (
                "ready",
                "library",
                1,
            )
            (created,) = s.revisions(1)
            assert (created.id, created.data["name"]) == ("1", "L")
            assert created.data["change"] == "create"
        r = http.get("/api/libraries/std/events")  # shipped: never changes, not stored
        assert (r.status_code, error_of(r)["code"]) == (404, "not_found")


@both
def test_refusals_come_before_the_stream(tmp_path: Path) -> None:
    with live_app(tmp_path) as live, httpx.Client(base_url=live.url, timeout=TIMEOUT) as http:
        http.post("/api/programs", json={"name": "P"})
        r = http.get("/api/programs/Ghost/events")
        err = error_of(r)
        assert (r.status_code, err["code"], err["element"], err["rule"]) == (
            404,
            "not_found",
            "Ghost",
            "program",
        )
        assert r.headers["content-type"] == "application/json"
        for bad in ("abc", "-1", "1.5", "7x", "+3", str(2**53 + 1), "1" * 40):
            r = http.get("/api/programs/P/events", headers={"Last-Event-ID": bad})
            err = error_of(r)
            assert (r.status_code, err["code"], err["element"]) == (
                422,
                "invalid_request",
                "header/last-event-id",
            ), bad
        for bad in ("abc", "-1", "2.5"):
            r = http.get("/api/programs/P/events", params={"after": bad})
            err = error_of(r)
            assert (r.status_code, err["code"], err["element"]) == (
                422,
                "invalid_request",
                "query/after",
            ), bad
        # a bad resumption point on an unknown program: the request is refused first
        r = http.get("/api/programs/Ghost/events", headers={"Last-Event-ID": "x"})
        assert r.status_code == 422
        assert live.app.state.event_streams.count == 0


@both
def test_the_stream_limit_refuses_one_more_with_its_error(tmp_path: Path) -> None:
    with (
        live_app(tmp_path, max_event_streams=2) as live,
        httpx.Client(base_url=live.url, timeout=TIMEOUT) as http,
    ):
        http.post("/api/programs", json={"name": "P"})
        with stream(http, "/api/programs/P/events") as first:
            _ready(first, after=1, latest=1)
            with (
                httpx.Client(base_url=live.url, timeout=TIMEOUT) as other,
                stream(other, "/api/programs/P/events") as second,
            ):
                _ready(second, after=1, latest=1)
                r = http.get("/api/programs/P/events")
                err = error_of(r)
                assert (r.status_code, err["code"], err["rule"]) == (
                    429,
                    "too_many_streams",
                    "max_event_streams",
                )
                assert "2 event streams" in err["message"]
                assert "max_event_streams" in err["message"]
            # the second stream's place is freed once the server sees it gone
            deadline = time.monotonic() + DEADLINE_S
            while True:
                with http.stream("GET", "/api/programs/P/events") as third:
                    if third.status_code == 200:
                        _ready(Stream(third), after=1, latest=1)
                        break
                    assert third.status_code == 429, third.read()
                assert time.monotonic() < deadline, "the closed stream kept its place"
                time.sleep(0.05)
            _write(http, 5.0)
            assert [e.id for e in first.revisions(1)] == ["2"]


@both
def test_open_streams_end_when_the_server_shuts_down(tmp_path: Path) -> None:
    with live_app(tmp_path) as live, httpx.Client(base_url=live.url, timeout=TIMEOUT) as http:
        http.post("/api/programs", json={"name": "P"})
        with stream(http, "/api/programs/P/events") as s:
            _ready(s, after=1, latest=1)
            assert live.app.state.event_streams.count == 1
            live.server.should_exit = True  # as SIGTERM does
            assert s.ended()
        assert live.app.state.event_streams.closing


# --------------------------------------------------------------------------------------
# Two server processes on one SQLite file (on PostgreSQL: tests/test_api_storm.py)


def test_a_stream_on_one_process_sees_the_writes_through_another(tmp_path: Path) -> None:
    db = tmp_path / "shared.db"
    a = ServerProcess(db, log=tmp_path / "a.log")
    try:
        b = ServerProcess(db, log=tmp_path / "b.log")
        try:
            with (
                httpx.Client(base_url=a.url, timeout=TIMEOUT) as on_a,
                httpx.Client(base_url=b.url, timeout=TIMEOUT) as on_b,
            ):
                assert on_b.post("/api/programs", json={"name": "P"}).status_code == 201
                with stream(on_a, "/api/programs/P/events") as s:
                    _ready(s, after=1, latest=1)
                    written = _write(on_b, 12.0, author="bob")
                    (event,) = s.revisions(1)
                    assert event.id == str(written["revision"]) == "2"
                    assert event.data["author"] == "bob"
                    assert event.data["operations"][0]["box"]["x"] == 12.0
                    for i in range(3):  # both write, A's stream sees each once, in order
                        _write(on_a if i % 2 else on_b, float(i))
                    assert [e.id for e in s.revisions(3)] == ["3", "4", "5"]
                    a.stop()  # SIGTERM with the stream open: it ends, the server exits
                    assert s.ended()
        finally:
            b.stop()
    finally:
        a.stop()
    assert a.proc.returncode != -9, "the server had to be killed"
    assert "graceful shutdown exceeded" not in (tmp_path / "a.log").read_text()


@pytest.mark.parametrize("value", ["0", "12"])
def test_the_limits_come_from_the_environment(value: str) -> None:
    from server.settings import Settings

    env = {"DUALFLOW_MAX_EVENT_STREAMS": value, "DUALFLOW_MAX_EVENT_REPLAY": "7"}
    if value == "0":
        with pytest.raises(ValueError):
            Settings.from_env(env)
        return
    s = Settings.from_env(env)
    assert (s.max_event_streams, s.max_event_replay) == (12, 7)
