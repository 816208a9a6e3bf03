"""Wire schemas: what travels over HTTP, kept apart from the document model and the
storage records. Documents travel as plain JSON objects in the canonical form
(`GET /api/schema` is their JSON Schema); they are validated by `blocks` so that a bad
document is reported with the location of the offending element."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic.json_schema import SkipJsonSchema

from blocks import Diagnostic, Diff, DocumentPorts, Operation

# A stored document's name, as it appears in URLs: an identifier (libraries are referred
# to as `lib.Name`, so no dots).
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]{0,63}$"
DocName = Annotated[str, Field(pattern=NAME_PATTERN, min_length=1, max_length=64)]
RevisionNumber = Annotated[int, Field(ge=1, le=2**53)]
Author = Annotated[str, Field(max_length=200)]
Comment = Annotated[str, Field(max_length=2000)]
DocumentJSON = Annotated[
    dict[str, Any],
    Field(description="A Dualflow document in its JSON form (GET /api/schema)."),
]
# Sent with every document answered, so that the editor draws it from the checker's
# rules (docs/api.md, "Ports").
PortsField = Annotated[
    DocumentPorts,
    Field(
        description="The out-ports of the document's control-flow nodes, the lengths"
        " of its instances' open arrays and the types of its type texts, as the checker"
        " resolves them (docs/api.md)."
    ),
]


class _Wire(BaseModel):
    model_config = ConfigDict(extra="forbid")


# --------------------------------------------------------------------------------------
# Errors


class ErrorDetail(_Wire):
    location: str = Field(description="Where in the request: e.g. body/document/name.")
    message: str


class ErrorInfo(_Wire):
    code: str = Field(description="Stable error code (docs/api.md).")
    message: str
    element: str | None = Field(
        default=None, description="The element (id or location) concerned, if any."
    )
    rule: str | None = Field(default=None, description="The rule broken, if one applies.")
    details: list[ErrorDetail] = []
    current_revision: int | None = Field(
        default=None, description="On 409: the latest revision, to re-read and retry on."
    )


class ErrorBody(_Wire):
    error: ErrorInfo


# --------------------------------------------------------------------------------------
# Revisions and documents


class RevisionInfo(_Wire):
    revision: int
    created_at: datetime
    change: Literal["create", "operations", "import", "restore", "seed"]
    author: str | None
    comment: str | None
    operation_count: int
    restored_from: int | None


class DocumentSummary(_Wire):
    name: str
    kind: Literal["program", "library"]
    source: Literal["stored", "shipped"]
    latest_revision: int = Field(description="0 for a library shipped with Dualflow.")
    updated_at: datetime | None


class RevisionDocument(_Wire):
    """One revision of a document (a shipped library is revision 0)."""

    name: str
    kind: Literal["program", "library"]
    source: Literal["stored", "shipped"]
    revision: int
    latest_revision: int
    info: RevisionInfo | None
    operations: list[dict[str, Any]] | None = Field(
        description="The operations that made this revision (null: import, restore, create)."
    )
    document: DocumentJSON
    ports: PortsField


class HistoryEntry(_Wire):
    label: str = Field(description="The gesture's label (the revision's comment).")
    revision: int = Field(description="The revision the gesture made.")
    diff: Diff = Field(description="What it changed: the diff of that revision's documents.")


class HistoryResult(_Wire):
    """An editor's undo and redo stacks rebuilt from the stored revisions (docs/editor.md,
    "Undo and redo"); each list is oldest first, its last entry the next to undo/redo."""

    undo: list[HistoryEntry]
    redo: list[HistoryEntry]


class WriteResult(_Wire):
    """The answer to every write: the new revision, its document and its diagnostics (a
    program that fails checking is stored and answered normally)."""

    name: str
    kind: Literal["program", "library"]
    revision: int
    info: RevisionInfo
    document: DocumentJSON
    ports: PortsField
    diagnostics: list[Diagnostic]


class OperationsResult(WriteResult):
    diff: Diff
    created: list[str] = Field(description="Ids of the elements the operations created.")


class CheckResult(_Wire):
    name: str
    kind: Literal["program", "library"]
    revision: int
    errors: int
    warnings: int
    diagnostics: list[Diagnostic]


# --------------------------------------------------------------------------------------
# Events (GET /api/programs/{name}/events, Server-Sent Events)


class RevisionEvent(_Wire):
    """`event: revision`, `id:` its number: one accepted revision of the document, sent
    once per stream and in order."""

    name: str
    kind: Literal["program", "library"]
    revision: int
    created_at: datetime
    change: Literal["create", "operations", "import", "restore", "seed"]
    author: str | None
    comment: str | None
    operations: list[dict[str, Any]] | None = Field(
        description="The operations stored with this revision, as applied (null: a revision"
        " made without operations: create, import, restore, seed; re-read the document)."
    )
    operation_count: int
    restored_from: int | None


class EventsReady(_Wire):
    """`event: ready`, `id:` = `after`: the first event of a stream that can resume; the
    revisions after `after` follow (the ones up to `latest_revision` at once)."""

    name: str
    kind: Literal["program", "library"]
    after: int = Field(description="The stream sends the revisions after this one.")
    latest_revision: int = Field(description="The latest revision when the stream opened.")


class EventsReset(_Wire):
    """`event: reset`, `id:` = `latest_revision`: the stream cannot bring the client up to
    date by replaying revisions; reload the document (revision `latest_revision` or
    later) and keep reading: the revisions after `latest_revision` follow."""

    name: str
    kind: Literal["program", "library"]
    after: int = Field(description="The revision the client asked to resume after.")
    latest_revision: int
    reason: Literal["replay_limit", "unknown_revision"] = Field(
        description="replay_limit: more than `max_replay` revisions to replay;"
        " unknown_revision: `after` is beyond the latest revision (another database?)."
    )
    max_replay: int


# The `data` of every event of a document's stream (for the OpenAPI; `event:` tells which).
DocumentEventData = RevisionEvent | EventsReady | EventsReset


# --------------------------------------------------------------------------------------
# Requests


def _no_default(schema: dict[str, Any]) -> None:
    schema.pop("default", None)


class CreateRequest(_Wire):
    """Create a document: either an empty one of this `name`, or from a whole `document`
    (an import; the name is the document's). Exactly one of the two."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "oneOf": [
                {"required": ["name"], "not": {"required": ["document"]}},
                {"required": ["document"], "not": {"required": ["name"]}},
            ]
        },
    )

    name: DocName | SkipJsonSchema[None] = Field(default=None, json_schema_extra=_no_default)
    document: DocumentJSON | SkipJsonSchema[None] = Field(
        default=None, json_schema_extra=_no_default
    )
    author: Author | None = None
    comment: Comment | None = None

    @model_validator(mode="before")
    @classmethod
    def _exactly_one(cls, data: Any) -> Any:
        if isinstance(data, dict):
            given = [k for k in ("name", "document") if data.get(k) is not None]
            if len(given) != 1 or any(data.get(k, 0) is None for k in ("name", "document")):
                raise ValueError("give either a name (an empty document) or a document")
        return data


class ImportRequest(_Wire):
    """Replace the document by a whole new one, as a new revision."""

    base_revision: RevisionNumber
    document: DocumentJSON
    author: Author | None = None
    comment: Comment | None = None


class OperationsRequest(_Wire):
    base_revision: RevisionNumber
    operations: Annotated[list[Operation], Field(min_length=1, max_length=10_000)]
    author: Author | None = None
    comment: Comment | None = None


class RestoreRequest(_Wire):
    base_revision: RevisionNumber
    author: Author | None = None
    comment: Comment | None = None


class DatabaseHealth(_Wire):
    """The database this process serves from, as it answered the health check."""

    kind: Literal["sqlite", "postgresql"]
    location: str = Field(description="the SQLite file, or the PostgreSQL URL without password")
    schema_version: int = Field(description="the schema's migration version (server/migrations.py)")
    server_version: str | None = Field(description="PostgreSQL's version; None for SQLite")


class ProcessHealth(_Wire):
    """Which server process answered (several may serve one database, docs/deploy.md)."""

    id: str
    pid: int
    host: str
    url: str
    started_at: str


class HealthInfo(_Wire):
    status: Literal["ok"]
    version: str
    database: DatabaseHealth
    process: ProcessHealth
