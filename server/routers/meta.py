"""/api/schema (the JSON Schema of the document format) and /api/health."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from blocks import json_schema

from ..errors import ERROR_RESPONSES
from ..wire import HealthInfo

router = APIRouter(prefix="/api", tags=["meta"], responses={500: ERROR_RESPONSES[500]})

VERSION = "0.1.0"


@router.get(
    "/schema",
    operation_id="getDocumentSchema",
    summary="The JSON Schema of the Dualflow document format",
)
def get_schema() -> dict[str, Any]:
    return json_schema()


@router.get("/health", operation_id="getHealth", summary="Liveness")
def get_health() -> HealthInfo:
    return HealthInfo(status="ok", version=VERSION)
