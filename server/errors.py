"""HTTP errors: one structured body for every refusal, never a traceback.

    {"error": {"code": ..., "message": ..., "element": ... | null, "rule": ... | null,
               "details": [{"location": ..., "message": ...}], "current_revision": ...}}

The exception handlers translate what `blocks` and the storage raise (DocumentError,
OperationError, NotFound, StaleRevision, …) so that handlers stay thin; two ASGI
middlewares bound the request size and turn anything unexpected into a bare 500.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from blocks import DocumentError, OperationError

from .storage import AlreadyExists, NotFound, StaleRevision
from .wire import ErrorBody, ErrorDetail, ErrorInfo

log = logging.getLogger("dualflow.server")

# Operation errors that mean "the document changed under you" rather than "this request
# can never work": a diff (undo/redo) that no longer applies.
_CONFLICT_OPERATION_CODES = frozenset({"diff_mismatch"})


class ApiError(Exception):
    def __init__(
        self,
        status: int,
        code: str,
        message: str,
        *,
        element: str | None = None,
        rule: str | None = None,
        details: Sequence[tuple[str, str]] = (),
        current_revision: int | None = None,
    ) -> None:
        super().__init__(message)
        self.status = status
        self.info = ErrorInfo(
            code=code,
            message=message,
            element=element,
            rule=rule,
            details=[ErrorDetail(location=loc, message=msg) for loc, msg in details],
            current_revision=current_revision,
        )


def error_response(
    status: int, info: ErrorInfo, headers: dict[str, str] | None = None
) -> JSONResponse:
    return JSONResponse(
        ErrorBody(error=info).model_dump(mode="json"), status_code=status, headers=headers
    )


def error_bytes(status: int, code: str, message: str) -> bytes:
    return json.dumps(ErrorBody(error=ErrorInfo(code=code, message=message)).model_dump()).encode()


# The error responses every route may give, for the OpenAPI.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorBody, "description": "Malformed JSON"},
    404: {"model": ErrorBody, "description": "Unknown document or revision"},
    409: {"model": ErrorBody, "description": "Stale base revision or name taken"},
    413: {"model": ErrorBody, "description": "Request body too large"},
    422: {"model": ErrorBody, "description": "Invalid request, document or operation"},
    500: {"model": ErrorBody, "description": "Internal error (no details)"},
}


# --------------------------------------------------------------------------------------
# Translations


# Steps pydantic adds to a location for the member of a union it tried
# (`constrained-str`, `function-after[...]`): not places in the request.
_UNION_TAG = re.compile(r"^[a-z]+(-[a-z]+)+(\[.*\])?$|^[a-z-]+\[.*\]$")


def _loc(loc: Sequence[Any]) -> str:
    return "/".join(str(p) for p in loc if not (isinstance(p, str) and _UNION_TAG.match(p)))


def _validation_error(exc: RequestValidationError) -> tuple[int, ErrorInfo]:
    errors = list(exc.errors())
    if any(e.get("type") == "json_invalid" for e in errors):
        first = next(e for e in errors if e.get("type") == "json_invalid")
        ctx = first.get("ctx") or {}
        reason = ctx.get("error", "") if isinstance(ctx, dict) else ""
        return 400, ErrorInfo(
            code="malformed_json",
            message=f"the request body is not valid JSON{': ' + str(reason) if reason else ''}",
            element=None,
            rule="json_invalid",
            details=[ErrorDetail(location=_loc(first.get("loc", ())), message=str(first["msg"]))],
        )
    details = [
        ErrorDetail(location=_loc(e.get("loc", ())), message=str(e.get("msg"))) for e in errors
    ]
    first = errors[0] if errors else {"loc": (), "msg": "invalid request", "type": "invalid"}
    where = _loc(first.get("loc", ())) or "(request)"
    return 422, ErrorInfo(
        code="invalid_request",
        message=f"invalid request at {where}: {first.get('msg')}",
        element=where,
        rule=str(first.get("type")),
        details=details[:50],
    )


def _document_error(exc: DocumentError) -> ErrorInfo:
    first = exc.errors[0][0] if exc.errors else None
    return ErrorInfo(
        code="invalid_document",
        message=exc.message,
        element=first or None,
        rule="document_schema",
        details=[
            ErrorDetail(location=loc or "(root)", message=msg) for loc, msg in exc.errors[:50]
        ],
    )


def _operation_error(exc: OperationError) -> tuple[int, ErrorInfo]:
    status = 409 if exc.code in _CONFLICT_OPERATION_CODES else 422
    return status, ErrorInfo(
        code="operation_rejected",
        message=exc.message,
        element=exc.element,
        rule=exc.code,
    )


def install(app: FastAPI) -> None:
    """Register the exception handlers (the middlewares are added by the app factory)."""

    async def api_error(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, ApiError)
        return error_response(exc.status, exc.info)

    async def validation(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        status, info = _validation_error(exc)
        return error_response(status, info)

    async def http(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        code = {404: "not_found", 405: "method_not_allowed", 413: "payload_too_large"}.get(
            exc.status_code, "http_error"
        )
        message = exc.detail if isinstance(exc.detail, str) else "request refused"
        headers = exc.headers
        status = exc.status_code
        if status in (404, 405):  # every method of the path, not the first route's only
            from .apischema import allowed_methods

            allow = allowed_methods(request.app, request.scope)
            # A documented path asked with a method it does not take: 405, also when the
            # request fell through to the editor's mount at `/` (GET /api/runs).
            if allow and request.method not in allow:
                status, code = 405, "method_not_allowed"
                message = f"{request.method} is not allowed here; allowed: {', '.join(allow)}"
            if allow and status == 405:  # a path the OpenAPI documents; else Starlette's own
                headers = {**(headers or {}), "Allow": ", ".join(allow)}
        return error_response(status, ErrorInfo(code=code, message=message), headers)

    async def not_found(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, NotFound)
        return error_response(
            404,
            ErrorInfo(code="not_found", message=str(exc), element=exc.name, rule=exc.kind),
        )

    async def stale(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StaleRevision)
        return error_response(
            409,
            ErrorInfo(
                code="stale_revision",
                message=f"{exc}: re-read revision {exc.current_revision} and retry",
                element=exc.name,
                rule="base_revision",
                current_revision=exc.current_revision,
            ),
        )

    async def exists(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, AlreadyExists)
        return error_response(
            409,
            ErrorInfo(
                code="already_exists",
                message=str(exc),
                element=exc.name,
                rule="unique_name",
                current_revision=exc.current_revision,
            ),
        )

    async def document(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, DocumentError)
        return error_response(422, _document_error(exc))

    async def operation(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, OperationError)
        status, info = _operation_error(exc)
        return error_response(status, info)

    app.add_exception_handler(ApiError, api_error)
    app.add_exception_handler(RequestValidationError, validation)
    app.add_exception_handler(StarletteHTTPException, http)
    app.add_exception_handler(NotFound, not_found)
    app.add_exception_handler(StaleRevision, stale)
    app.add_exception_handler(AlreadyExists, exists)
    app.add_exception_handler(DocumentError, document)
    app.add_exception_handler(OperationError, operation)


# --------------------------------------------------------------------------------------
# Middlewares


async def _send_error(send: Send, status: int, code: str, message: str) -> None:
    body = error_bytes(status, code, message)
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


class BodySizeLimit:
    """Refuse request bodies over `max_bytes` with 413: at once when Content-Length says
    so, otherwise by counting the bytes as they stream in (the body is buffered, at most
    `max_bytes`, before the app sees it)."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        too_large = f"the request body is larger than {self.max_bytes} bytes"
        for key, value in scope.get("headers", []):
            if key == b"content-length":
                try:
                    length = int(value)
                except ValueError:
                    await _send_error(send, 400, "bad_request", "invalid Content-Length")
                    return
                if length > self.max_bytes:
                    await _send_error(send, 413, "payload_too_large", too_large)
                    return
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                # The client went away before sending its body: nothing to answer.
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                await _send_error(send, 413, "payload_too_large", too_large)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        await self.app(scope, replaying(body, receive), send)


class LastResort:
    """Anything that escapes the handlers becomes a structured 500 with no internals (the
    traceback goes to the log only)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception:
            log.exception("internal error on %s %s", scope.get("method"), scope.get("path"))
            if not started:
                await _send_error(send, 500, "internal_error", "internal error: see the server log")


def replaying(body: bytes, receive: Receive) -> Receive:
    """A `receive` that hands on a body already read whole (by a middleware that had to
    look at it first), then the rest of the connection's messages."""
    replayed = False

    async def replay() -> Message:
        nonlocal replayed
        if not replayed:
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay
