"""Storage of programs and libraries with their full revision history.

`Storage` is the interface the handlers see; `SqliteStorage` is the embedded default,
`server/storage_pg.py` the PostgreSQL implementation of the same methods (`open_storage`
picks one by the URL); nothing above this module changes. Both have their schema from the
versioned steps of `server/migrations.py`.

Every change is a new revision numbered 1, 2, … per document. A write names the revision
it is based on and is refused with `StaleRevision` when that is no longer the latest; the
check and the insert happen in one transaction, so concurrent writers cannot lose an
update. A write that returns has been committed durably (`synchronous=FULL`).
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal, Protocol, runtime_checkable

DocumentKind = Literal["program", "library"]
ChangeKind = Literal["create", "operations", "import", "restore", "seed"]
CredentialKind = Literal["token", "session"]


class StorageError(Exception):
    """Base of the errors the storage reports to the handlers."""


class NotFound(StorageError):
    def __init__(self, kind: DocumentKind, name: str, revision: int | None = None) -> None:
        what = f"{kind} {name!r}" if revision is None else f"revision {revision} of {kind} {name!r}"
        super().__init__(f"there is no {what}")
        self.kind = kind
        self.name = name
        self.revision = revision


class AlreadyExists(StorageError):
    def __init__(self, kind: DocumentKind, name: str, current_revision: int) -> None:
        super().__init__(f"{kind} {name!r} already exists")
        self.kind = kind
        self.name = name
        self.current_revision = current_revision


class StaleRevision(StorageError):
    """The write was based on a revision that is no longer the latest."""

    def __init__(self, kind: DocumentKind, name: str, base: int, current: int) -> None:
        super().__init__(
            f"{kind} {name!r} is at revision {current}, the change was based on revision {base}"
        )
        self.kind = kind
        self.name = name
        self.base_revision = base
        self.current_revision = current


@dataclass(frozen=True)
class RevisionMeta:
    """One revision without its document."""

    kind: DocumentKind
    name: str
    revision: int
    created_at: datetime
    change: ChangeKind
    author: str | None
    comment: str | None
    operation_count: int
    restored_from: int | None


@dataclass(frozen=True)
class Revision:
    """One revision: the canonical document text and the operations that made it."""

    meta: RevisionMeta
    document: str
    operations: list[dict[str, Any]] | None


@dataclass(frozen=True)
class RevisionChange:
    """One revision without its document: its metadata and the operations that made it
    (what the event streams send)."""

    meta: RevisionMeta
    operations: list[dict[str, Any]] | None


@dataclass(frozen=True)
class DocumentSummary:
    kind: DocumentKind
    name: str
    latest_revision: int
    created_at: datetime
    updated_at: datetime


@dataclass(frozen=True)
class NewRevision:
    """What a write stores: the canonical document text and where it came from."""

    document: str
    change: ChangeKind
    operations: list[dict[str, Any]] | None = None
    author: str | None = None
    comment: str | None = None
    restored_from: int | None = None


@runtime_checkable
class Storage(Protocol):
    """What the server needs from a store of documents and their revisions."""

    def list_documents(self, kind: DocumentKind) -> list[DocumentSummary]: ...

    def latest_revision(self, kind: DocumentKind, name: str) -> int:
        """The number of the latest revision; raises NotFound."""
        ...

    def get_revision(self, kind: DocumentKind, name: str, revision: int | None = None) -> Revision:
        """A revision (the latest for None); raises NotFound."""
        ...

    def list_revisions(self, kind: DocumentKind, name: str) -> list[RevisionMeta]: ...

    def revisions_after(
        self, kind: DocumentKind, name: str, after: int, *, limit: int, max_bytes: int
    ) -> list[RevisionChange]:
        """The revisions numbered after+1, after+2, … in order (no gap), without their
        documents: at most `limit`, and no more once their operations' text passes
        `max_bytes` (but at least one when there is one); raises NotFound."""
        ...

    def create(self, kind: DocumentKind, name: str, new: NewRevision) -> RevisionMeta:
        """Store revision 1 of a new document; raises AlreadyExists."""
        ...

    def commit(
        self, kind: DocumentKind, name: str, base_revision: int, new: NewRevision
    ) -> RevisionMeta:
        """Store revision base_revision + 1 if base_revision is the latest, atomically;
        raises NotFound or StaleRevision."""
        ...

    def get_meta(self, key: str) -> str | None: ...

    # accounts (server/auth.py): users with password hashes, tokens and sessions
    def set_user(self, name: str, password_hash: str) -> bool: ...

    def user_password(self, name: str) -> str | None: ...

    def count_users(self) -> int: ...

    def add_credential(
        self,
        secret: str,
        kind: CredentialKind,
        user: str,
        label: str | None,
        expires_at: str | None,
    ) -> None: ...

    def credential_user(self, secret: str, kind: CredentialKind, now: str) -> str | None: ...

    def delete_credential(self, secret: str) -> None: ...

    def set_meta(self, key: str, value: str) -> None: ...

    def close(self) -> None: ...


# --------------------------------------------------------------------------------------
# URLs


def sqlite_path(url: str) -> Path:
    """The file of a database named by a path or a `sqlite:///path` URL (relative) or
    `sqlite:////abs/path` (absolute), as in SQLAlchemy."""
    if url.startswith("sqlite://"):
        rest = url[len("sqlite://") :]
        if not rest.startswith("/") or rest == "/":
            raise ValueError(
                f"a SQLite URL is sqlite:///relative/path or sqlite:////abs/path: {url!r}"
            )
        rest = rest[1:]
        if not rest or rest == ":memory:":
            raise ValueError("an in-memory database cannot keep revisions: name a file")
        return Path(rest)
    if "://" in url:
        raise ValueError(f"unsupported database URL {url!r}")
    if url in ("", ":memory:"):
        raise ValueError("an in-memory database cannot keep revisions: name a file")
    return Path(url)


def is_postgres_url(url: str) -> bool:
    return url.startswith(("postgresql://", "postgres://"))


def open_storage(url: str) -> Storage:
    """The storage named by a database URL or path: `postgresql://…` is PostgreSQL
    (server/storage_pg.py), anything else a SQLite file."""
    if is_postgres_url(url):
        from .storage_pg import PostgresStorage  # imports this module; needs psycopg

        return PostgresStorage(url)
    return SqliteStorage(sqlite_path(url))


# --------------------------------------------------------------------------------------
# SQLite

# The schema (tables meta, documents, revisions, users, credentials) is created and
# upgraded by the versioned steps of server/migrations.py, shared with PostgreSQL.


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


class SqliteStorage:
    """SQLite in WAL mode, one connection per thread, `synchronous=FULL` so that an
    acknowledged write survives a crash of the process or the machine. Writes start with
    `BEGIN IMMEDIATE` (the database write lock) and are serialised in the process by a
    lock as well, so check-and-insert is atomic across threads and processes."""

    def __init__(self, path: str | Path, *, busy_timeout_s: float = 30.0) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._busy_timeout_s = busy_timeout_s
        self._local = threading.local()
        self._connections: list[sqlite3.Connection] = []
        self._connections_lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._generation = 0
        from .migrations import upgrade_sqlite  # imports this module

        with self._write_lock:
            upgrade_sqlite(self._connection())

    # -- connections -------------------------------------------------------------------

    def _connection(self) -> sqlite3.Connection:
        # Thread-local connections, tagged with the generation they belong to: after
        # close() every thread opens a fresh one on next use.
        held: tuple[int, sqlite3.Connection] | None = getattr(self._local, "con", None)
        if held is not None and held[0] == self._generation:
            return held[1]
        con = sqlite3.connect(
            self.path,
            timeout=self._busy_timeout_s,
            isolation_level=None,  # explicit transactions only
            check_same_thread=False,
        )
        con.execute("PRAGMA journal_mode=WAL")
        con.execute("PRAGMA synchronous=FULL")
        con.execute("PRAGMA foreign_keys=ON")
        con.execute(f"PRAGMA busy_timeout={int(self._busy_timeout_s * 1000)}")
        with self._connections_lock:
            self._connections.append(con)
            self._local.con = (self._generation, con)
        return con

    @contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction: committed on success, rolled back on any error."""
        con = self._connection()
        with self._write_lock:
            con.execute("BEGIN IMMEDIATE")
            try:
                yield con
            except BaseException:
                con.execute("ROLLBACK")
                raise
            con.execute("COMMIT")

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        """One read transaction: a consistent snapshot."""
        con = self._connection()
        con.execute("BEGIN")
        try:
            yield con
        finally:
            con.execute("COMMIT")

    def close(self) -> None:
        """Close every connection (a later call opens new ones)."""
        with self._connections_lock:
            self._generation += 1
            for con in self._connections:
                with contextlib.suppress(sqlite3.ProgrammingError):
                    con.close()
            self._connections.clear()

    # -- reading -----------------------------------------------------------------------

    def list_documents(self, kind: DocumentKind) -> list[DocumentSummary]:
        with self._read() as con:
            rows = con.execute(
                "SELECT name, latest, created_at, updated_at FROM documents"
                " WHERE kind = ? ORDER BY name",
                (kind,),
            ).fetchall()
        return [
            DocumentSummary(
                kind=kind,
                name=name,
                latest_revision=latest,
                created_at=datetime.fromisoformat(created),
                updated_at=datetime.fromisoformat(updated),
            )
            for name, latest, created, updated in rows
        ]

    def latest_revision(self, kind: DocumentKind, name: str) -> int:
        with self._read() as con:
            return self._latest(con, kind, name)

    @staticmethod
    def _latest(con: sqlite3.Connection, kind: DocumentKind, name: str) -> int:
        row = con.execute(
            "SELECT latest FROM documents WHERE kind = ? AND name = ?", (kind, name)
        ).fetchone()
        if row is None:
            raise NotFound(kind, name)
        return int(row[0])

    _COLUMNS = "revision, created_at, change, author, comment, operations, restored_from"

    @classmethod
    def _meta(cls, kind: DocumentKind, name: str, row: tuple[Any, ...]) -> RevisionMeta:
        ops = json.loads(row[5]) if row[5] is not None else None
        return cls._meta_of(kind, name, row, ops)

    @staticmethod
    def _meta_of(
        kind: DocumentKind, name: str, row: tuple[Any, ...], ops: list[Any] | None
    ) -> RevisionMeta:
        revision, created, change, author, comment, _, restored_from = row[:7]
        return RevisionMeta(
            kind=kind,
            name=name,
            revision=int(revision),
            created_at=datetime.fromisoformat(created),
            change=change,
            author=author,
            comment=comment,
            operation_count=len(ops) if ops is not None else 0,
            restored_from=restored_from,
        )

    def get_revision(self, kind: DocumentKind, name: str, revision: int | None = None) -> Revision:
        with self._read() as con:
            if revision is None:
                revision = self._latest(con, kind, name)
            row = con.execute(
                f"SELECT {self._COLUMNS}, document FROM revisions"
                " WHERE kind = ? AND name = ? AND revision = ?",
                (kind, name, revision),
            ).fetchone()
            if row is None:
                self._latest(con, kind, name)  # NotFound for the document itself first
                raise NotFound(kind, name, revision)
        ops = json.loads(row[5]) if row[5] is not None else None
        return Revision(meta=self._meta(kind, name, row), document=row[7], operations=ops)

    def list_revisions(self, kind: DocumentKind, name: str) -> list[RevisionMeta]:
        with self._read() as con:
            self._latest(con, kind, name)
            rows = con.execute(
                f"SELECT {self._COLUMNS} FROM revisions"
                " WHERE kind = ? AND name = ? ORDER BY revision",
                (kind, name),
            ).fetchall()
        return [self._meta(kind, name, row) for row in rows]

    def revisions_after(
        self, kind: DocumentKind, name: str, after: int, *, limit: int, max_bytes: int
    ) -> list[RevisionChange]:
        out: list[RevisionChange] = []
        size = 0
        with self._read() as con:
            self._latest(con, kind, name)
            rows = con.execute(
                f"SELECT {self._COLUMNS} FROM revisions"
                " WHERE kind = ? AND name = ? AND revision > ? ORDER BY revision LIMIT ?",
                (kind, name, after, limit),
            )
            try:
                for row in rows:
                    if int(row[0]) != after + len(out) + 1 or (out and size > max_bytes):
                        break  # revisions are numbered without gaps: never cross one
                    size += len(row[5] or "")
                    ops = json.loads(row[5]) if row[5] is not None else None
                    meta = self._meta_of(kind, name, row, ops)
                    out.append(RevisionChange(meta=meta, operations=ops))
            finally:
                rows.close()
        return out

    # -- writing -----------------------------------------------------------------------

    @staticmethod
    def _insert(
        con: sqlite3.Connection, kind: DocumentKind, name: str, revision: int, new: NewRevision
    ) -> RevisionMeta:
        now = _now()
        ops = json.dumps(new.operations, ensure_ascii=False) if new.operations is not None else None
        con.execute(
            "INSERT INTO revisions (kind, name, revision, created_at, change, author, comment,"
            " operations, restored_from, document) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                kind,
                name,
                revision,
                now,
                new.change,
                new.author,
                new.comment,
                ops,
                new.restored_from,
                new.document,
            ),
        )
        return RevisionMeta(
            kind=kind,
            name=name,
            revision=revision,
            created_at=datetime.fromisoformat(now),
            change=new.change,
            author=new.author,
            comment=new.comment,
            operation_count=len(new.operations) if new.operations is not None else 0,
            restored_from=new.restored_from,
        )

    def create(self, kind: DocumentKind, name: str, new: NewRevision) -> RevisionMeta:
        with self._write() as con:
            row = con.execute(
                "SELECT latest FROM documents WHERE kind = ? AND name = ?", (kind, name)
            ).fetchone()
            if row is not None:
                raise AlreadyExists(kind, name, int(row[0]))
            now = _now()
            con.execute(
                "INSERT INTO documents (kind, name, latest, created_at, updated_at)"
                " VALUES (?, ?, 1, ?, ?)",
                (kind, name, now, now),
            )
            return self._insert(con, kind, name, 1, new)

    def commit(
        self, kind: DocumentKind, name: str, base_revision: int, new: NewRevision
    ) -> RevisionMeta:
        with self._write() as con:
            current = self._latest(con, kind, name)
            if current != base_revision:
                raise StaleRevision(kind, name, base_revision, current)
            meta = self._insert(con, kind, name, current + 1, new)
            updated = con.execute(
                "UPDATE documents SET latest = ?, updated_at = ?"
                " WHERE kind = ? AND name = ? AND latest = ?",
                (current + 1, meta.created_at.isoformat(), kind, name, current),
            )
            if updated.rowcount != 1:  # pragma: no cover - guarded by the write lock
                raise StaleRevision(kind, name, base_revision, self._latest(con, kind, name))
            return meta

    # -- metadata ----------------------------------------------------------------------

    def get_meta(self, key: str) -> str | None:
        with self._read() as con:
            row = con.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else str(row[0])

    def set_meta(self, key: str, value: str) -> None:
        with self._write() as con:
            con.execute(
                "INSERT INTO meta (key, value) VALUES (?, ?)"
                " ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                (key, value),
            )

    # -- accounts ----------------------------------------------------------------------

    def set_user(self, name: str, password_hash: str) -> bool:
        """Add a user or replace its password hash; whether the user is new."""
        with self._write() as con:
            new = con.execute("SELECT 1 FROM users WHERE name = ?", (name,)).fetchone() is None
            con.execute(
                "INSERT INTO users (name, password, created_at) VALUES (?, ?, ?)"
                " ON CONFLICT (name) DO UPDATE SET password = excluded.password",
                (name, password_hash, _now()),
            )
        return new

    def user_password(self, name: str) -> str | None:
        with self._read() as con:
            row = con.execute("SELECT password FROM users WHERE name = ?", (name,)).fetchone()
        return None if row is None else str(row[0])

    def count_users(self) -> int:
        with self._read() as con:
            return int(con.execute("SELECT count(*) FROM users").fetchone()[0])

    def add_credential(
        self,
        secret: str,
        kind: CredentialKind,
        user: str,
        label: str | None,
        expires_at: str | None,
    ) -> None:
        with self._write() as con:
            con.execute(
                "INSERT INTO credentials (secret, kind, user, label, created_at, expires_at)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                (secret, kind, user, label, _now(), expires_at),
            )

    def credential_user(self, secret: str, kind: CredentialKind, now: str) -> str | None:
        """The user of an unexpired credential (`now` and `expires_at` are ISO UTC)."""
        with self._read() as con:
            row = con.execute(
                "SELECT user FROM credentials WHERE secret = ? AND kind = ?"
                " AND (expires_at IS NULL OR expires_at > ?)",
                (secret, kind, now),
            ).fetchone()
        return None if row is None else str(row[0])

    def delete_credential(self, secret: str) -> None:
        with self._write() as con:
            con.execute("DELETE FROM credentials WHERE secret = ?", (secret,))
