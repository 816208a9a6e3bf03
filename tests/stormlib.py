"""The write storm of issue 16 on two server processes sharing one database: writers on
each process, an editor's event stream on each, and what must hold afterwards.

    storm(servers, writers_each, ops_each, kill=None) -> Storm
    verify(storm, http)     every acknowledged operation in the history (at its revision)
                            and in the final document, revisions gap-free, each live
                            stream's events exactly the revisions after its start, in order

Each operation adds a variable with a name of its own (`w<writer>_<k>`), so that the final
document shows every acknowledged one. The writers ask for the answer as a diff
(docs/api.md, "Large documents"): they do not draw the document, so the server's work per
write is the edit, its check and its commit, not the whole document sent back each time.
A writer sends its operation on the revision it believes latest and, on 409, again on the
`current_revision` the refusal names, until it is accepted; a writer whose server is gone
stops (its last operation unacknowledged).
`kill=(server, after_acks)` sends SIGKILL to that server once that many operations were
acknowledged. Used by tests/test_api_storm.py and bench/write_storm_db.py.
"""

from __future__ import annotations

import json
import random
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import httpx
from serverlib import ServerProcess, make_valid_program

from blocks import parse_operations

TIMEOUT = httpx.Timeout(120.0)


@dataclass
class Subscriber:
    """An editor's event stream on one server, from revision `after` on."""

    url: str
    program: str
    after: int
    events: list[tuple[int, list[dict[str, Any]] | None]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    until: int | None = None  # stop once this revision arrived
    stop: threading.Event = field(default_factory=threading.Event)
    ready: threading.Event = field(default_factory=threading.Event)
    thread: threading.Thread | None = None

    def start(self) -> None:
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.ready.wait(60), f"the stream on {self.url} did not open: {self.problems}"

    def _run(self) -> None:
        try:
            with (
                httpx.Client(base_url=self.url, timeout=TIMEOUT) as http,
                http.stream(
                    "GET", f"/api/programs/{self.program}/events", params={"after": self.after}
                ) as response,
            ):
                if response.status_code != 200:
                    self.problems.append(f"events: {response.status_code}")
                    return
                for event, data in _sse(response.iter_lines()):
                    if event == "ready":
                        self.ready.set()
                    elif event == "revision":
                        self.events.append((data["revision"], data["operations"]))
                        if self.until is not None and data["revision"] >= self.until:
                            return
                    elif event is not None:
                        self.problems.append(f"unexpected event {event}: {data}")
                    if self.stop.is_set():
                        return
        except httpx.HTTPError as exc:
            if not self.stop.is_set():
                self.problems.append(f"stream broke: {exc!r}")
        finally:
            self.ready.set()

    def join(self, timeout: float) -> None:
        assert self.thread is not None
        self.thread.join(timeout)


def _sse(lines: Iterator[str]) -> Iterator[tuple[str | None, Any]]:
    event: str | None = None
    data: list[str] = []
    for line in lines:
        if line == "":
            if data or event:
                yield event, json.loads("\n".join(data)) if data else None
            event, data = None, []
        elif line.startswith("event:"):
            event = line[6:].strip()
        elif line.startswith("data:"):
            data.append(line[5:].strip())


@dataclass
class Storm:
    program: str
    start_revision: int
    acked: dict[int, tuple[str, list[dict[str, Any]]]]  # revision -> (variable, operations)
    unacked: list[str]  # variables whose write's answer never came (the server died)
    stale: int
    elapsed_s: float
    problems: list[str]
    subscribers: dict[str, Subscriber]

    @property
    def ops_per_s(self) -> float:
        return len(self.acked) / self.elapsed_s if self.elapsed_s else 0.0


def prepare(url: str, program: str) -> int:
    """The program the storm writes to; its revision."""
    with httpx.Client(base_url=url, timeout=TIMEOUT) as http:
        return int(make_valid_program(http, program)["revision"])


def storm(
    servers: dict[str, ServerProcess],
    writers_each: int,
    ops_each: int,
    *,
    program: str = "P",
    kill: tuple[str, int] | None = None,
) -> Storm:
    first = next(iter(servers.values()))
    start = prepare(first.url, program)
    subscribers = {label: Subscriber(s.url, program, start) for label, s in servers.items()}
    for sub in subscribers.values():
        sub.start()
    acked: dict[int, tuple[str, list[dict[str, Any]]]] = {}
    unacked: list[str] = []
    problems: list[str] = []
    stale = [0]
    lock = threading.Lock()
    total = writers_each * len(servers)
    barrier = threading.Barrier(total)

    def writer(label: str, i: int) -> None:
        rng = random.Random(i)
        base = start
        with httpx.Client(base_url=servers[label].url, timeout=TIMEOUT) as http:
            barrier.wait()
            for k in range(ops_each):
                name = f"w{i}_{k}"
                ops = [{"op": "add_variable", "view": "df1", "type": "REAL", "name": name}]
                attempt = 0
                while True:
                    body = {
                        "base_revision": base,
                        "operations": ops,
                        "author": f"w{i}",
                        "answer": "diff",  # a writer that does not draw the document
                    }
                    try:
                        r = http.post(f"/api/programs/{program}/operations", json=body)
                    except httpx.HTTPError:
                        with lock:
                            unacked.append(name)
                        return  # the server is gone: this write was not acknowledged
                    if r.status_code == 200:
                        revision = int(r.json()["revision"])
                        with lock:
                            if revision != base + 1:
                                problems.append(f"{name}: ack {revision} on base {base}")
                            if revision in acked:
                                problems.append(f"revision {revision} acknowledged twice")
                            acked[revision] = (name, ops)
                            if kill is not None and len(acked) == kill[1]:
                                servers[kill[0]].kill()
                        base = revision
                        break
                    if r.status_code == 409:
                        err = r.json()["error"]
                        if err["code"] != "stale_revision" or err["current_revision"] <= base:
                            with lock:
                                problems.append(f"bad 409 on base {base}: {err}")
                            return
                        with lock:
                            stale[0] += 1
                        base = int(err["current_revision"])
                        attempt += 1
                        time.sleep(rng.uniform(0, min(0.05, 0.002 * 2**attempt)))
                        continue
                    with lock:
                        problems.append(f"{name}: {r.status_code} {r.text[:300]}")
                    return

    labels = [label for label in servers for _ in range(writers_each)]
    threads = [threading.Thread(target=writer, args=(label, i)) for i, label in enumerate(labels)]
    started = time.monotonic()
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=600)
    elapsed = time.monotonic() - started
    if kill is not None:
        subscribers[kill[0]].stop.set()  # its server is gone
    return Storm(program, start, acked, unacked, stale[0], elapsed, problems, subscribers)


