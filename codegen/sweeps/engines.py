"""The execution engines of a sweep behind one interface (docs/sweeps.md "Engines").

An engine takes the generated programs (`Code`, one per distinct attribute override),
the batches of scenarios (`Task`: a program's digest and its (index, scenario) pairs)
and runs every batch through the same task function, `worker.run_batch`, handing each
batch's rows to `on_rows` as it finishes. `cancel` (a threading.Event) stops it: the
batches not yet run are dropped, the running ones are killed, and `Cancelled` is raised.

- `LocalEngine`: a process pool on this machine (default: one worker per core). The
  parent writes and builds each program once; each worker (forked from a fork server that
  imported the runners, SIGINT ignored: the
  parent alone handles Ctrl-C) adopts those directories in its initializer and runs many
  scenarios in its one process. Cancelling terminates the pool's processes and joins them.
- `RayEngine`: `ray.init(address=...)` (a running cluster, or a local instance when no
  address is given and none is running), `worker.run_batch` as a Ray task; each program is
  put into Ray's object store once (`ray.put`) and written and built once per worker
  process; results come back as each task finishes (`ray.wait`); Ray schedules and
  retries. Cancelling is `ray.cancel(force=True)` of the tasks not done.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from .worker import Code, adopt, run_batch

Rows = list[dict[str, Any]]
OnRows = Callable[[Rows], None]


class Cancelled(Exception):
    """The sweep was cancelled; the rows received so far were handed on."""


@dataclass(frozen=True)
class Task:
    digest: str
    items: list[tuple[int, dict[str, Any]]]
    metrics: bool = True


class Engine(Protocol):
    name: str

    def run(
        self,
        codes: dict[str, tuple[Code, Path]],
        tasks: list[Task],
        on_rows: OnRows,
        cancel: threading.Event,
    ) -> None: ...

    def workers(self) -> int: ...


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _init_local(dirs: list[tuple[str, str, str]]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    for digest, language, directory in dirs:
        adopt(digest, language, Path(directory))


_PRELOAD = [
    "codegen.sweeps.worker",
    "codegen.backends.c._runner",
    "machine",
    "numpy",
    "scipy.linalg",
]


def _context() -> Any:
    """Workers forked from a fork server that has imported what a worker needs (started
    once per process, it ends with it): a pool starts in a fraction of a second, and no
    worker inherits the threads or state of the caller (a server's, Ray's)."""
    # one BLAS thread per worker (the scenario's matrix exponentials): a pool of
    # multi-threaded BLAS on every core is many times slower; the fork server starts with
    # this process's environment
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(_PRELOAD)
    return ctx


def _run_task(task: Task) -> Rows:
    return run_batch(task.digest, task.items, task.metrics)


class LocalEngine:
    """A process pool sized to this machine's cores (or `workers`)."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self._workers = max(1, workers if workers is not None else cores())
        self.pids: list[int] = []  # the pool's processes of the last run (for the tests)

    def workers(self) -> int:
        return self._workers

    def run(
        self,
        codes: dict[str, tuple[Code, Path]],
        tasks: list[Task],
        on_rows: OnRows,
        cancel: threading.Event,
    ) -> None:
        n = max(1, min(self._workers, len(tasks)))
        dirs = [(d, code.language, str(path)) for d, (code, path) in codes.items()]
        ctx = _context()
        pool = ctx.Pool(n, initializer=_init_local, initargs=(dirs,))
        self.pids = [p.pid for p in pool._pool if p.pid is not None]  # type: ignore[attr-defined]
        done = False
        try:
            it = pool.imap_unordered(_run_task, tasks)
            left = len(tasks)
            while left:
                if cancel.is_set():
                    raise Cancelled()
                try:
                    rows = it.next(timeout=0.2)
                except multiprocessing.TimeoutError:
                    continue
                left -= 1
                on_rows(rows)
            done = True
        finally:
            if done:
                pool.close()
            else:  # cancelled, Ctrl-C or a failure: stop the workers now
                pool.terminate()
            pool.join()


def _remote_batch(code: Code, items: list[tuple[int, dict[str, Any]]], metrics: bool) -> Rows:
    return run_batch(code, items, metrics)


class RayEngine:
    """Ray: a cluster at `address` ("auto", "ray://host:10001", ...), else the instance
    this process already has, else a local one started for the sweep (and stopped after
    it)."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        self.address = address
        self.num_cpus = num_cpus

    def _ray(self) -> tuple[Any, bool]:
        try:
            import ray
        except ImportError as exc:
            raise RuntimeError("the ray engine needs Ray: pip install 'dualflow[ray]'") from exc
        if ray.is_initialized():
            return ray, False
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if self.address is not None:
            ray.init(address=self.address, **kw)
        else:
            ray.init(num_cpus=self.num_cpus, **kw)
        return ray, True

    def workers(self) -> int:
        try:
            import ray
        except ImportError:
            return 1
        if ray.is_initialized():
            return max(1, int(ray.cluster_resources().get("CPU", 1)))
        return self.num_cpus or cores()

    def run(
        self,
        codes: dict[str, tuple[Code, Path]],
        tasks: list[Task],
        on_rows: OnRows,
        cancel: threading.Event,
    ) -> None:
        ray, started = self._ray()
        try:
            remote = ray.remote(num_cpus=1, max_retries=2)(_remote_batch)
            refs = {d: ray.put(code) for d, (code, _p) in codes.items()}
            pending = [remote.remote(refs[t.digest], t.items, t.metrics) for t in tasks]
            try:
                while pending:
                    if cancel.is_set():
                        raise Cancelled()
                    ready, pending = ray.wait(pending, num_returns=1, timeout=0.2)
                    for r in ready:
                        on_rows(ray.get(r))
            except BaseException:
                for r in pending:
                    ray.cancel(r, force=True)
                raise
        finally:
            if started:
                ray.shutdown()


def engine(name: str, *, workers: int | None = None, address: str | None = None) -> Engine:
    if name == "local":
        return LocalEngine(workers)
    if name == "ray":
        return RayEngine(address, workers)
    raise ValueError(f"unknown engine {name!r}: local or ray")
