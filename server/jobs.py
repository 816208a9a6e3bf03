"""Runs as background jobs: each in its own child process, with progress, cancellation,
wall-time and memory limits, outcome and trace.

    manager = JobManager(JobLimits(...))     # one per app, made by the app factory
    job = manager.submit(work, main, scenario_path, ticks, meta)   # → Job (queued)
    manager.cancel(job.id); manager.shutdown()

The generated directory is written by the caller (`codegen.generate`, as `codegen.run`
does); the job then starts the same child as `codegen.runs.run` — the generated
`dualflow_rt.runner`, same environment, same rlimits (`codegen.runs.child_limits`) — but
through a small wrapper (one for Python runs, one for C runs) that also prints the
simulated time and the machine's state (PROGRESS_CHANNELS) every 1/30 s on stdout, so the
server can report progress (`progress` events at most every 0.1 s) and listeners (the 3D
view) can follow the machine. Nothing generated is ever imported by the server.

Each job keeps an append-only, numbered event log (`state`, `progress`, `outcome`);
SSE subscribers read it from any point (`Last-Event-ID`). At most `concurrency` children
run at once; up to `max_queued` more wait, further submissions are refused (429). A
request takes its place (`reserve`) before it checks and generates the program, so a
refused one costs nothing. Each child is the leader of its own process group, killed
whole on cancel, timeout and end.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from codegen.runs import child_limits

log = logging.getLogger("dualflow.jobs")

State = Literal["queued", "running", "done", "error", "failed", "cancelled"]
TERMINAL: frozenset[str] = frozenset({"done", "error", "failed", "cancelled"})
PROGRESS_PREFIX = "@@dualflow-progress "
PROGRESS_PERIOD_S = 1 / 30  # the child's progress lines (the 3D view's live rate bound)
SSE_PROGRESS_PERIOD_S = 0.1  # `progress` events in a job's log, at most this often
# The machine channels a progress line carries: what the 3D view draws a frame from
# (server/view3d/poses.py STATE_CHANNELS is this list).
PROGRESS_CHANNELS = (
    "x.pos", "y.pos", "fingers.pos", "stop.x", "stop.y", "stop.fingers",
    "object.present", "object.x", "object.y", "object.gripped",
    "touch.left", "touch.right", "contact.left", "contact.right", "collision",
)  # fmt: skip

# A progress line: PROGRESS_PREFIX + {"t": s, "k": tick, "state": {channel: value|null}}.
_LINE = f"""
import json, sys, threading, time
_KEYS = {PROGRESS_CHANNELS!r}
def _line(k, t, names, values):
    st = {{n: (None if v != v else v) for n, v in zip(names, values) if n in _KEYS}}
    sys.stdout.write({PROGRESS_PREFIX!r} + json.dumps({{"t": t, "k": k, "state": st}}) + "\\n")
    sys.stdout.flush()
"""

# Runs in the child of a Python run: the generated runner, with a thread reporting the
# machine's time and state every PROGRESS_PERIOD_S (read while the loop runs: a report
# may mix two adjacent ticks, which the live view tolerates).
_WRAPPER = (
    _LINE
    + f"""
import dualflow_rt.runner as runner
_orig = runner._simulator
_machines = []
def _simulator():
    Machine, load_scenario = _orig()
    class Watched(Machine):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            _machines.append(self)
    Watched.__module__ = Machine.__module__
    Watched.__name__ = Machine.__name__
    return Watched, load_scenario
runner._simulator = _simulator
def _report():
    while True:
        time.sleep({PROGRESS_PERIOD_S!r})
        if _machines:
            m = _machines[0]
            k = m.k
            _line(k, k * m.tick, m.channel_names(), m.channel_values())
threading.Thread(target=_report, daemon=True).start()
sys.exit(runner.main(sys.argv[1:]))
"""
)

# Runs in the child of a C run: the C runner in chunks, reporting after a chunk when
# PROGRESS_PERIOD_S has passed (codegen/backends/c/_runner.py `progress_hook`).
_C_WRAPPER = (
    _LINE
    + f"""