def _names(value: Any) -> set[str]:
    """Every `name` in a document (JSON), at any depth."""
    found: set[str] = set()
    if isinstance(value, dict):
        for key, v in value.items():
            if key == "name" and isinstance(v, str):
                found.add(v)
            found |= _names(v)
    elif isinstance(value, list):
        for v in value:
            found |= _names(v)
    return found


def verify(result: Storm, url: str, *, dead: str | None = None) -> int:
    """Everything that must hold after a storm, read through the server at `url`; the
    final revision."""
    assert result.problems == [], result.problems[:10]
    program = result.program
    with httpx.Client(base_url=url, timeout=TIMEOUT) as http:
        latest = http.get(f"/api/programs/{program}").json()
        final = int(latest["revision"])
        acked = result.acked
        # gap-free: every revision 1..final is in the history, once
        history = http.get(f"/api/programs/{program}/revisions").json()
        assert [h["revision"] for h in history] == list(range(1, final + 1))
        # the acknowledged writes are revisions start+1.. with at most the unacknowledged
        # ones in flight among them (a write the dying server committed but never answered)
        extra = set(range(result.start_revision + 1, final + 1)) - set(acked)
        assert len(extra) <= len(result.unacked), (sorted(extra), result.unacked)
        assert set(acked) <= set(range(result.start_revision + 1, final + 1))
        by_revision = {h["revision"]: h for h in history}
        for revision, (name, _) in acked.items():
            assert by_revision[revision]["author"] == f"w{name[1:].split('_')[0]}", revision
        # every acknowledged operation, as sent, at its revision (read in pages of events)
        stored = _operations_of(http, program, result.start_revision)
        for revision, (_, ops) in acked.items():
            sent = [op.model_dump(mode="json") for op in parse_operations(ops)]
            assert stored[revision] == sent, revision
        names = _names(latest["document"])
        missing = [name for name, _ in acked.values() if name not in names]
        assert missing == [], f"acknowledged but not in the final document: {missing[:10]}"
    for label, sub in result.subscribers.items():
        if label == dead:
            continue
        deadline = time.monotonic() + 120
        while (not sub.events or sub.events[-1][0] < final) and time.monotonic() < deadline:
            assert sub.thread is not None and sub.thread.is_alive(), (label, sub.problems)
            time.sleep(0.05)
        time.sleep(0.3)  # an event after the final revision would be a duplicate: let it come
        sub.stop.set()
        assert sub.problems == [], (label, sub.problems)
        ids = [revision for revision, _ in sub.events]
        expected = list(range(result.start_revision + 1, final + 1))
        assert ids == expected, f"{label}: {len(ids)} events, expected {len(expected)}"
        for revision, ops in sub.events:
            assert ops == stored[revision], (label, revision)
    return final


def _operations_of(http: httpx.Client, program: str, after: int) -> dict[int, Any]:
    """The stored operations of every revision after `after`, by one event stream that
    replays them (each revision's operations without its document; the servers allow a
    replay of the whole storm, SERVER_ENV)."""
    out: dict[int, Any] = {}
    latest = int(http.get(f"/api/programs/{program}").json()["revision"])
    if latest <= after:
        return out
    with http.stream("GET", f"/api/programs/{program}/events", params={"after": after}) as r:
        for event, data in _sse(r.iter_lines()):
            assert event in ("ready", "revision"), (event, data)
            if event == "revision":
                out[data["revision"]] = data["operations"]
                if data["revision"] >= latest:
                    break
    return out


# The storm's servers replay a whole storm to a stream that asks (verify reads them so)
SERVER_ENV = {"DUALFLOW_MAX_EVENT_REPLAY": "100000"}


def start_servers(
    db: Any, log_dir: Any, labels: tuple[str, ...] = ("A", "B")
) -> dict[str, ServerProcess]:
    servers: dict[str, ServerProcess] = {}
    try:
        for label in labels:  # started side by side, then waited for
            servers[label] = ServerProcess(
                db, log=log_dir / f"{label}.log", env=SERVER_ENV, wait=False
            )
        for server in servers.values():
            server.wait_ready(timeout_s=60.0)
    except BaseException:
        for s in servers.values():
            s.stop()
        raise
    return servers
