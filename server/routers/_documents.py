"""The routes programs and libraries share, built once per kind: create, list, read any
revision, list revisions, apply operations, check, import, export, restore, and the
stream of accepted revisions (Server-Sent Events, server/events.py).

Handlers stay thin: they read from the storage, call `blocks` (load, apply_ops, check,
dumps) and write back with the base revision the client named. Every refusal is an
exception translated by `server.errors`.
"""

from __future__ import annotations

import json
import re
from collections.abc import AsyncIterator, Iterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response
from fastapi.sse import EventSourceResponse

from blocks import (
    STDLIB_DIR,
    Diagnostic,
    Diff,
    Document,
    LibraryLoader,
    apply_ops,
    check,
    document_from_json,
    dumps,
    loads,
    new_library,
    new_program,
    package_libraries,
)

from .. import history
from ..auth import revision_author
from ..errors import ERROR_RESPONSES, ApiError
from ..events import EventStreams, StreamStart, TooManyStreams, document_events, stream_start
from ..pool import CpuSlot, busy_responses
from ..ports import PortsCache
from ..storage import (
    ChangeKind,
    DocumentKind,
    NewRevision,
    NotFound,
    Revision,
    RevisionMeta,
    StaleRevision,
    Storage,
)
from ..wire import (
    NAME_PATTERN,
    CheckResult,
    CreateRequest,
    DocumentEventData,
    DocumentSummary,
    ErrorBody,
    HistoryEntry,
    HistoryResult,
    ImportRequest,
    OperationsRequest,
    OperationsResult,
    RestoreRequest,
    RevisionDocument,
    RevisionInfo,
    WriteResult,
)
from .deps import LoaderDep, PortsDep, SettingsDep, StorageDep, library_loader

NamePath = Annotated[str, Path(pattern=NAME_PATTERN, max_length=64)]
RevisionQuery = Annotated[
    int | None, Query(ge=1, le=2**53, description="A revision number; the latest if absent.")
]
RevisionPath = Annotated[int, Path(ge=1, le=2**53)]
AfterQuery = Annotated[
    int | None,
    Query(
        ge=0,
        le=2**53,
        description="Send the revisions after this one (0: all of them); the latest"
        " if absent. Last-Event-ID takes precedence.",
    ),
]
LastEventIdHeader = Annotated[
    str | None,
    Header(
        # checked by _resume_point (a refusal names header/last-event-id)
        json_schema_extra={"pattern": r"^[0-9]{0,16}$", "maxLength": 16},
        description="Standard SSE resumption: the id (a revision number) of the last event"
        " received; the stream replays the revisions after it. Empty: absent.",
    ),
]
_REVISION_ID = re.compile(r"[0-9]{1,16}")

_NAME_RE = re.compile(NAME_PATTERN)
PLURAL: dict[DocumentKind, str] = {"program": "programs", "library": "libraries"}


# --------------------------------------------------------------------------------------
# Helpers (no HTTP here)


def empty_document(kind: DocumentKind, name: str) -> Document:
    """A new, empty program (its two views and a start) or library."""
    return new_library(name) if kind == "library" else new_program(name)


def _info(meta: RevisionMeta) -> RevisionInfo:
    return RevisionInfo(
        revision=meta.revision,
        created_at=meta.created_at,
        change=meta.change,
        author=meta.author,
        comment=meta.comment,
        operation_count=meta.operation_count,
        restored_from=meta.restored_from,
    )


def _validated(kind: DocumentKind, data: dict[str, Any], name: str | None) -> Document:
    """A document sent by a client, checked to be storable under `name` as `kind`."""
    doc = document_from_json(data)
    if doc.kind != kind:
        raise ApiError(
            422,
            "invalid_document",
            f"this is a {doc.kind} document; store it under /api/{PLURAL[doc.kind]}",
            element="kind",
            rule="kind_mismatch",
        )
    if name is not None and doc.name != name:
        raise ApiError(
            422,
            "invalid_document",
            f"the document is named {doc.name!r}, not {name!r}",
            element="name",
            rule="name_mismatch",
        )
    if not _NAME_RE.match(doc.name):
        raise ApiError(
            422,
            "invalid_document",
            f"a stored document's name is an identifier (letters, digits, _): {doc.name!r}",
            element="name",
            rule="name_pattern",
        )
    return doc


def _diagnostics(doc: Document, loader: LibraryLoader) -> list[Diagnostic]:
    return check(doc, loader)


