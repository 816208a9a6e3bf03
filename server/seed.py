"""Seeding: a fresh database receives the programs and libraries of examples/*.json."""

from __future__ import annotations

import logging
import re
from pathlib import Path

from blocks import DocumentError, dumps, load

from .storage import AlreadyExists, NewRevision, Storage
from .wire import NAME_PATTERN

log = logging.getLogger("dualflow.server")

SEEDED_KEY = "seeded"


def seed(storage: Storage, examples_dir: str | Path | None) -> list[str]:
    """Store every valid example document once, the first time a database is opened; an
    invalid file is skipped with a warning. Returns the names stored."""
    if storage.get_meta(SEEDED_KEY) is not None:
        return []
    stored: list[str] = []
    directory = Path(examples_dir) if examples_dir is not None else None
    if directory is not None and directory.is_dir():
        for path in sorted(directory.glob("*.json")):
            try:
                doc = load(path)
            except (OSError, DocumentError) as exc:
                log.warning("seeding: skipped %s: %s", path, exc)
                continue
            if not re.match(NAME_PATTERN, doc.name):
                log.warning("seeding: skipped %s: name %r is not an identifier", path, doc.name)
                continue
            try:
                storage.create(
                    doc.kind,
                    doc.name,
                    NewRevision(dumps(doc), "seed", comment=f"seeded from {path.name}"),
                )
            except AlreadyExists:
                log.warning("seeding: skipped %s: %s %r exists", path, doc.kind, doc.name)
                continue
            stored.append(doc.name)
            log.info("seeding: stored %s %r from %s", doc.kind, doc.name, path)
    storage.set_meta(SEEDED_KEY, ",".join(stored) or "-")
    return stored
