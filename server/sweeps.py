"""Sweeps as background jobs (docs/sweeps.md "API"): one sweep runs at a time, in a
thread of the server that drives the local engine's process pool (the runs themselves
are in the pool's processes, never in the server's); its progress as events; cancelling
terminates the pool's processes and waits for them. At most `max_sweeps` are kept,
the oldest finished ones dropped first."""

from __future__ import annotations

import shutil
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from codegen.sweeps import LocalEngine, Prepared, execute, summary, write_all

State = Literal["running", "done", "cancelled", "error"]
TERMINAL = ("done", "cancelled", "error")


class SweepBusy(Exception):
    """A sweep is running already (429)."""


@dataclass
class SweepEvent:
    id: int
    event: str
    data: dict[str, Any]


@dataclass
class SweepJob:
    id: str
    prep: Prepared
    out: Path
    state: State = "running"
    done: int = 0
    started: float = field(default_factory=time.time)
    finished: float | None = None
    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] | None = None
    meta: dict[str, Any] | None = None
    error: str | None = None
    events: list[SweepEvent] = field(default_factory=list)
    cancel: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)
    thread: threading.Thread | None = None
    engine: LocalEngine | None = None

    @property
    def total(self) -> int:
        return len(self.prep.points)

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            return {
                "id": self.id,
                "name": self.prep.sweep.name,
                "state": self.state,
                "runs": self.total,
                "done": self.done,
                "started": self.started,
                "finished": self.finished,
                "axes": [a.path for a in self.prep.sweep.axes],
                "summary": self.summary,
                "meta": self.meta,
                "error": self.error,
            }

    def emit(self, event: str, data: dict[str, Any]) -> None:
        with self.lock:
            self.events.append(SweepEvent(len(self.events) + 1, event, data))

    def events_after(self, last: int) -> list[SweepEvent]:
        with self.lock:
            return self.events[last:]


class SweepManager:
    def __init__(self, *, workers: int = 0, keep: int = 16) -> None:
        self.workers = workers or None
        self.keep = keep
        self._jobs: dict[str, SweepJob] = {}
        self._lock = threading.Lock()
        self._root = Path(tempfile.mkdtemp(prefix="dualflow-sweeps-"))

    def get(self, sweep_id: str) -> SweepJob | None:
        with self._lock:
            return self._jobs.get(sweep_id)

    def running(self) -> bool:
        with self._lock:
            return any(j.state == "running" for j in self._jobs.values())

    def submit(self, prep: Prepared) -> SweepJob:
        """Start a prepared sweep (its directories are the job's from now on)."""
        with self._lock:
            if any(j.state == "running" for j in self._jobs.values()):
                raise SweepBusy("a sweep is running; cancel it or wait for it")
            done = [j for j in self._jobs.values() if j.state in TERMINAL]
            while len(self._jobs) >= self.keep and done:
                old = done.pop(0)
                del self._jobs[old.id]
                shutil.rmtree(old.out, ignore_errors=True)
            sid = f"s{uuid.uuid4().hex[:12]}"
            job = SweepJob(sid, prep, self._root / sid)
            job.engine = LocalEngine(self.workers)
            self._jobs[sid] = job
        job.thread = threading.Thread(target=self._run, args=(job,), daemon=True)
        job.thread.start()
        return job

    def _run(self, job: SweepJob) -> None:
        def progress(done: int, total: int) -> None:
            with job.lock:
                job.done = done
            job.emit("progress", {"done": done, "runs": total})

        def on_rows(rows: list[dict[str, Any]]) -> None:
            with job.lock:
                job.rows.extend(rows)

        state: State = "done"
        try:
            assert job.engine is not None
            result = execute(
                job.prep, job.engine, progress=progress, cancel=job.cancel, on_rows=on_rows
            )
            rows = result.rows
            s = summary(job.prep.sweep, rows)
            write_all(job.prep.sweep, rows, result.meta, job.out)
            with job.lock:
                job.rows = rows
                job.summary = s
                job.meta = result.meta
            state = "cancelled" if result.cancelled else "done"
        except Exception as exc:  # a worker that died, a disk that is full: the job's error
            with job.lock:
                job.error = f"{type(exc).__name__}: {exc}"
            state = "error"
        finally:
            job.prep.close()
            with job.lock:
                job.state = state
                job.finished = time.time()
            job.emit("end", job.snapshot())

    def cancel(self, sweep_id: str, timeout: float = 30.0) -> SweepJob | None:
        """Cancel and wait until the sweep's processes are gone."""
        job = self.get(sweep_id)
        if job is None:
            return None
        job.cancel.set()
        if job.thread is not None:
            job.thread.join(timeout)
        return job

    def shutdown(self) -> None:
        with self._lock:
            jobs = list(self._jobs.values())
        for j in jobs:
            j.cancel.set()
        for j in jobs:
            if j.thread is not None:
                j.thread.join(30.0)
        shutil.rmtree(self._root, ignore_errors=True)
