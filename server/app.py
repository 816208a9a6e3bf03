"""The app factory: composes settings, storage, routers, error handling and middlewares.

    create_app(settings, storage=None) -> FastAPI

No import-time singletons: each call builds a new app. Without a `storage` the one named
by `settings.database` is opened (and closed again at shutdown); a fresh database is
seeded with the example documents. Under uvicorn, serve it with `server.serving` so that
the open event streams end when the server shuts down.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Mapping
from contextlib import asynccontextmanager

from fastapi import FastAPI

from . import auth, errors, guard
from .apidocs import mount_api_docs
from .apischema import install_openapi
from .bounds import JsonGuard
from .checks import BackgroundChecks
from .doccache import DocumentCache
from .events import EventStreams
from .genpool import GeneratePool
from .jobs import Job, JobManager
from .pool import CpuPool
from .ports import PortsCache
from .processes import ProcessInfo
from .routers import cimport, codegen, drawings, libraries, meta, programs, runs, sweeps, view3d
from .routers.deps import library_loader
from .seed import seed
from .settings import Settings
from .static import mount_editor
from .storage import Storage, open_storage
from .sweeps import SweepManager
from .view3d import targets_from_document
from .view3d.service import View3D

DESCRIPTION = """Programs and libraries with their full revision history.

Every write names the revision it is based on (`base_revision`); a stale one is refused
with 409 and the current revision number, so no update is ever lost. Programs are edited
by logical operations applied to both views at once. A program that fails checking is a
normal answer carrying diagnostics; refusals carry a structured error body. See
docs/api.md.
"""


def create_app(settings: Settings | None = None, storage: Storage | None = None) -> FastAPI:
    settings = settings or Settings()
    owned = storage is None
    store: Storage = storage if storage is not None else open_storage(settings.database)
    seed(store, settings.examples_dir)
    jobs = JobManager()  # runs: child processes, stopped at shutdown
    # GET …/events, ended at shutdown; woken by the database's notifications when it
    # sends them (PostgreSQL: server/storage_pg.py), else polling it (server/events.py)
    change_feed = getattr(store, "change_feed", None)
    streams = EventStreams(settings.max_event_streams, change_feed() if change_feed else None)
    checks = BackgroundChecks(store, library_loader)  # large documents' diagnostics
    sweep_jobs = SweepManager(workers=settings.sweep_workers, keep=settings.max_sweeps)
    # code generation in child processes that open the same database (server/genpool.py)
    generate_pool = (
        GeneratePool(settings.generate_processes, settings.database)
        if owned and settings.generate_processes > 0
        else None
    )

    def targets_for(job: Job) -> Mapping[str, tuple[float, float]]:
        rev = store.get_revision("program", job.meta["program"], job.meta.get("revision"))
        return targets_from_document(rev.data)

    # The 3D view: its viser server starts with the app under `dualflow serve`
    # (view3d_at_startup), else on first use (the many apps of the tests cost nothing);
    # it stops at shutdown and follows the runs through the job manager.
    view = View3D(host="127.0.0.1", port=settings.view3d_port, targets_for=targets_for)
    jobs.add_listener(view.on_job_event)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        if settings.view3d_at_startup:
            await asyncio.to_thread(view.start)
        yield
        streams.close()
        checks.close()
        await asyncio.to_thread(jobs.shutdown)
        await asyncio.to_thread(sweep_jobs.shutdown)
        await asyncio.to_thread(view.stop)
        if generate_pool is not None:
            await asyncio.to_thread(generate_pool.close)
        if owned:
            store.close()

    app = FastAPI(
        title="Dualflow",
        version=meta.VERSION,
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,  # served from the project instead of a CDN (server/apidocs.py)
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.process = ProcessInfo.current(settings.url)  # runs' owner (server/processes.py)
    app.state.storage = store
    app.state.jobs = jobs
    app.state.sweeps = sweep_jobs
    app.state.event_streams = streams
    app.state.view3d = view
    app.state.ports = PortsCache()
    app.state.documents = DocumentCache(settings.document_cache_bytes)
    app.state.checks = checks
    app.state.cpu_pool = CpuPool(settings.cpu_workers, settings.cpu_queue)
    app.state.generate_pool = generate_pool
    errors.install(app)
    app.include_router(programs.router)
    app.include_router(libraries.router)
    app.include_router(drawings.router)
    app.include_router(meta.router)
    app.include_router(codegen.router)
    app.include_router(runs.router)
    app.include_router(sweeps.router)
    app.include_router(view3d.router)
    app.include_router(cimport.router)
    cimport.sources_root(settings)  # the imported C sources, found by the code generators
    auth.install(app, settings, store)  # /api/auth, and credentials on every route if on
    install_openapi(app)
    # Outermost last: the guard (Host, Origin) sees the request first, then the size limit,
    # then the JSON guard (server/bounds.py); the last resort catches all.
    app.add_middleware(errors.LastResort)
    app.add_middleware(
        JsonGuard, max_depth=settings.max_json_depth, max_values=settings.max_json_values
    )
    app.add_middleware(errors.BodySizeLimit, max_bytes=settings.max_body_bytes)
    guard.install(app, settings)
    mount_api_docs(app)
    mount_editor(app)  # last: the editor at /, after every API route
    return app
