"""The `db` subcommand of `dualflow` (wired in by `register`).

    dualflow db upgrade [--db URL]              apply the missing schema migrations
    dualflow db copy --from URL --to URL        every program and library with its full
                                                history, the seeding marker, users and
                                                tokens, into an empty database

`copy` reads each document's revisions in order and writes them with their numbers, times,
authors, comments and operations unchanged (through `copy_into`, below), so a server on the
copy answers every GET as one on the original did. The target must hold no document yet:
a copy never merges two histories. Stop the servers on the source first (a write during
the copy would be missed).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from datetime import datetime
from typing import Any

from .migrations import LATEST, SchemaTooNew
from .settings import Settings
from .storage import (
    DocumentKind,
    SqliteStorage,
    Storage,
    StorageError,
    is_postgres_url,
    open_storage,
    sqlite_path,
)

KINDS: tuple[DocumentKind, ...] = ("program", "library")


def _url(given: str | None) -> str:
    return given or Settings.from_env().database


def _open(url: str, what: str) -> Storage | None:
    try:
        if not is_postgres_url(url) and what == "source" and not sqlite_path(url).is_file():
            print(f"dualflow db: there is no database at {sqlite_path(url)}", file=sys.stderr)
            return None
        return open_storage(url)
    except (ValueError, StorageError, SchemaTooNew, OSError) as exc:
        print(f"dualflow db: cannot open the {what} database {url!r}: {exc}", file=sys.stderr)
        return None


def upgrade(args: argparse.Namespace) -> int:
    storage = _open(_url(args.db), "database")  # opening applies the missing steps
    if storage is None:
        return 2
    storage.close()
    print(f"the database is at schema version {LATEST}")
    return 0


def copy(args: argparse.Namespace) -> int:
    source = _open(args.source, "source")
    if source is None:
        return 2
    target = _open(args.target, "target")
    if target is None:
        source.close()
        return 2
    try:
        counts = copy_into(source, target)
    except CopyRefused as exc:
        print(f"dualflow db copy: {exc}", file=sys.stderr)
        return 1
    finally:
        source.close()
        target.close()
    print(
        f"copied {counts['program']} programs and {counts['library']} libraries"
        f" ({counts['revisions']} revisions) and {counts['users']} users"
    )
    return 0


class CopyRefused(Exception):
    pass


def copy_into(source: Storage, target: Storage) -> dict[str, int]:
    """Copy every document with its whole history, the meta entries and the accounts;
    the target must have no document."""
    for kind in KINDS:
        if target.list_documents(kind):
            raise CopyRefused(
                f"the target already holds {kind}s: a copy goes into an empty database"
            )
    counts = {"program": 0, "library": 0, "revisions": 0, "users": 0}
    for kind in KINDS:
        for summary in source.list_documents(kind):
            rows = [
                source.get_revision(kind, summary.name, meta.revision)
                for meta in source.list_revisions(kind, summary.name)
            ]
            _write_history(target, kind, summary.name, rows, summary.created_at, summary.updated_at)
            counts[kind] += 1
            counts["revisions"] += len(rows)
    for key, value in _rows(source, "SELECT key, value FROM meta"):
        target.set_meta(key, value)
    for name, password in _rows(source, "SELECT name, password FROM users ORDER BY name"):
        target.set_user(name, password)
        counts["users"] += 1
    credentials = 'SELECT secret, kind, "user", label, expires_at FROM credentials'
    for secret, kind, user, label, expires in _rows(source, credentials):
        target.add_credential(secret, kind, user, label, expires)
    return counts


def _rows(storage: Storage, sql: str) -> list[tuple[Any, ...]]:
    """Rows of a table the Storage interface has no listing for (meta, accounts)."""
    if isinstance(storage, SqliteStorage):
        with storage._read() as con:
            return [tuple(r) for r in con.execute(sql).fetchall()]
    with storage._tx() as con:  # type: ignore[attr-defined]  # PostgresStorage
        return [tuple(r) for r in con.execute(sql).fetchall()]


def _iso(t: datetime) -> str:
    return t.isoformat(timespec="microseconds")  # as the storages write times


def _write_history(
    target: Storage,
    kind: DocumentKind,
    name: str,
    rows: list[Any],
    created_at: datetime,
    updated_at: datetime,
) -> None:
    """One document's revisions as they are (numbers, times, authors, operations), in one
    transaction of the target."""
    times = (_iso(created_at), _iso(updated_at))
    if isinstance(target, SqliteStorage):
        with target._write() as con:
            _insert_all(con, "?", kind, name, rows, *times)
        return
    from .storage_pg import to_pg_text  # a comment or author with NUL, as it stores them

    with target._tx() as con:  # type: ignore[attr-defined]  # PostgresStorage
        _insert_all(con, "%s", kind, name, rows, *times, text=to_pg_text)


def _insert_all(
    con: Any,
    mark: str,
    kind: DocumentKind,
    name: str,
    rows: list[Any],
    created_at: str,
    updated_at: str,
    text: Callable[[str | None], str | None] = lambda t: t,
) -> None:
    marks = ", ".join([mark] * 5)
    con.execute(
        f"INSERT INTO documents (kind, name, latest, created_at, updated_at) VALUES ({marks})",
        (kind, name, rows[-1].meta.revision, created_at, updated_at),
    )
    marks = ", ".join([mark] * 10)
    for rev in rows:
        m = rev.meta
        ops = json.dumps(rev.operations, ensure_ascii=False) if rev.operations is not None else None
        con.execute(
            "INSERT INTO revisions (kind, name, revision, created_at, change, author, comment,"
            f" operations, restored_from, document) VALUES ({marks})",
            (
                kind,
                name,
                m.revision,
                _iso(m.created_at),
                m.change,
                text(m.author),
                text(m.comment),
                ops,
                m.restored_from,
                rev.document,
            ),
        )


def register(subparsers: Any) -> None:
    """Add `db` to the `dualflow` subcommands (an argparse `add_subparsers()` object)."""
    p = subparsers.add_parser(
        "db",
        help="the database: upgrade its schema, copy it to another (docs/deploy.md)",
        description="Schema migrations and copies between databases (SQLite, PostgreSQL).",
    )
    sub = p.add_subparsers(dest="db_command", required=True)
    u = sub.add_parser("upgrade", help="apply the missing schema migrations")
    u.add_argument("--db", default=None, metavar="URL", help="database (default $DUALFLOW_DB)")
    u.set_defaults(func=upgrade)
    c = sub.add_parser(
        "copy", help="copy every program and library with its full history into an empty database"
    )
    c.add_argument("--from", dest="source", required=True, metavar="URL", help="source database")
    c.add_argument("--to", dest="target", required=True, metavar="URL", help="target database")
    c.set_defaults(func=copy)
