"""Reading and writing documents: canonical JSON, format migrations, the JSON Schema."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from ._model import FORMAT, FORMAT_VERSION, Document


class DocumentError(ValueError):
    """A document that cannot be read at all (not JSON, wrong shape, unknown version).
    `errors` lists (location, message) pairs naming the offending element."""

    def __init__(self, message: str, errors: list[tuple[str, str]] | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.errors = errors or []


# Migration hook: MIGRATIONS[n] turns a format-n document (plain JSON) into format n+1.
# Add one function per format change, never edit an old one; tests keep a sample of each
# old format.
MIGRATIONS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {}


def migrate(raw: dict[str, Any]) -> dict[str, Any]:
    version = raw.get("format_version", FORMAT_VERSION)
    if not isinstance(version, int) or version < 1:
        raise DocumentError(f"format_version must be a positive integer, got {version!r}")
    if version > FORMAT_VERSION:
        raise DocumentError(
            f"document format {version} is newer than this Dualflow ({FORMAT_VERSION})"
        )
    while version < FORMAT_VERSION:
        step = MIGRATIONS.get(version)
        if step is None:
            raise DocumentError(f"no migration from document format {version}")
        raw = step(raw)
        version += 1
        raw["format_version"] = version
    return raw


def _location(loc: tuple[Any, ...]) -> str:
    return "/".join(str(p) for p in loc)


def document_from_json(data: Any) -> Document:
    """Validate plain JSON data (already parsed) as a document, migrating old formats."""
    if not isinstance(data, dict):
        raise DocumentError("a document is a JSON object")
    if data.get("format", FORMAT) != FORMAT:
        raise DocumentError(f"not a Dualflow document (format {data.get('format')!r})")
    data = migrate(dict(data))
    try:
        return Document.model_validate(data)
    except ValidationError as exc:
        errors = [(_location(e["loc"]), e["msg"]) for e in exc.errors()]
        first = errors[0] if errors else ("", "invalid")
        raise DocumentError(
            f"invalid document at {first[0] or '(root)'}: {first[1]}", errors
        ) from None


def loads(text: str | bytes) -> Document:
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DocumentError(f"not valid JSON: {exc}") from None
    return document_from_json(data)


def load(path: str | Path) -> Document:
    return loads(Path(path).read_bytes())


def document_to_json(doc: Document) -> dict[str, Any]:
    return doc.model_dump(mode="json")


def dumps(doc: Document) -> str:
    """Canonical text: stable key order, two-space indent, final newline, so that a
    rebuilt document can be compared byte for byte."""
    return canonical_text(document_to_json(doc))


def canonical_text(data: dict[str, Any]) -> str:
    """The canonical text of a document's JSON tree (`document_to_json`'s form), without
    validating it again: what `dumps` writes."""
    return json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def dump(doc: Document, path: str | Path) -> None:
    Path(path).write_text(dumps(doc), encoding="utf-8")


def json_schema() -> dict[str, Any]:
    schema = Document.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "Dualflow document"
    return schema
