"""Runs as background jobs (server/jobs.py): start, watch (SSE), cancel, outcome, trace.

    POST   /api/runs                 {program, revision?, language, mapping, scenario} → 202
    GET    /api/runs/{id}            state, progress, outcome
    GET    /api/runs/{id}/events     SSE: current state first, progress, a final `outcome`
    DELETE /api/runs/{id}            cancel (kills the child)
    GET    /api/runs/{id}/trace      the .npz, or ?format=json&channels=a,b&every=N
    GET    /api/scenarios            the scenarios under examples/scenarios

The program is checked and generated here (text only) into the job's directory; the
job's child process runs it, never the server.
"""

from __future__ import annotations

import asyncio
import json
import math
import re
import shutil
import tempfile
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse
from fastapi.sse import EventSourceResponse, ServerSentEvent
from pydantic import BaseModel, ConfigDict, Field

from blocks import LibraryLoader
from codegen import BACKENDS
from codegen.runs import write_files
from machine import ScenarioError, load_scenario

from ..bounds import MAPPING_DESCRIPTION, MAPPING_PATTERN, check_duration, resolve_mapping
from ..errors import ERROR_RESPONSES, ApiError
from ..jobs import TERMINAL, Job, JobManager, QueueFull, Reservation
from ..pool import CpuSlot, busy_responses
from ..processes import RUN_ELSEWHERE, record_run, unknown_run
from ..settings import Settings
from ..storage import Storage
from ..wire import NAME_PATTERN, ErrorBody
from .codegen import (
    LANGUAGE_HELP,
    LANGUAGES,
    SCENARIO_PATTERN,
    check_language,
    compile_or_refuse,
    load_program,
    scenario_file,
    scenarios_dir,
)
from .deps import LoaderDep, SettingsDep, StorageDep

router = APIRouter(tags=["runs"], responses={**ERROR_RESPONSES, 421: RUN_ELSEWHERE})


class RunRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    program: str = Field(pattern=NAME_PATTERN, max_length=64)
    revision: int | None = Field(None, ge=1, le=2**53)
    language: str = Field(
        "python", max_length=32, description=LANGUAGE_HELP, json_schema_extra=LANGUAGES
    )
    mapping: str = Field(
        "sequential", max_length=69, pattern=MAPPING_PATTERN, description=MAPPING_DESCRIPTION
    )
    scenario: Annotated[str, Field(max_length=64)] | dict[str, Any] = Field(
        description="a name from GET /api/scenarios, or a scenario document (its duration"
        " finite and at most the server's max_run_duration_s, 3600 s by default)"
    )


class RunCreated(BaseModel):
    id: str
    state: str


class ScenarioSummary(BaseModel):
    name: str
    doc: str
    duration: float
    expect: dict[str, Any] | None


def manager_of(request: Request) -> JobManager:
    jobs: JobManager = request.app.state.jobs
    return jobs


# A run's id as `submit` makes them (r<n>-<hex>); any other is unknown (404).
RunId = Annotated[str, PathParam(min_length=1, max_length=64)]


def _job(request: Request, run_id: str) -> Job:
    job = manager_of(request).get(run_id)
    if job is None:  # 404, or 421 when another server process owns it (server/processes.py)
        raise unknown_run(request.app.state.storage, request.app.state.process, run_id)
    return job


def _known_job(request: Request, run_id: RunId) -> Job:
    """A dependency: the run, or 404 before any response (an event stream) starts."""
    return _job(request, run_id)


def _queue_place(request: Request) -> Iterator[Reservation]:
    """A dependency: a place in the run queue (429 at once when there is none), taken
    before the CPU slot and the check, and given back unless the run was submitted."""
    try:
        reservation = manager_of(request).reserve()
    except QueueFull as exc:
        raise ApiError(429, "too_many_runs", str(exc), rule="queue") from None
    try:
        yield reservation
    finally:
        reservation.release()


@router.get("/api/scenarios", operation_id="listScenarios", summary="List the scenarios")
def list_scenarios(settings: SettingsDep) -> list[ScenarioSummary]:
    out = []
    for path in sorted(scenarios_dir(settings).glob("*.json")):
        try:
            sc = load_scenario(path)
        except ScenarioError:
            continue
        out.append(
            ScenarioSummary(
                name=sc.name,
                doc=sc.doc,
                duration=sc.duration,
                expect=sc.expect.model_dump() if sc.expect else None,
            )
        )
    return out


def _prepare(
    body: RunRequest, storage: Storage, settings: Settings, loader: LibraryLoader
) -> tuple[Path, str, Path, float, int, dict[str, Any]]:
    """Check and generate the program into a fresh directory (refusing with 4xx); the
    directory is removed again on every refusal or failure."""
    check_language(body.language)
    mapping = resolve_mapping(settings, body.mapping)
    doc, revision = load_program(storage, body.program, body.revision)
    if isinstance(body.scenario, dict):
        duration = body.scenario.get("duration")
        if isinstance(duration, (int, float)) and not isinstance(duration, bool):
            check_duration(settings, float(duration))  # before anything computes with it
    work = Path(tempfile.mkdtemp(prefix="dualflow-job-"))
    try:
        if isinstance(body.scenario, str):
            if not re.match(SCENARIO_PATTERN, body.scenario):
                raise ApiError(422, "unknown_scenario", "bad scenario name", element="scenario")
            path = scenario_file(settings, body.scenario).resolve()
        else:
            path = work / "scenario.json"
            path.write_text(json.dumps(body.scenario), encoding="utf-8")
        try:
            sc = load_scenario(path)
            ticks = sc.ticks
        except ScenarioError as exc:
            raise ApiError(
                422,
                "invalid_scenario",
                str(exc),
                element="scenario",
                rule="scenario",
                details=[(loc, msg) for loc, msg in getattr(exc, "errors", [])][:50],
            ) from None
        except (ArithmeticError, ValueError, TypeError) as exc:
            raise ApiError(
                422,
                "invalid_scenario",
                f"the scenario cannot be run: {exc}",
                element="scenario",
                rule="scenario",
            ) from None
        check_duration(settings, sc.duration)
        compiled = compile_or_refuse(
            doc,
            language=body.language,
            mapping=mapping,
            overrides=dict(sc.attributes),
            loader=loader,
        )
        if abs(compiled.mapped.seq.tick - sc.tick) > 1e-12:
            raise ApiError(
                422,
                "tick_mismatch",
                f"the scenario's tick ({sc.tick:g} s) differs from the program's "
                f"({compiled.mapped.seq.tick:g} s)",
                element="scenario",
                rule="tick",
            )
        write_files(compiled.files, work / "program")
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    meta = {
        "program": body.program,
        "revision": revision,
        "language": body.language,
        "mapping": body.mapping,
        "scenario": sc.name,
    }
    main = str(Path("program") / BACKENDS[body.language].main)
    return work, main, path, sc.duration, ticks, meta