def _write_result(
    kind: DocumentKind,
    meta: RevisionMeta,
    doc: Document,
    text: str,
    loader: LibraryLoader,
    storage: Storage,
    ports: PortsCache,
) -> WriteResult:
    return WriteResult(
        name=meta.name,
        kind=kind,
        revision=meta.revision,
        info=_info(meta),
        document=json.loads(text),
        ports=ports.table((kind, meta.name, meta.revision), lambda: doc, storage, library_loader),
        diagnostics=_diagnostics(doc, loader),
    )


def _shipped(kind: DocumentKind, name: str) -> Document | None:
    return package_libraries(name, "") if kind == "library" else None


def _read(storage: Storage, kind: DocumentKind, name: str, revision: int | None) -> Revision:
    try:
        return storage.get_revision(kind, name, revision)
    except NotFound:
        shipped = _shipped(kind, name)
        if shipped is not None and revision is None:
            raise _ShippedLibrary(shipped) from None
        raise


class _ShippedLibrary(Exception):
    def __init__(self, doc: Document) -> None:
        self.doc = doc


def _stored_base(storage: Storage, kind: DocumentKind, name: str, base: int) -> int:
    """The latest revision, which must be `base` (else 409 before doing any work; the
    commit checks again, atomically)."""
    try:
        current = storage.latest_revision(kind, name)
    except NotFound:
        if _shipped(kind, name) is not None:
            raise ApiError(
                409,
                "read_only",
                f"library {name!r} is shipped with Dualflow and cannot be changed;"
                " create a stored library of that name to shadow it",
                element=name,
                rule="shipped_library",
            ) from None
        raise
    if current != base:
        raise StaleRevision(kind, name, base, current)
    return current


def _resume_point(after: int | None, last_event_id: str | None) -> int | None:
    """The revision a stream resumes after: Last-Event-ID (what an EventSource sends when it
    reconnects, newer than the URL's `after`), else `after`, else None (the latest)."""
    if last_event_id:
        if not _REVISION_ID.fullmatch(last_event_id) or int(last_event_id) > 2**53:
            raise ApiError(
                422,
                "invalid_request",
                "invalid request at header/last-event-id: Last-Event-ID is the id of an"
                f" event, a revision number (an integer from 0 to 2**53): {last_event_id[:40]!r}",
                element="header/last-event-id",
                rule="last_event_id",
            )
        return int(last_event_id)
    return after


def _streams(request: Request) -> EventStreams:
    streams: EventStreams = request.app.state.event_streams
    return streams


# --------------------------------------------------------------------------------------
# The router