import dualflow_c.runner as runner
_last = [0.0]
def _progress(k, t, names, values):
    now = time.monotonic()
    if now - _last[0] >= {PROGRESS_PERIOD_S!r}:
        _last[0] = now
        _line(k, t, names, values)
runner.progress_hook = _progress
sys.exit(runner.main(sys.argv[1:]))
"""
)

# A listener sees every progress line (with its machine state) and every end of a job:
# listener(job, "progress", {"t", "k", "state"}) or listener(job, "finished", snapshot).
# It is called on the job's reader thread and must return at once.
Listener = Callable[["Job", str, dict[str, Any]], None]


@dataclass(frozen=True)
class JobLimits:
    wall_s: float = 120.0  # per run, from the child's start
    memory_bytes: int = 1 << 30  # RLIMIT_AS of the child
    concurrency: int = 2  # children at once
    max_queued: int = 8  # waiting runs beyond which submissions get 429
    keep_finished: int = 32  # finished jobs (and their traces) kept


@dataclass
class Event:
    id: int
    event: str
    data: dict[str, Any]


@dataclass
class Job:
    id: str
    meta: dict[str, Any]
    work: Path
    main: str
    scenario: Path
    duration: float
    ticks: int
    state: State = "queued"
    progress: float = 0.0
    sim_t: float = 0.0
    progress_emitted: float = 0.0  # time.monotonic() of the last `progress` event
    outcome: dict[str, Any] | None = None
    failure: dict[str, Any] | None = None
    pid: int | None = None
    created: float = field(default_factory=time.time)
    started: float | None = None
    finished: float | None = None
    events: list[Event] = field(default_factory=list)
    cancel_requested: threading.Event = field(default_factory=threading.Event)
    proc: subprocess.Popen[str] | None = None
    lock: threading.Lock = field(default_factory=threading.Lock)

    @property
    def trace(self) -> Path:
        return self.work / "trace.npz"

    def snapshot(self) -> dict[str, Any]:
        return {
            "id": self.id,
            **self.meta,
            "state": self.state,
            "progress": self.progress,
            "sim_t": self.sim_t,
            "duration": self.duration,
            "ticks": self.ticks,
            "created": self.created,
            "pid": self.pid,
            "started": self.started,
            "finished": self.finished,
            "outcome": self.outcome,
            "failure": self.failure,
            "trace": self.state in ("done", "error") and self.trace.is_file(),
        }

    def _emit(self, event: str, data: dict[str, Any]) -> None:
        self.events.append(Event(len(self.events) + 1, event, data))

    def events_after(self, last: int) -> list[Event]:
        with self.lock:
            return self.events[last:]


class QueueFull(Exception):
    pass


class Reservation:
    """A place in the queue, taken before the (costly) check and generation of a run so
    that a refused request costs nothing; `submit` consumes it, `release` gives it back
    (idempotent)."""

    def __init__(self, manager: JobManager) -> None:
        self._manager = manager
        self.held = True

    def release(self) -> None:
        with self._manager._lock:
            if self.held:
                self.held = False
                self._manager._reserved -= 1


def _kill_group(proc: subprocess.Popen[str]) -> None:
    """SIGKILL the child's whole process group (the child and what it started: a C
    run's gcc and cc1), so nothing is left behind."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    if proc.poll() is None:
        proc.kill()


