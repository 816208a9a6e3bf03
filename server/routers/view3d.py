"""The 3D view (docs/view3d.md): where it is served, replay, interference, HTML export.

    GET  /api/view3d                      {port, url, direct_url, websocket, mode, run, ...}
    POST /api/view3d/show                 {run, t} → the scene shows the run's trace at t
    GET  /api/runs/{id}/interference      intervals of finger-in-object, push, end-stop hits
    GET  /api/runs/{id}/replay.html       a self-contained HTML replay (download)
    GET  /viser/                          viser's client page (same origin)
    WS   /viser                           proxy to the viser server's websocket
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, WebSocket
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, RedirectResponse, Response
from pydantic import BaseModel, ConfigDict, Field

from ..errors import ERROR_RESPONSES, ApiError
from ..jobs import Job
from ..processes import RUN_ELSEWHERE, unknown_run
from ..view3d.proxy import client_index, proxy, subprotocol
from ..view3d.service import NoTrace, View3D
from ..view3d.traces import RunTrace
from ..wire import ErrorBody

RunId = Annotated[str, PathParam(min_length=1, max_length=64)]

router = APIRouter(
    tags=["view3d"],
    responses={
        **ERROR_RESPONSES,
        503: {"model": ErrorBody, "description": "The 3D view's viser server cannot start"},
        421: RUN_ELSEWHERE,
    },
)


def view_of(request: Request | WebSocket) -> View3D:
    view: View3D = request.app.state.view3d
    return view


def _started(view: View3D) -> int:
    """The viser server's port, starting it on first use (503 when it cannot start)."""
    try:
        return view.port
    except Exception as exc:
        raise ApiError(
            503, "view3d_unavailable", f"the 3D view could not start: {exc}", rule="view3d"
        ) from None


def _job(request: Request, run_id: str) -> Job:
    job = request.app.state.jobs.get(run_id)
    if job is None:  # 404, or 421 when another server process owns it (server/processes.py)
        raise unknown_run(request.app.state.storage, request.app.state.process, run_id)
    assert isinstance(job, Job)
    return job


def _trace(request: Request, job: Job) -> RunTrace:
    try:
        return view_of(request).run_trace(job)
    except NoTrace:
        raise ApiError(
            409,
            "no_trace",
            f"run {job.id} has no trace (state {job.state})",
            element=job.id,
            rule="state",
        ) from None


class View3DInfo(BaseModel):
    port: int = Field(description="the viser server's own port (127.0.0.1)")
    url: str = Field(description="the client page on this server's origin (proxied)")
    direct_url: str = Field(description="the client page on the viser port itself")
    websocket: str = Field(description="the same-origin websocket path")
    subprotocol: str
    mode: str = Field(description="idle, live (following a run) or replay")
    run: str | None
    tick: int | None
    t: float | None


class ShowRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    run: str = Field(max_length=64)
    t: float = Field(ge=0, le=1e9, allow_inf_nan=False, description="seconds from the start")


class Interval(BaseModel):
    kind: str = Field(description="collision, finger_contact, object_pushed or end_stop")
    subject: str = Field(description="fingers, finger_l, finger_r, object, x, y or fingers")
    t_start: float
    t_end: float
    tick_start: int
    tick_end: int = Field(description="inclusive")
    side: str | None = Field(None, description="end_stop: low or high")


class ShowResult(BaseModel):
    mode: str
    run: str
    tick: int
    t: float = Field(description="the tick's time: the last tick at or before the asked t")
    state: dict[str, float | None] = Field(description="the trace's machine channels there")
    active: list[Interval] = Field(description="interference at that tick")


class InterferenceList(BaseModel):
    run: str
    ticks: int
    duration: float
    intervals: list[Interval]


@router.get("/api/view3d", operation_id="getView3D", summary="Where the 3D view is served")
def get_view3d(request: Request) -> View3DInfo:
    view = view_of(request)
    port = _started(view)
    return View3DInfo(
        port=port,
        url="/viser/",
        direct_url=f"http://127.0.0.1:{port}/",
        websocket="/viser",
        subprotocol=subprotocol(),
        **view.status(),
    )


@router.post(
    "/api/view3d/show",
    operation_id="showView3D",
    summary="Show a run's trace at time t in the 3D view (replay)",
)
def show(request: Request, body: ShowRequest) -> ShowResult:
    job = _job(request, body.run)
    view = view_of(request)
    _trace(request, job)  # 409 before touching the scene
    _started(view)
    status = view.show(job, body.t)
    rt = _trace(request, job)
    k = int(status["tick"])
    row = rt.row(k)
    return ShowResult(
        mode=status["mode"],
        run=job.id,
        tick=k,
        t=float(rt.t[k]),
        state={c: (None if v != v else v) for c, v in row.items()},
        active=[Interval(**iv.to_json()) for iv in rt.active(k)],
    )


@router.get(
    "/api/runs/{run_id}/interference",
    operation_id="getRunInterference",
    summary="A run's interference: finger in object, object pushed, end-stop hits",
)
def get_interference(request: Request, run_id: RunId) -> InterferenceList:
    job = _job(request, run_id)
    rt = _trace(request, job)
    return InterferenceList(
        run=job.id,
        ticks=rt.ticks,
        duration=rt.duration,
        intervals=[Interval(**iv.to_json()) for iv in rt.intervals],
    )


@router.get(
    "/api/runs/{run_id}/replay.html",
    operation_id="getRunReplayHtml",
    summary="A run's 3D replay as one self-contained HTML file",
    response_class=Response,
    responses={200: {"content": {"text/html": {}}}},
)
def get_replay_html(
    request: Request,
    run_id: RunId,
    fps: Annotated[int, Query(ge=1, le=60)] = 30,
) -> Response:
    job = _job(request, run_id)
    rt = _trace(request, job)
    html = view_of(request).export_html(rt, fps)
    return Response(
        html,
        media_type="text/html; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="{job.id}-replay.html"'},
    )


@router.get("/viser", include_in_schema=False)
def viser_redirect(request: Request) -> RedirectResponse:
    query = request.url.query
    return RedirectResponse("/viser/" + (f"?{query}" if query else ""), status_code=307)


@router.get("/viser/", include_in_schema=False)
def viser_client(request: Request) -> FileResponse:
    _started(view_of(request))  # the page connects at once
    return FileResponse(
        client_index(), media_type="text/html", headers={"Cache-Control": "no-cache"}
    )


@router.websocket("/viser")
async def viser_socket(ws: WebSocket) -> None:
    from starlette.concurrency import run_in_threadpool

    view = view_of(ws)
    port: int = await run_in_threadpool(lambda: view.port)
    await proxy(ws, port, view.secret)