def document_router(kind: DocumentKind, ids: dict[str, str]) -> APIRouter:
    """The routes of one resource; `ids` maps each route to its stable operation id."""
    plural = PLURAL[kind]
    router = APIRouter(prefix=f"/api/{plural}", tags=[plural], responses=ERROR_RESPONSES)

    def route_id(key: str) -> str:
        return ids[key]

    @router.get("", operation_id=route_id("list"), summary=f"List the {plural}")
    def list_documents(storage: StorageDep) -> list[DocumentSummary]:
        stored = [
            DocumentSummary(
                name=s.name,
                kind=kind,
                source="stored",
                latest_revision=s.latest_revision,
                updated_at=s.updated_at,
            )
            for s in storage.list_documents(kind)
        ]
        if kind == "library":
            names = {s.name for s in stored}
            for name in _shipped_library_names():
                if name not in names:
                    stored.append(
                        DocumentSummary(
                            name=name,
                            kind=kind,
                            source="shipped",
                            latest_revision=0,
                            updated_at=None,
                        )
                    )
        return stored

    @router.post(
        "",
        operation_id=route_id("create"),
        status_code=201,
        summary=f"Create a {kind} (empty, from a name, or imported from a document)",
    )
    def create_document(
        body: CreateRequest, storage: StorageDep, loader: LoaderDep, ports: PortsDep
    ) -> WriteResult:
        if body.document is not None:
            doc = _validated(kind, body.document, None)
            change: ChangeKind = "import"
        else:
            assert body.name is not None  # CreateRequest holds exactly one of the two
            doc = empty_document(kind, body.name)
            change = "create"
        text = dumps(doc)
        meta = storage.create(
            kind,
            doc.name,
            NewRevision(text, change, author=revision_author(body.author), comment=body.comment),
        )
        return _write_result(kind, meta, doc, text, loader, storage, ports)

    @router.get("/{name}", operation_id=route_id("get"), summary=f"Read a {kind} revision")
    def get_document(
        name: NamePath, storage: StorageDep, ports: PortsDep, revision: RevisionQuery = None
    ) -> RevisionDocument:
        try:
            rev = _read(storage, kind, name, revision)
        except _ShippedLibrary as shipped:
            doc = shipped.doc
            return RevisionDocument(
                name=name,
                kind=kind,
                source="shipped",
                revision=0,
                latest_revision=0,
                info=None,
                operations=None,
                document=doc.model_dump(mode="json"),
                ports=ports.table((kind, name, 0), lambda: doc, storage, library_loader),
            )
        latest = rev.meta.revision if revision is None else storage.latest_revision(kind, name)
        data = json.loads(rev.document)
        return RevisionDocument(
            name=name,
            kind=kind,
            source="stored",
            revision=rev.meta.revision,
            latest_revision=latest,
            info=_info(rev.meta),
            operations=rev.operations,
            document=data,
            ports=ports.table(
                (kind, name, rev.meta.revision),
                lambda: document_from_json(data),  # parsed once, for the answer too
                storage,
                library_loader,
            ),
        )

    @router.get(
        "/{name}/revisions",
        operation_id=route_id("revisions"),
        summary=f"List the revisions of a {kind}",
    )
    def list_revisions(name: NamePath, storage: StorageDep) -> list[RevisionInfo]:
        return [_info(m) for m in storage.list_revisions(kind, name)]

    @router.get(
        "/{name}/history",
        operation_id=route_id("history"),
        summary=f"The undo and redo stacks of one author's edits of a {kind}",
    )
    def get_history(
        name: NamePath,
        storage: StorageDep,
        author: Annotated[
            str,
            Query(
                min_length=1,
                max_length=200,
                description="The author whose gestures are replayed (an editor page's name).",
            ),
        ],
        depth: Annotated[
            int,
            Query(ge=1, le=history.MAX_DEPTH, description="Entries answered per stack at most."),
        ] = 50,
    ) -> HistoryResult:
        try:
            stacks = history.rebuild(storage, kind, name, revision_author(author), depth)
        except NotFound:
            if _shipped(kind, name) is not None:
                return HistoryResult(undo=[], redo=[])
            raise

        def entries(items: list[tuple[history.Entry, Diff]]) -> list[HistoryEntry]:
            return [HistoryEntry(label=e.label, revision=e.after, diff=d) for e, d in items]

        return HistoryResult(undo=entries(stacks.undo), redo=entries(stacks.redo))

    @router.post(
        "/{name}/operations",
        operation_id=route_id("operations"),
        summary=f"Apply editing operations to the latest revision of a {kind}",
    )
    def apply_operations(
        name: NamePath,
        body: OperationsRequest,
        storage: StorageDep,
        loader: LoaderDep,
        ports: PortsDep,
    ) -> OperationsResult:
        base = _stored_base(storage, kind, name, body.base_revision)
        before = loads(storage.get_revision(kind, name, base).document)
        result = apply_ops(before, body.operations, loader=loader)
        if result.document.name != name or result.document.kind != kind:
            raise ApiError(
                422,
                "operation_rejected",
                "operations cannot rename a stored document or change its kind",
                element="name",
                rule="not_allowed",
            )
        text = dumps(result.document)
        ops = [op.model_dump(mode="json") for op in body.operations]
        meta = storage.commit(
            kind,
            name,
            base,
            NewRevision(
                text,
                "operations",
                operations=ops,
                author=revision_author(body.author),
                comment=body.comment,
            ),
        )
        return OperationsResult(
            **_write_result(kind, meta, result.document, text, loader, storage, ports).model_dump(),
            diff=result.diff,
            created=list(result.created),
        )

    @router.put(
        "/{name}",
        operation_id=route_id("import"),
        summary=f"Import a whole document as the next revision of a {kind}",
    )
    def import_document(
        name: NamePath,
        body: ImportRequest,
        storage: StorageDep,
        loader: LoaderDep,
        ports: PortsDep,
    ) -> WriteResult:
        base = _stored_base(storage, kind, name, body.base_revision)
        doc = _validated(kind, body.document, name)
        text = dumps(doc)
        meta = storage.commit(
            kind,
            name,
            base,
            NewRevision(text, "import", author=revision_author(body.author), comment=body.comment),
        )
        return _write_result(kind, meta, doc, text, loader, storage, ports)

    @router.post(
        "/{name}/revisions/{revision}/restore",
        operation_id=route_id("restore"),
        summary=f"Make an old revision of a {kind} the latest again (as a new revision)",
    )
    def restore_revision(
        name: NamePath,
        revision: RevisionPath,
        body: RestoreRequest,
        storage: StorageDep,
        loader: LoaderDep,
        ports: PortsDep,
    ) -> WriteResult:
        base = _stored_base(storage, kind, name, body.base_revision)
        old = storage.get_revision(kind, name, revision)
        meta = storage.commit(
            kind,
            name,
            base,
            NewRevision(
                old.document,
                "restore",
                author=revision_author(body.author),
                comment=body.comment,
                restored_from=revision,
            ),
        )
        return _write_result(kind, meta, loads(old.document), old.document, loader, storage, ports)

    @router.get(
        "/{name}/check",
        operation_id=route_id("check"),
        summary=f"Check a {kind} revision: its diagnostics",
        responses=busy_responses(),
    )
    def check_document(
        name: NamePath,
        storage: StorageDep,
        loader: LoaderDep,
        _cpu: CpuSlot,
        revision: RevisionQuery = None,
    ) -> CheckResult:
        try:
            rev = _read(storage, kind, name, revision)
            doc, number = loads(rev.document), rev.meta.revision
        except _ShippedLibrary as shipped:
            doc, number = shipped.doc, 0
        diagnostics = _diagnostics(doc, loader)
        return CheckResult(
            name=name,
            kind=kind,
            revision=number,
            errors=sum(1 for d in diagnostics if d.severity == "error"),
            warnings=sum(1 for d in diagnostics if d.severity == "warning"),
            diagnostics=diagnostics,
        )

    @router.get(
        "/{name}/export",
        operation_id=route_id("export"),
        summary=f"Download a {kind} revision as canonical JSON",
        response_class=Response,
        responses={
            200: {
                "content": {"application/json": {"schema": {"type": "object"}}},
                "description": "The canonical JSON text of the document, as a download.",
            }
        },
    )
    def export_document(
        name: NamePath, storage: StorageDep, revision: RevisionQuery = None
    ) -> Response:
        try:
            rev = _read(storage, kind, name, revision)
            text, suffix = rev.document, f".r{rev.meta.revision}" if revision else ""
        except _ShippedLibrary as shipped:
            text, suffix = dumps(shipped.doc), ""
        return Response(
            content=text.encode("utf-8"),
            media_type="application/json",
            headers={"Content-Disposition": f'attachment; filename="{name}{suffix}.json"'},
        )

    def events_start(
        request: Request,
        name: NamePath,
        storage: StorageDep,
        settings: SettingsDep,
        after: AfterQuery = None,
        last_event_id: LastEventIdHeader = None,
    ) -> Iterator[StreamStart]:
        """Everything that can refuse a stream, before it starts (404, 422, 429); the
        stream's place under the limit is held until its response ends."""
        resume = _resume_point(after, last_event_id)
        latest = storage.latest_revision(kind, name)
        streams = _streams(request)
        try:
            streams.open()
        except TooManyStreams as exc:
            raise ApiError(429, "too_many_streams", str(exc), rule="max_event_streams") from None
        try:
            yield stream_start(kind, name, resume, latest, settings.max_event_replay)
        finally:
            streams.release()

    @router.get(
        "/{name}/events",
        operation_id=route_id("events"),
        summary=f"Follow the accepted revisions of a {kind} (Server-Sent Events)",
        response_class=EventSourceResponse,
        responses={429: {"model": ErrorBody, "description": "Too many event streams open"}},
    )
    async def follow_document(
        request: Request,
        storage: StorageDep,
        settings: SettingsDep,
        # a default, not Annotated: the dependency is local, the annotations are strings
        start: StreamStart = Depends(events_start),  # noqa: B008
    ) -> AsyncIterator[DocumentEventData]:
        # The items are ServerSentEvents (event name, id) sent as they are; the annotation
        # is the type of their `data`, for the OpenAPI document.
        async for event in document_events(
            storage,
            _streams(request),
            start,
            poll_s=settings.event_poll_s,
            heartbeat_s=settings.event_heartbeat_s,
            is_disconnected=request.is_disconnected,
        ):
            yield event  # type: ignore[misc]

    return router


def _shipped_library_names() -> list[str]:
    return sorted(
        p.stem
        for p in STDLIB_DIR.glob("*.json")
        if _NAME_RE.match(p.stem) and p.stem.isidentifier()
    )
