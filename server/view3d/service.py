"""The app's 3D view: one viser server and one shared scene for every viewer.

    view = View3D(host="127.0.0.1", port=8081, targets_for=fn)   # made by create_app
    view.start() / view.port / view.stop()          # lazy start; stop at the app's shutdown
    view.on_job_event(job, "progress", data)        # JobManager listener (never blocks)
    view.show(job, t) -> dict                       # replay: the trace's state at t
    view.run_trace(job) -> RunTrace                 # loaded once, cached

Live: progress lines carry the machine state (server/jobs.py); the listener only stores
the latest one and wakes a worker thread, which applies at most `max_rate_hz` frames a
second (coalescing: frames in between are dropped, the job reader never waits). The scene
follows the newest run that started after the last `show`; when that run ends with a
trace, the scene shows its last tick. `show` switches to replay of any finished run.
"""

from __future__ import annotations

import logging
import math
import secrets
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from machine import load_scenario

from ..jobs import Job
from .geometry import Geometry, geometry_from_scenario
from .poses import MachineState, frame
from .scene import MachineScene, start_server, stop_server
from .traces import RunTrace, TraceCache

log = logging.getLogger("dualflow.view3d")

Targets = Mapping[str, tuple[float, float]]


class NoTrace(Exception):
    """The run has no trace (yet): not finished, failed or cancelled."""


class View3D:
    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 8081,
        targets_for: Callable[[Job], Targets] | None = None,
        max_rate_hz: float = 30.0,
    ) -> None:
        self.host = host
        self.requested_port = port
        # the proxy's secret: viser's websocket serves no one else (scene.start_server)
        self.secret = secrets.token_urlsafe(32)
        self.targets_for = targets_for or (lambda job: {})
        self.min_interval = 1.0 / max_rate_hz
        self.traces = TraceCache()
        self._lock = threading.RLock()  # the server, the scene, the mode
        self._server: Any = None
        self.scene: MachineScene | None = None
        self.mode = "idle"  # idle | live | replay
        self.run: str | None = None
        self.tick: int | None = None
        self.sim_t: float | None = None
        self._scene_key: str | None = None
        self._shown_at = 0.0  # time.time() of the last show: older runs do not take over
        self._prev_live: MachineState | None = None
        self._live_started = 0.0
        self._targets: dict[str, Targets] = {}
        # live feed: one slot, a wake-up event, a worker thread
        self._slot: tuple[Job, str, dict[str, Any]] | None = None
        self._slot_lock = threading.Lock()
        self._wake = threading.Event()
        self._stopping = threading.Event()
        self._worker: threading.Thread | None = None
        self._exports: dict[tuple[str, int, int], str] = {}
        self._exports_lock = threading.Lock()
        self.frames = 0  # live frames applied (tests, docs)
        self.offered = 0  # live states offered

    # ------------------------------------------------------------------ lifetime

    @property
    def started(self) -> bool:
        return self._server is not None

    def start(self) -> Any:
        with self._lock:
            if self._server is None:
                self._stopping.clear()
                self._server = start_server(self.host, self.requested_port, self.secret)
                self.scene = MachineScene(self._server)
                self._build("default", geometry_from_scenario(_default_scenario()))
                self._worker = threading.Thread(
                    target=self._loop, name="dualflow-view3d", daemon=True
                )
                self._worker.start()
                log.info("3D view (viser) on http://%s:%d", self.host, self.port)
            return self._server

    @property
    def port(self) -> int:
        return int(self.start().get_port())

    def stop(self) -> None:
        """Stop the worker and the viser server (a later use starts them again: an app
        can go through several lifespans, as in the schemathesis test)."""
        with self._lock:
            self._stopping.set()
            self._wake.set()
            worker, self._worker = self._worker, None
        if worker is not None:
            worker.join(timeout=5.0)
        with self._lock:
            server, self._server = self._server, None
            self.scene = None
            self._scene_key = None
            self.mode, self.run, self.tick, self.sim_t = "idle", None, None, None
        if server is not None:
            stop_server(server)

    # ------------------------------------------------------------------ scene

    def _build(self, key: str, g: Geometry) -> None:
        assert self.scene is not None
        if self._scene_key != key:
            self.scene.build(g)
            self._scene_key = key
            self._prev_live = None

    def targets(self, job: Job) -> Targets:
        if job.id not in self._targets:
            try:
                self._targets[job.id] = dict(self.targets_for(job))
            except Exception:  # a deleted program: no markers, never an error
                log.exception("targets of run %s", job.id)
                self._targets[job.id] = {}
            while len(self._targets) > 64:
                self._targets.pop(next(iter(self._targets)))
        return self._targets[job.id]

    # ------------------------------------------------------------------ replay

    def run_trace(self, job: Job) -> RunTrace:
        if job.state not in ("done", "error") or not job.trace.is_file():
            raise NoTrace(job.state)
        return self.traces.get(job.id, job.trace, job.scenario, self.targets(job))

    def show(self, job: Job, t: float) -> dict[str, Any]:
        rt = self.run_trace(job)
        k = rt.tick_at(t)
        with self._lock:
            self.start()
            self._shown_at = time.time()
            self._show_tick(rt, k)
            self.mode = "replay"
            return self.status()

    def _show_tick(self, rt: RunTrace, k: int) -> None:
        self._build(rt.run, rt.geometry)
        assert self.scene is not None
        self.scene.apply(frame(rt.geometry, rt.state(k), pushed=rt.pushed(k)))
        self.run, self.tick, self.sim_t = rt.run, k, float(rt.t[k])

    def export_html(self, rt: RunTrace, fps: int) -> str:
        """The replay HTML of a run (export.py), kept for the last few runs."""
        from .export import replay_html

        key = (rt.run, fps, id(rt))
        with self._exports_lock:
            hit = self._exports.get(key)
        if hit is not None:
            return hit
        html = replay_html(rt, fps)
        with self._exports_lock:
            self._exports[key] = html
            while len(self._exports) > 4:
                self._exports.pop(next(iter(self._exports)))
        return html

    def status(self) -> dict[str, Any]:
        return {"mode": self.mode, "run": self.run, "tick": self.tick, "t": self.sim_t}

    # ------------------------------------------------------------------ live

    def on_job_event(self, job: Job, event: str, data: dict[str, Any]) -> None:
        """JobManager listener, called on the job's reader thread: store, wake, return."""
        if self._server is None or self._stopping.is_set():
            return
        with self._slot_lock:
            self._slot = (job, event, data)
            self.offered += 1
        self._wake.set()

    def _loop(self) -> None:
        last = 0.0
        while not self._stopping.is_set():
            self._wake.wait(0.5)
            if self._stopping.is_set():
                return
            wait = last + self.min_interval - time.monotonic()
            if wait > 0 and self._stopping.wait(wait):
                return
            self._wake.clear()
            with self._slot_lock:
                item, self._slot = self._slot, None
            if item is None:
                continue
            try:
                self._live(*item)
            except Exception:  # never let a bad line stop the view
                log.exception("3D view: live update")
            last = time.monotonic()

    def _live(self, job: Job, event: str, data: dict[str, Any]) -> None:
        with self._lock:
            if self.scene is None:
                return
            started = job.started or 0.0
            if started < self._shown_at:
                return  # a replay was asked for after this run started
            if self.mode == "live" and self.run != job.id and started < self._live_started:
                return  # a newer run is being followed
            if event == "progress":
                state = data.get("state")
                if not isinstance(state, dict):
                    return
                if self._scene_key != job.id:
                    self._build(
                        job.id,
                        geometry_from_scenario(load_scenario(job.scenario), self.targets(job)),
                    )
                ms = MachineState.from_channels(state)
                prev = self._prev_live
                pushed = bool(
                    prev is not None
                    and ms.object is not None
                    and prev.object is not None
                    and not prev.gripped
                    and math.dist(ms.object, prev.object) > 1e-9
                )
                assert self.scene.geometry is not None  # built for this run above
                self.scene.apply(frame(self.scene.geometry, ms, pushed=pushed))
                self._prev_live = ms
                self.mode, self.run, self._live_started = "live", job.id, started
                self.tick = int(data["k"]) if isinstance(data.get("k"), int) else None
                self.sim_t = float(data.get("t", 0.0))
                self.frames += 1
            elif event == "finished" and self.run == job.id and self.mode == "live":
                try:
                    rt = self.run_trace(job)
                except NoTrace:
                    return
                self._show_tick(rt, rt.ticks - 1)
                self.mode = "replay"


def _default_scenario() -> Any:
    from machine import Scenario

    return Scenario(name="default")
