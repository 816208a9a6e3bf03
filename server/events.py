"""Event streams of documents: every accepted revision pushed to every open editor.

    EventStreams        one per app: counts the open streams against the limit and tells
                        them to end at shutdown (`close`)
    stream_start(...)   where a stream starts: after the revision the client resumes from,
                        or after the latest one; or with a `reset` when it cannot replay
    document_events(…)  the events of one stream: `ready` (or `reset`), then each revision
                        after the start, in order, then every new one as it is committed

A stream follows the database, not this process: every `event_poll_s` it reads the
document's latest revision number (one primary-key lookup) and, when that moved, the new
revisions (metadata and operations, never the documents), so revisions written by another
server process on the same SQLite file arrive too. Event ids are revision numbers and each
stream keeps its own cursor, so every revision is sent once per stream, in order, with no
gap (`Storage.revisions_after` never crosses a gap).

On PostgreSQL the streams are woken instead: every accepted write, in whichever server
process, sends a notification (`NOTIFY`, server/storage_pg.py), the process's one change
feed hears it and `ChangeSignals` wakes the streams of that document, which then read the
new revisions from the database as above. The notification carries no revision, only the
wake-up, so a lost one costs latency, never an event: a woken stream still reads what is
after its cursor, and every `FEED_FALLBACK_S` it looks at the database unwoken.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from typing import Literal, Protocol

from fastapi.concurrency import run_in_threadpool
from fastapi.sse import ServerSentEvent

from .storage import DocumentKind, RevisionChange, Storage
from .wire import EventsReady, EventsReset, RevisionEvent

# The reconnection delay the stream asks of EventSource clients (milliseconds).
RETRY_MS = 1000
# One read of new revisions: at most this many, and no more once their operations pass
# this many bytes of JSON (but always one), so that a stream never holds much at once.
PAGE_REVISIONS = 64
PAGE_BYTES = 4 * 1024 * 1024
# With a change feed: how often a stream reads the latest revision without a wake-up.
FEED_FALLBACK_S = 5.0


class TooManyStreams(Exception):
    def __init__(self, limit: int) -> None:
        super().__init__(
            f"this server already has {limit} event streams open, its limit"
            " (max_event_streams); close one or try again later"
        )
        self.limit = limit


class Feed(Protocol):
    """A source of change notifications across processes (server/storage_pg.py)."""

    def add_listener(self, listener: Callable[[DocumentKind | None, str | None], None]) -> None: ...

    def start(self) -> None: ...

    def stop(self) -> None: ...


class ChangeSignals:
    """Wake-ups of the streams of each document, set from any thread: `notify(kind, name)`
    wakes that document's streams, `notify(None, None)` every stream."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._waiting: dict[tuple[str, str], set[tuple[asyncio.AbstractEventLoop, asyncio.Event]]]
        self._waiting = {}

    def subscribe(self, kind: DocumentKind, name: str) -> asyncio.Event:
        event = asyncio.Event()
        with self._lock:
            self._waiting.setdefault((kind, name), set()).add((asyncio.get_running_loop(), event))
        return event

    def unsubscribe(self, kind: DocumentKind, name: str, event: asyncio.Event) -> None:
        with self._lock:
            waiting = self._waiting.get((kind, name), set())
            waiting -= {entry for entry in waiting if entry[1] is event}
            if not waiting:
                self._waiting.pop((kind, name), None)

    def notify(self, kind: DocumentKind | None, name: str | None) -> None:
        with self._lock:
            if kind is None or name is None:
                woken = [entry for entries in self._waiting.values() for entry in entries]
            else:
                woken = list(self._waiting.get((kind, name), ()))
        for loop, event in woken:
            with contextlib.suppress(RuntimeError):  # a loop that has closed meanwhile
                loop.call_soon_threadsafe(event.set)


class EventStreams:
    """The open event streams of one app. `open` and `release` are called by the route
    (a dependency held for the whole response); `close` makes every stream end within
    one poll interval and refuses new ones (the app is shutting down). With a `feed`
    (PostgreSQL), the streams are woken by its notifications (`signals`); the feed starts
    with the first stream and stops at `close`."""

    def __init__(self, limit: int, feed: Feed | None = None) -> None:
        self.limit = limit
        self._open = 0
        self._lock = threading.Lock()
        self._closing = threading.Event()
        self._feed = feed
        self._feed_started = False
        self.signals: ChangeSignals | None = None
        if feed is not None:
            self.signals = ChangeSignals()
            feed.add_listener(self.signals.notify)

    @property
    def count(self) -> int:
        with self._lock:
            return self._open

    @property
    def closing(self) -> bool:
        return self._closing.is_set()

    def open(self) -> None:
        """Count one more stream; raises TooManyStreams at the limit."""
        with self._lock:
            if self._open >= self.limit:
                raise TooManyStreams(self.limit)
            self._open += 1
            start_feed = self._feed is not None and not self._feed_started
            self._feed_started = True
        if start_feed and self._feed is not None:
            self._feed.start()  # LISTEN before the stream reads where it starts

    def release(self) -> None:
        with self._lock:
            self._open -= 1

    def close(self) -> None:
        self._closing.set()
        with self._lock:
            stop_feed = self._feed is not None and self._feed_started
        if stop_feed and self._feed is not None:
            self._feed.stop()