@router.post(
    "/api/runs",
    operation_id="startRun",
    summary="Start a run as a background job",
    status_code=202,
    responses={
        429: {"model": ErrorBody, "description": "Too many runs waiting"},
        **busy_responses(),
    },
)
async def start_run(
    request: Request,
    body: RunRequest,
    storage: StorageDep,
    settings: SettingsDep,
    loader: LoaderDep,
    # in this order: the queue place first (a refusal costs nothing), then the CPU slot
    place: Annotated[Reservation, Depends(_queue_place)],
    _cpu: CpuSlot,
) -> RunCreated:
    work, main, scenario, duration, ticks, meta = await run_in_threadpool(
        _prepare, body, storage, settings, loader
    )
    try:
        job = manager_of(request).submit(
            work, main, scenario, duration, ticks, meta, reservation=place
        )
    except QueueFull as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise ApiError(429, "too_many_runs", str(exc), rule="queue") from None
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    # the owner, for the other server processes on this database (server/processes.py)
    await run_in_threadpool(record_run, storage, job.id, request.app.state.process)
    return RunCreated(id=job.id, state=job.state)


@router.get("/api/runs/{run_id}", operation_id="getRun", summary="A run's state and outcome")
def get_run(request: Request, run_id: RunId) -> dict[str, Any]:
    return _job(request, run_id).snapshot()


@router.delete(
    "/api/runs/{run_id}",
    operation_id="cancelRun",
    summary="Cancel a run: its state after cancelling (`cancelled`, or how it had ended)",
)
def cancel_run(request: Request, run_id: RunId) -> dict[str, Any]:
    job = _job(request, run_id)
    manager_of(request).cancel(run_id)  # kills the process group, waits for it
    return job.snapshot()


@router.get(
    "/api/runs/{run_id}/events",
    operation_id="runEvents",
    summary="A run's events (SSE)",
    response_class=EventSourceResponse,
)
async def run_events(
    request: Request,
    job: Annotated[Job, Depends(_known_job)],
    last_event_id: Annotated[str | None, Header(max_length=20)] = None,
) -> AsyncIterator[ServerSentEvent]:
    try:
        seen = max(0, int(last_event_id)) if last_event_id else 0
    except ValueError:
        seen = 0
    if seen == 0:
        # the current state first, numbered as the latest event so far
        with job.lock:
            seen = len(job.events)
            first = job.snapshot()
        yield ServerSentEvent(data=first, event="state", id=str(seen), retry=1000)
        if first["state"] in TERMINAL:
            yield ServerSentEvent(data=first, event="outcome", id=str(seen))
            return
    while True:
        for ev in job.events_after(seen):
            seen = ev.id
            yield ServerSentEvent(data=ev.data, event=ev.event, id=str(ev.id))
            if ev.event == "outcome":
                return
        if await request.is_disconnected():
            return
        await asyncio.sleep(0.05)


@router.get(
    "/api/runs/{run_id}/trace",
    operation_id="getRunTrace",
    summary="A run's trace (.npz, or a JSON subset)",
    response_model=None,
    responses={200: {"content": {"application/octet-stream": {}, "application/json": {}}}},
)
def get_trace(
    request: Request,
    run_id: RunId,
    format: Annotated[str, Query(max_length=4, pattern="^(npz|json)$")] = "npz",
    channels: Annotated[str | None, Query(max_length=4000)] = None,
    every: Annotated[int, Query(ge=1, le=1_000_000)] = 1,
) -> Any:
    job = _job(request, run_id)
    if job.state not in ("done", "error") or not job.trace.is_file():
        raise ApiError(
            409, "no_trace", f"run {run_id} has no trace (state {job.state})", rule="state"
        )
    if format == "npz":
        return FileResponse(
            job.trace, media_type="application/octet-stream", filename=f"{run_id}.npz"
        )
    import numpy as np

    with np.load(job.trace, allow_pickle=False) as data:
        names = [n for n in data.files if data[n].ndim == 1]
        wanted = [c for c in channels.split(",") if c] if channels else names
        unknown = [c for c in wanted if c not in names]
        if unknown:
            raise ApiError(
                422,
                "unknown_channel",
                f"no channel {unknown[0]!r} in the trace",
                element=unknown[0],
                rule="channels",
            )
        out = {c: _finite(data[c][::every].tolist()) for c in wanted}
        length = int(data[names[0]].shape[0]) if names else 0
    return {"id": run_id, "every": every, "ticks": length, "channels": out}


def _finite(values: list[Any]) -> list[Any]:
    return [None if isinstance(v, float) and not math.isfinite(v) else v for v in values]
