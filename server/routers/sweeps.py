"""Sweeps (server/sweeps.py, docs/sweeps.md "API"): start, watch (SSE), cancel, results.

    POST   /api/sweeps                  a sweep document (program.id, revision?) → 202
    GET    /api/sweeps/{id}             state, progress, summary, meta (what was run)
    GET    /api/sweeps/{id}/events      SSE: the state first, `progress`, a final `end`
    GET    /api/sweeps/{id}/results     the rows, ?offset=&limit= (at most 10,000 a call)
    GET    /api/sweeps/{id}/map.svg     the success map (also map.png), once finished
    GET    /api/sweeps/{id}/runs/{i}/scenario   one run's scenario (the editor runs it alone)
    DELETE /api/sweeps/{id}             cancel: stops the sweep's processes, waits for them

A sweep document is refused with 422 naming the field (the sweep's own bounds, the
server's `max_sweep_runs` and `max_run_duration_s`, the program's check); a second sweep
while one runs is 429 `sweep_running`.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi import Path as PathParam
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse
from fastapi.sse import EventSourceResponse, ServerSentEvent
from pydantic import BaseModel

from blocks import LibraryLoader
from codegen import CheckFailed, CodegenError
from codegen.sweeps import Prepared, Sweep, SweepError, base_scenario, check, prepare

from ..bounds import check_duration, resolve_mapping
from ..errors import ERROR_RESPONSES, ApiError
from ..pool import CpuSlot, busy_responses
from ..settings import Settings
from ..storage import Storage
from ..sweeps import TERMINAL, SweepBusy, SweepJob, SweepManager
from ..wire import NAME_PATTERN, ErrorBody
from .codegen import check_failed_error, check_language, load_program
from .deps import LoaderDep, SettingsDep, StorageDep

router = APIRouter(tags=["sweeps"], responses=ERROR_RESPONSES)

MAX_ROWS_PER_CALL = 10_000

SweepId = Annotated[str, PathParam(min_length=1, max_length=64)]


class SweepCreated(BaseModel):
    id: str
    state: str
    runs: int


def manager_of(request: Request) -> SweepManager:
    m: SweepManager = request.app.state.sweeps
    return m


def _job(request: Request, sweep_id: str) -> SweepJob:
    job = manager_of(request).get(sweep_id)
    if job is None:
        raise ApiError(
            404, "not_found", f"no sweep {sweep_id[:64]!r}", element="sweep_id", rule="sweep"
        )
    return job


def _known(request: Request, sweep_id: SweepId) -> SweepJob:
    return _job(request, sweep_id)


def _refuse(field: str, message: str, code: str = "invalid_sweep") -> ApiError:
    return ApiError(422, code, f"{field}: {message}", element=field, rule="sweep")


def _prepare(body: Sweep, storage: Storage, settings: Settings, loader: LibraryLoader) -> Prepared:
    import re

    try:
        check(body)
    except SweepError as exc:
        raise _refuse(exc.field, exc.message) from None
    if body.program.id is None:
        raise _refuse("program.file", "the server runs stored programs: give program.id")
    if not re.match(NAME_PATTERN, body.program.id):
        raise _refuse("program.id", "not a program name")
    check_language(body.language)
    resolve_mapping(settings, body.mapping)
    n = body.size()
    if n > settings.max_sweep_runs:
        raise _refuse(
            "axes",
            f"the sweep has {n} runs, more than the server's max_sweep_runs "
            f"({settings.max_sweep_runs})",
            "too_many_runs",
        )
    doc, revision = load_program(storage, body.program.id, body.program.revision)
    try:
        base = base_scenario(body.scenario, None)
        points_duration = float(base["duration"])
        check_duration(settings, points_duration)
        prep = prepare(body, doc, base, revision=f"{body.program.id}@{revision}", loader=loader)
    except SweepError as exc:
        raise _refuse(exc.field, exc.message) from None
    except CheckFailed as exc:
        raise check_failed_error(exc) from None
    except (CodegenError, ValueError) as exc:
        raise _refuse("program", str(exc), "codegen_failed") from None
    try:
        longest = max(float(p.scenario["duration"]) for p in prep.points)
        check_duration(settings, longest)
    except BaseException:
        prep.close()
        raise
    return prep


@router.post(
    "/api/sweeps",
    operation_id="startSweep",
    summary="Start a sweep (docs/sweeps.md)",
    status_code=202,
    responses={
        429: {"model": ErrorBody, "description": "A sweep is running (sweep_running)"},
        **busy_responses(),
    },
)
async def start_sweep(
    request: Request,
    body: Sweep,
    storage: StorageDep,
    settings: SettingsDep,
    loader: LoaderDep,
    _cpu: CpuSlot,
) -> SweepCreated:
    manager = manager_of(request)
    if manager.running():
        raise ApiError(429, "sweep_running", "a sweep is running", rule="sweeps")
    prep = await run_in_threadpool(_prepare, body, storage, settings, loader)
    try:
        job = manager.submit(prep)
    except SweepBusy as exc:
        prep.close()
        raise ApiError(429, "sweep_running", str(exc), rule="sweeps") from None
    return SweepCreated(id=job.id, state=job.state, runs=job.total)


@router.get("/api/sweeps/{sweep_id}", operation_id="getSweep", summary="A sweep's state")
def get_sweep(request: Request, sweep_id: SweepId) -> dict[str, Any]:
    return _job(request, sweep_id).snapshot()


@router.get(
    "/api/sweeps/{sweep_id}/results", operation_id="getSweepResults", summary="A sweep's rows"
)
def get_results(
    request: Request,
    sweep_id: SweepId,
    offset: Annotated[int, Query(ge=0, le=10_000_000)] = 0,
    limit: Annotated[int, Query(ge=1, le=MAX_ROWS_PER_CALL)] = 1000,
) -> dict[str, Any]:
    job = _job(request, sweep_id)
    with job.lock:
        rows = sorted(job.rows, key=lambda r: r["index"])
        state = job.state
    return {
        "id": sweep_id,
        "state": state,
        "total": len(rows),
        "offset": offset,
        "rows": [_finite(r) for r in rows[offset : offset + limit]],
    }


def _finite(row: dict[str, Any]) -> dict[str, Any]:
    import math

    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}


@router.get(
    "/api/sweeps/{sweep_id}/map.{fmt}",
    operation_id="getSweepMap",
    summary="A finished sweep's success map (svg or png)",
    response_model=None,
    responses={200: {"content": {"image/svg+xml": {}, "image/png": {}}}},
)
def get_map(
    request: Request,
    sweep_id: SweepId,
    fmt: Annotated[str, PathParam(pattern="^(svg|png)$", max_length=3)],
) -> Any:
    job = _job(request, sweep_id)
    path = job.out / f"success_map.{fmt}"
    if job.state not in TERMINAL or not path.is_file():
        raise ApiError(
            409, "no_map", f"sweep {sweep_id} has no map (state {job.state})", rule="state"
        )
    return FileResponse(path, media_type="image/svg+xml" if fmt == "svg" else "image/png")


@router.get(
    "/api/sweeps/{sweep_id}/runs/{index}/scenario",
    operation_id="getSweepRunScenario",
    summary="The scenario of one run of a sweep (to run it alone: POST /api/runs)",
)
def get_run_scenario(
    request: Request, sweep_id: SweepId, index: Annotated[int, PathParam(ge=0, le=10_000_000)]
) -> dict[str, Any]:
    job = _job(request, sweep_id)
    points = job.prep.points
    if index >= len(points):
        raise ApiError(
            404, "not_found", f"sweep {sweep_id} has no run {index}", element="index", rule="run"
        )
    scenario: dict[str, Any] = points[index].scenario
    return scenario


@router.delete(
    "/api/sweeps/{sweep_id}",
    operation_id="cancelSweep",
    summary="Cancel a sweep: its state once its processes are gone",
)
async def cancel_sweep(request: Request, sweep_id: SweepId) -> dict[str, Any]:
    _job(request, sweep_id)
    job = await run_in_threadpool(manager_of(request).cancel, sweep_id)
    assert job is not None
    return job.snapshot()


@router.get(
    "/api/sweeps/{sweep_id}/events",
    operation_id="sweepEvents",
    summary="A sweep's progress (SSE)",
    response_class=EventSourceResponse,
)
async def sweep_events(
    request: Request,
    job: Annotated[SweepJob, Depends(_known)],
    last_event_id: Annotated[str | None, Header(max_length=20)] = None,
) -> AsyncIterator[ServerSentEvent]:
    try:
        seen = max(0, int(last_event_id)) if last_event_id else 0
    except ValueError:
        seen = 0
    if seen == 0:
        seen = len(job.events_after(0))
        first = job.snapshot()
        yield ServerSentEvent(data=first, event="state", id=str(seen), retry=1000)
        if first["state"] in TERMINAL:
            yield ServerSentEvent(data=first, event="end", id=str(seen))
            return
    while True:
        for ev in job.events_after(seen):
            seen = ev.id
            yield ServerSentEvent(data=ev.data, event=ev.event, id=str(ev.id))
            if ev.event == "end":
                return
        if await request.is_disconnected():
            return
        await asyncio.sleep(0.1)
