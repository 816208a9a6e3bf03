"""/api/schema (the JSON Schema of the document format) and /api/health."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from fastapi import APIRouter, Request

from blocks import json_schema

from ..errors import ERROR_RESPONSES, ApiError, ErrorBody
from ..migrations import schema_version
from ..storage import SqliteStorage, Storage
from ..wire import DatabaseHealth, HealthInfo, ProcessHealth

router = APIRouter(prefix="/api", tags=["meta"], responses={500: ERROR_RESPONSES[500]})

VERSION = "0.1.0"


@router.get(
    "/schema",
    operation_id="getDocumentSchema",
    summary="The JSON Schema of the Dualflow document format",
)
def get_schema() -> dict[str, Any]:
    return json_schema()


@router.get(
    "/health",
    operation_id="getHealth",
    summary="Liveness: the database answers; which database and which server process",
    responses={503: {"model": ErrorBody, "description": "The database does not answer"}},
)
def get_health(request: Request) -> HealthInfo:
    store: Storage = request.app.state.storage
    try:
        database = _database(store)
    except Exception as exc:  # any failure of the database is the answer here
        raise ApiError(
            503, "database_unavailable", f"the database does not answer: {type(exc).__name__}"
        ) from None
    process = ProcessHealth(**asdict(request.app.state.process))
    return HealthInfo(status="ok", version=VERSION, database=database, process=process)


def _database(store: Storage) -> DatabaseHealth:
    if isinstance(store, SqliteStorage):
        return DatabaseHealth(
            kind="sqlite",
            location=str(store.path),
            schema_version=schema_version(store),
            server_version=None,
        )
    return DatabaseHealth(
        kind="postgresql",
        location=str(getattr(store, "description", "postgresql")),
        schema_version=schema_version(store),
        server_version=store.server_version(),  # type: ignore[attr-defined]
    )