class JobManager:
    def __init__(self, limits: JobLimits | None = None) -> None:
        self.limits = limits or JobLimits()
        self.jobs: dict[str, Job] = {}
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(
            max_workers=self.limits.concurrency, thread_name_prefix="dualflow-run"
        )
        self._closed = False
        self._reserved = 0  # places taken by runs being prepared (Reservation)
        self._seq = itertools.count(1)
        self._listeners: list[Listener] = []

    def add_listener(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def _notify(self, job: Job, event: str, data: dict[str, Any]) -> None:
        for listener in list(self._listeners):
            try:
                listener(job, event, data)
            except Exception:  # a listener never breaks a run
                log.exception("job listener")

    # ------------------------------------------------------------------ submission

    def _check_room(self) -> None:
        """Raise QueueFull unless one more run fits: at most `concurrency` running and
        `max_queued` waiting, counting the runs being prepared (under self._lock)."""
        if self._closed:
            raise QueueFull("the server is shutting down")
        active = sum(1 for j in self.jobs.values() if j.state in ("queued", "running"))
        if active + self._reserved >= self.limits.concurrency + self.limits.max_queued:
            raise QueueFull(
                f"{active + self._reserved} runs are running, waiting or being prepared"
                f" (at most {self.limits.concurrency} running and {self.limits.max_queued}"
                " waiting)"
            )

    def reserve(self) -> Reservation:
        """A place for a run about to be prepared (QueueFull when there is none)."""
        with self._lock:
            self._check_room()
            self._reserved += 1
        return Reservation(self)

    def submit(
        self,
        work: Path,
        main: str,
        scenario: Path,
        duration: float,
        ticks: int,
        meta: dict[str, Any],
        reservation: Reservation | None = None,
    ) -> Job:
        with self._lock:
            if reservation is not None and reservation.held:
                reservation.held = False
                self._reserved -= 1
                if self._closed:
                    raise QueueFull("the server is shutting down")
            else:
                self._check_room()
            job = Job(
                id=f"r{next(self._seq)}-{uuid.uuid4().hex[:8]}",
                meta=meta,
                work=work,
                main=main,
                scenario=scenario,
                duration=duration,
                ticks=ticks,
            )
            job._emit("state", job.snapshot())
            self.jobs[job.id] = job
            self._prune()
        self._pool.submit(self._run, job)
        return job

    def get(self, job_id: str) -> Job | None:
        return self.jobs.get(job_id)

    def _prune(self) -> None:
        done = sorted(
            (j for j in self.jobs.values() if j.state in TERMINAL), key=lambda j: j.created
        )
        for j in done[: max(0, len(done) - self.limits.keep_finished)]:
            del self.jobs[j.id]
            shutil.rmtree(j.work, ignore_errors=True)

    # ------------------------------------------------------------------ state changes

    def _set(self, job: Job, state: State, **changes: Any) -> None:
        with job.lock:
            if job.state in TERMINAL:
                return
            job.state = state
            for k, v in changes.items():
                setattr(job, k, v)
            if state in TERMINAL:
                job.finished = time.time()
                job._emit("state", job.snapshot())
                job._emit("outcome", job.snapshot())
                final = job.snapshot()
            else:
                job._emit("state", job.snapshot())
                final = None
        if final is not None:
            self._notify(job, "finished", final)

    def cancel(self, job_id: str) -> Job | None:
        """Stop a run: its process group is killed and the job is `cancelled` when this
        returns (unless it had finished before)."""
        job = self.jobs.get(job_id)
        if job is None:
            return None
        job.cancel_requested.set()
        with job.lock:
            proc = job.proc
        if proc is not None:
            _kill_group(proc)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                log.warning("run %s: the child survived SIGKILL for 5 s", job.id)
        self._set(job, "cancelled")
        return job

    def shutdown(self) -> None:
        """Stop every child, drop the queue, remove the work directories."""
        with self._lock:
            self._closed = True
            jobs = list(self.jobs.values())
        for job in jobs:
            self.cancel(job.id)
        self._pool.shutdown(wait=True, cancel_futures=True)
        for job in jobs:
            shutil.rmtree(job.work, ignore_errors=True)

    # ------------------------------------------------------------------ the child

    def _command(self, job: Job) -> list[str]:
        wrapper = _C_WRAPPER if job.meta.get("language") == "c" else _WRAPPER
        cmd = [sys.executable, "-c", wrapper, "--program", str(job.work / job.main)]
        cmd += ["--scenario", str(job.scenario), "--outcome", str(job.work / "outcome.json")]
        cmd += ["--trace", str(job.trace)]
        return cmd

    def _run(self, job: Job) -> None:
        if job.cancel_requested.is_set() or job.state != "queued":
            self._set(job, "cancelled")
            return
        env = dict(os.environ)
        project = str(Path(__file__).resolve().parent.parent)
        program_dir = (job.work / job.main).parent  # the generated directory
        env["PYTHONPATH"] = str(program_dir) + os.pathsep + project
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        env.setdefault("OMP_NUM_THREADS", "1")
        env["PYTHONUNBUFFERED"] = "1"
        limits = self.limits
        stderr_path = job.work / "stderr.txt"
        timed_out = threading.Event()
        try:
            with stderr_path.open("w", encoding="utf-8") as err:
                proc = subprocess.Popen(
                    self._command(job),
                    cwd=job.work,
                    env=env,
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    stderr=err,
                    text=True,
                    preexec_fn=child_limits(limits.memory_bytes, limits.wall_s),
                    start_new_session=True,  # its own process group: killed whole
                )
        except OSError as exc:
            self._set(job, "failed", failure={"code": "start_failed", "message": str(exc)})
            return
        with job.lock:
            job.proc = proc
        if job.cancel_requested.is_set():
            _kill_group(proc)
        self._set(job, "running", pid=proc.pid, started=time.time())

        def on_timeout() -> None:
            if proc.poll() is None:
                timed_out.set()
                _kill_group(proc)

        timer = threading.Timer(limits.wall_s, on_timeout)
        timer.daemon = True
        timer.start()
        try:
            assert proc.stdout is not None
            for line in proc.stdout:
                if line.startswith(PROGRESS_PREFIX):
                    self._progress(job, line[len(PROGRESS_PREFIX) :])
            rc = proc.wait()
        finally:
            timer.cancel()
            _kill_group(proc)  # whatever the child left running
        self._finish(job, rc, timed_out.is_set(), stderr_path)

    def _progress(self, job: Job, text: str) -> None:
        try:
            line = json.loads(text)
            t = float(line["t"])
        except (ValueError, KeyError, TypeError):
            return
        state = line.get("state")
        with job.lock:
            if job.state != "running":
                return
            changed = t != job.sim_t
            job.sim_t = t
            job.progress = min(1.0, t / job.duration) if job.duration > 0 else 0.0
            now = time.monotonic()
            if changed and now - job.progress_emitted >= SSE_PROGRESS_PERIOD_S:
                job.progress_emitted = now
                job._emit(
                    "progress",
                    {"id": job.id, "progress": job.progress, "sim_t": t, "duration": job.duration},
                )
        if isinstance(state, dict) and self._listeners:
            k = line.get("k")
            self._notify(job, "progress", {"t": t, "k": k, "state": state})

    def _finish(self, job: Job, rc: int, timed_out: bool, stderr_path: Path) -> None:
        outcome_file = job.work / "outcome.json"
        if job.cancel_requested.is_set():
            self._set(job, "cancelled")
            return
        if timed_out:
            failure = {
                "code": "timeout",
                "message": f"the run took longer than {self.limits.wall_s:g} s and was stopped",
            }
            self._set(job, "failed", failure=failure)
            return
        if rc != 0 or not outcome_file.is_file():
            tail = stderr_path.read_text(encoding="utf-8", errors="replace")[-4000:]
            memory = "MemoryError" in tail or "Cannot allocate" in tail
            failure = {
                "code": "out_of_memory" if memory else "run_failed",
                "message": f"the run failed (exit status {rc})",
                "detail": tail,
            }
            self._set(job, "failed", failure=failure)
            return
        outcome = json.loads(outcome_file.read_text(encoding="utf-8"))
        if job.started is not None:
            outcome["wall_s"] = time.time() - job.started
        state: State = "done" if outcome.get("event") == "done" else "error"
        self._set(job, state, outcome=outcome, progress=1.0)
