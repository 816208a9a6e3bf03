"""A bounded pool for the CPU-heavy work of requests: checking, generating code, drawing,
preparing a run (docs/api.md "Bounds").

    pool = CpuPool(workers=2, queue=8)      # one per app (app.state.cpu_pool)
    CpuSlot                                 # a route dependency: holds a worker for the
                                            # request's handler, or refuses it

At most `workers` such requests run at once and at most `queue` more wait for one; a
request beyond that is refused at once with 503 `server_busy`, before
any work is done. Reads (documents, revisions, runs' states) never wait here, so they stay
fast while a storm of generate requests is refused or queued.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from typing import Annotated, Any

from fastapi import Depends, Request

from .errors import ApiError


class Busy(Exception):
    pass


class CpuPool:
    def __init__(self, workers: int, queue: int) -> None:
        self.workers = workers
        self.queue = queue
        self._lock = threading.Lock()
        self._admitted = 0  # running + waiting
        self._running = threading.Semaphore(workers)

    @property
    def admitted(self) -> int:
        with self._lock:
            return self._admitted

    def admit(self) -> None:
        with self._lock:
            if self._admitted >= self.workers + self.queue:
                raise Busy(
                    f"{self.workers} CPU-heavy requests are running and {self.queue} waiting,"
                    " this server's limit (cpu_workers, cpu_queue); retry in a moment"
                )
            self._admitted += 1

    def acquire(self) -> None:
        self._running.acquire()

    def release(self, *, acquired: bool) -> None:
        if acquired:
            self._running.release()
        with self._lock:
            self._admitted -= 1


def _cpu_slot(request: Request) -> Iterator[None]:
    """Admit the request (or refuse it), then wait for a worker; a sync dependency, so
    the wait happens on a thread, never on the event loop."""
    pool: CpuPool = request.app.state.cpu_pool
    try:
        pool.admit()
    except Busy as exc:
        raise ApiError(503, "server_busy", str(exc), rule="cpu_queue") from None
    acquired = False
    try:
        pool.acquire()
        acquired = True
        yield
    finally:
        pool.release(acquired=acquired)


CpuSlot = Annotated[None, Depends(_cpu_slot)]


def busy_responses() -> dict[int | str, dict[str, Any]]:
    """The OpenAPI entry of the refusal, for the routes that take a CpuSlot."""
    from .wire import ErrorBody

    return {503: {"model": ErrorBody, "description": "Too many CPU-heavy requests (server_busy)"}}