@dataclass(frozen=True)
class StreamStart:
    kind: DocumentKind
    name: str
    after: int  # what the client asked for (the latest revision if it asked for nothing)
    latest: int  # the latest revision when the stream opened
    reset: Literal["replay_limit", "unknown_revision"] | None
    max_replay: int

    @property
    def cursor(self) -> int:
        """The revision the stream sends the revisions after."""
        return self.latest if self.reset else self.after


def stream_start(
    kind: DocumentKind, name: str, resume: int | None, latest: int, max_replay: int
) -> StreamStart:
    """Where a stream starts: after `resume` (Last-Event-ID or ?after), else after the
    latest revision; a `reset` when `resume` is beyond the latest revision or more than
    `max_replay` revisions behind it."""
    after = latest if resume is None else resume
    reset: Literal["replay_limit", "unknown_revision"] | None = None
    if after > latest:
        reset = "unknown_revision"
    elif latest - after > max_replay:
        reset = "replay_limit"
    return StreamStart(kind, name, after, latest, reset, max_replay)


def revision_event(change: RevisionChange) -> RevisionEvent:
    m = change.meta
    return RevisionEvent(
        name=m.name,
        kind=m.kind,
        revision=m.revision,
        created_at=m.created_at,
        change=m.change,
        author=m.author,
        comment=m.comment,
        operations=change.operations,
        operation_count=m.operation_count,
        restored_from=m.restored_from,
    )


def _first_event(start: StreamStart) -> ServerSentEvent:
    if start.reset is not None:
        reset = EventsReset(
            name=start.name,
            kind=start.kind,
            after=start.after,
            latest_revision=start.latest,
            reason=start.reset,
            max_replay=start.max_replay,
        )
        return ServerSentEvent(data=reset, event="reset", id=str(start.latest), retry=RETRY_MS)
    ready = EventsReady(
        name=start.name, kind=start.kind, after=start.after, latest_revision=start.latest
    )
    return ServerSentEvent(data=ready, event="ready", id=str(start.after), retry=RETRY_MS)


async def document_events(
    storage: Storage,
    streams: EventStreams,
    start: StreamStart,
    *,
    poll_s: float,
    heartbeat_s: float,
    is_disconnected: Callable[[], Awaitable[bool]],
) -> AsyncIterator[ServerSentEvent]:
    """The events of one stream, until the client goes away or the app shuts down."""
    kind, name = start.kind, start.name
    signals = streams.signals
    wake = signals.subscribe(kind, name) if signals is not None else None
    try:
        async for event in _events(storage, streams, start, poll_s, heartbeat_s, wake):
            if event is not None:
                yield event
            elif await is_disconnected():
                return
    finally:
        if signals is not None and wake is not None:
            signals.unsubscribe(kind, name, wake)


async def _events(
    storage: Storage,
    streams: EventStreams,
    start: StreamStart,
    poll_s: float,
    heartbeat_s: float,
    wake: asyncio.Event | None,
) -> AsyncIterator[ServerSentEvent | None]:
    """The events of `document_events`, with None after each wait (the caller looks
    whether the client is still there)."""
    kind, name = start.kind, start.name
    loop = asyncio.get_running_loop()
    yield _first_event(start)
    cursor, known = start.cursor, start.latest
    quiet_since = loop.time()
    last_read = -FEED_FALLBACK_S  # the first wait reads: a write just before subscribing
    while not streams.closing:
        while cursor < known and not streams.closing:
            page = await run_in_threadpool(
                storage.revisions_after,
                kind,
                name,
                cursor,
                limit=PAGE_REVISIONS,
                max_bytes=PAGE_BYTES,
            )
            if not page:
                break
            for change in page:
                yield ServerSentEvent(
                    data=revision_event(change), event="revision", id=str(change.meta.revision)
                )
                cursor = change.meta.revision
            quiet_since = loop.time()
        if loop.time() - quiet_since >= heartbeat_s:
            yield ServerSentEvent(comment="heartbeat")
            quiet_since = loop.time()
        if wake is None:
            await asyncio.sleep(poll_s)
        else:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(wake.wait(), poll_s)
        yield None
        if streams.closing:
            return
        if wake is None or wake.is_set() or loop.time() - last_read >= FEED_FALLBACK_S:
            if wake is not None:
                wake.clear()  # before the read: a change after it wakes the stream again
            last_read = loop.time()
            known = await run_in_threadpool(storage.latest_revision, kind, name)
