"""The PostgreSQL storage: the `Storage` of server/storage.py on psycopg 3 and its pool.

    PostgresStorage(url)    a pool of connections to `postgresql://user@host/db`; the
                            schema upgraded on open (server/migrations.py)
    ChangeFeed              one LISTEN connection per server process: every accepted
                            write's notification, handed to the event streams
                            (server/events.py)

Every write is one transaction, and `create` and `commit` are one statement each, so one
round trip to the database (the pool's connections are in autocommit: a statement is its
own transaction). `commit` is a conditional update of the document's row
(`UPDATE documents SET latest = base + 1 … WHERE latest = base`) whose returned row feeds
the insert of the revision and its `NOTIFY dualflow_revisions`: the update locks the row
until the statement committed, and a concurrent write on the same base waits for that
lock, then finds `latest` changed and updates nothing, so of several processes writing on
one base one wins and the others get `StaleRevision` (409) once it committed; revision
numbers are `latest + 1` under that lock, gap-free per document. The notification is
sent on commit, so it goes out exactly when the revision is visible (and never for a
rolled-back one). Reads are one statement or a few, each its own transaction (READ
COMMITTED: a stored revision never changes). Acknowledged writes are durable as PostgreSQL
commits them (`synchronous_commit` as the server is configured, on by default): the
answer to a statement in autocommit comes after its commit.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import datetime
from typing import Any

import psycopg
from psycopg_pool import ConnectionPool

from .migrations import upgrade_postgres
from .storage import (
    AlreadyExists,
    CredentialKind,
    DocumentKind,
    DocumentSummary,
    NewRevision,
    NotFound,
    Revision,
    RevisionChange,
    RevisionMeta,
    StaleRevision,
    StorageError,
    _now,
    replay_deltas,
)

log = logging.getLogger(__name__)

CHANNEL = "dualflow_revisions"


def redacted(url: str) -> str:
    """The URL without its password (for logs and /api/health)."""
    try:
        info = psycopg.conninfo.conninfo_to_dict(url)
    except psycopg.ProgrammingError:
        return "postgresql://…"
    host = info.get("host") or "localhost"
    port = f":{info['port']}" if info.get("port") else ""
    user = f"{info['user']}@" if info.get("user") else ""
    return f"postgresql://{user}{host}{port}/{info.get('dbname') or ''}"


# PostgreSQL's text cannot hold NUL, which a revision's comment and author may (they are
# free text: SQLite stores them as they came). Such a text, and one that starts with the
# marker itself, is stored as the marker followed by its JSON form; every other text as
# it is (so what older versions wrote reads back unchanged).
_MARK = "\ue000"


def to_pg_text(text: str | None) -> str | None:
    if text is None or ("\x00" not in text and not text.startswith(_MARK)):
        return text
    return _MARK + json.dumps(text)


def from_pg_text(text: str | None) -> str | None:
    if text is None or not text.startswith(_MARK):
        return text
    return str(json.loads(text[1:]))


class PostgresStorage:
    """PostgreSQL through a psycopg connection pool (`pool_size` connections at most)."""

    def __init__(self, url: str, *, pool_size: int = 8, timeout_s: float = 30.0) -> None:
        self.url = url
        try:
            with psycopg.connect(url, autocommit=True, connect_timeout=10) as con:
                upgrade_postgres(con)
        except psycopg.OperationalError as exc:
            raise StorageError(f"cannot connect to {redacted(url)}: {exc}") from exc
        self._pool = ConnectionPool(
            url,
            min_size=1,
            max_size=pool_size,
            timeout=timeout_s,
            open=True,
            name="dualflow",
            kwargs={"autocommit": True},  # one statement, one transaction, one round trip
        )

    @property
    def description(self) -> str:
        return redacted(self.url)

    def close(self) -> None:
        self._pool.close()

    @contextmanager
    def _tx(self) -> Iterator[psycopg.Connection[Any]]:
        """One transaction on a pooled connection: committed on success, else rolled back."""
        with self._pool.connection() as con, con.transaction():
            yield con

    @contextmanager
    def _con(self) -> Iterator[psycopg.Connection[Any]]:
        """A pooled connection in autocommit: each statement is its own transaction."""
        with self._pool.connection() as con:
            yield con

    def server_version(self) -> str:
        with self._con() as con:
            row = con.execute("SHOW server_version").fetchone()
        return str(row[0]) if row else "?"

    # -- reading -----------------------------------------------------------------------

    def list_documents(self, kind: DocumentKind) -> list[DocumentSummary]:
        with self._con() as con:
            rows = con.execute(
                "SELECT name, latest, created_at, updated_at FROM documents"
                ' WHERE kind = %s ORDER BY name COLLATE "C"',
                (kind,),
            ).fetchall()
        return [
            DocumentSummary(
                kind=kind,
                name=name,
                latest_revision=int(latest),
                created_at=datetime.fromisoformat(created),
                updated_at=datetime.fromisoformat(updated),
            )
            for name, latest, created, updated in rows
        ]

    @staticmethod
    def _latest(con: psycopg.Connection[Any], kind: DocumentKind, name: str) -> int:
        row = con.execute(
            "SELECT latest FROM documents WHERE kind = %s AND name = %s", (kind, name)
        ).fetchone()
        if row is None:
            raise NotFound(kind, name)
        return int(row[0])

    def latest_revision(self, kind: DocumentKind, name: str) -> int:
        with self._con() as con:
            return self._latest(con, kind, name)

    _COLUMNS = "revision, created_at, change, author, comment, operations, restored_from"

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
            author=from_pg_text(author),
            comment=from_pg_text(comment),
            operation_count=len(ops) if ops is not None else 0,
            restored_from=restored_from,
        )

    def get_revision(self, kind: DocumentKind, name: str, revision: int | None = None) -> Revision:
        with self._con() as con:
            if revision is None:
                revision = self._latest(con, kind, name)
            row = con.execute(
                f"SELECT {self._COLUMNS} FROM revisions"
                " WHERE kind = %s AND name = %s AND revision = %s",
                (kind, name, revision),
            ).fetchone()
            if row is None:
                self._latest(con, kind, name)  # NotFound for the document itself first
                raise NotFound(kind, name, revision)
            base, text = con.execute(
                "SELECT revision, document FROM revisions WHERE kind = %s AND name = %s"
                " AND revision <= %s AND document IS NOT NULL ORDER BY revision DESC LIMIT 1",
                (kind, name, revision),
            ).fetchone()
            deltas = con.execute(
                "SELECT revision, delta FROM revisions WHERE kind = %s AND name = %s"
                " AND revision > %s AND revision <= %s ORDER BY revision",
                (kind, name, base, revision),
            ).fetchall()
        ops = json.loads(row[5]) if row[5] is not None else None
        meta = self._meta_of(kind, name, row, ops)
        if base == revision:
            return Revision(meta, str(text), ops)
        tree, count, size = replay_deltas(kind, name, int(base), str(text), deltas)
        return Revision(meta, None, ops, replayed=count, data=tree, size=size)

    def get_delta(self, kind: DocumentKind, name: str, revision: int) -> str | None:
        with self._con() as con:
            row = con.execute(
                "SELECT delta FROM revisions WHERE kind = %s AND name = %s AND revision = %s",
                (kind, name, revision),
            ).fetchone()
        return None if row is None or row[0] is None else str(row[0])

    def store_snapshot(self, kind: DocumentKind, name: str, revision: int, document: str) -> None:
        with self._con() as con:
            con.execute(
                "UPDATE revisions SET document = %s WHERE kind = %s AND name = %s"
                " AND revision = %s AND document IS NULL",
                (document, kind, name, revision),
            )

    def list_revisions(self, kind: DocumentKind, name: str) -> list[RevisionMeta]:
        with self._con() as con:
            self._latest(con, kind, name)
            rows = con.execute(
                f"SELECT {self._COLUMNS} FROM revisions"
                " WHERE kind = %s AND name = %s ORDER BY revision",
                (kind, name),
            ).fetchall()
        return [
            self._meta_of(kind, name, row, json.loads(row[5]) if row[5] is not None else None)
            for row in rows
        ]

    def revisions_after(
        self, kind: DocumentKind, name: str, after: int, *, limit: int, max_bytes: int
    ) -> list[RevisionChange]:
        out: list[RevisionChange] = []
        size = 0
        with self._con() as con:
            self._latest(con, kind, name)
            rows = con.execute(
                f"SELECT {self._COLUMNS} FROM revisions"
                " WHERE kind = %s AND name = %s AND revision > %s ORDER BY revision LIMIT %s",
                (kind, name, after, limit),
            ).fetchall()
        for row in rows:
            if int(row[0]) != after + len(out) + 1 or (out and size > max_bytes):
                break  # revisions are numbered without gaps: never cross one
            size += len(row[5] or "")
            ops = json.loads(row[5]) if row[5] is not None else None
            out.append(RevisionChange(meta=self._meta_of(kind, name, row, ops), operations=ops))
        return out

    # -- writing -----------------------------------------------------------------------

    # The revision's columns, inserted from the row a data-modifying statement returned
    _NEW_REVISION = (
        "INSERT INTO revisions (kind, name, revision, created_at, change, author, comment,"
        " operations, restored_from, document, delta)"
        " SELECT %(kind)s, %(name)s, latest, %(now)s, %(change)s, %(author)s, %(comment)s,"
        " %(operations)s, %(restored_from)s, %(document)s, %(delta)s FROM doc"
        " RETURNING revision"
    )
    # ... and its notification, sent on commit (a plain CTE runs only when it is read)
    _NOTIFY = " SELECT revision, pg_notify(%(channel)s, %(payload)s) FROM rev"

    @staticmethod
    def _params(
        kind: DocumentKind, name: str, revision: int, new: NewRevision, now: str
    ) -> dict[str, Any]:
        if new.document is None and (new.delta is None or revision == 1):
            raise ValueError("a new revision needs its document (or, after the first, a delta)")
        ops = json.dumps(new.operations, ensure_ascii=False) if new.operations is not None else None
        return {
            "kind": kind,
            "name": name,
            "revision": revision,
            "base": revision - 1,
            "now": now,
            "change": new.change,
            "author": to_pg_text(new.author),
            "comment": to_pg_text(new.comment),
            "operations": ops,
            "restored_from": new.restored_from,
            "document": new.document,
            "delta": new.delta,
            "channel": CHANNEL,
            "payload": json.dumps({"kind": kind, "name": name, "revision": revision}),
        }

    @staticmethod
    def _meta(
        kind: DocumentKind, name: str, revision: int, new: NewRevision, now: str
    ) -> RevisionMeta:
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
        now = _now()
        params = self._params(kind, name, 1, new, now)
        with self._con() as con:
            # one statement: a concurrent create of the same name waits on the key, then
            # inserts nothing (and so no revision and no notification)
            row = con.execute(
                "WITH doc AS (INSERT INTO documents (kind, name, latest, created_at, updated_at)"
                " VALUES (%(kind)s, %(name)s, 1, %(now)s, %(now)s)"
                " ON CONFLICT (kind, name) DO NOTHING RETURNING latest),"
                f" rev AS ({self._NEW_REVISION})" + self._NOTIFY,
                params,
            ).fetchone()
            if row is None:
                raise AlreadyExists(kind, name, self._latest(con, kind, name))
        return self._meta(kind, name, 1, new, now)

    def commit(
        self, kind: DocumentKind, name: str, base_revision: int, new: NewRevision
    ) -> RevisionMeta:
        now = _now()
        revision = base_revision + 1
        params = self._params(kind, name, revision, new, now)
        with self._con() as con:
            # one statement, one transaction: the row's update is conditional on the base
            # (a concurrent one waits for its lock, then sees `latest` changed and updates
            # nothing), and the revision and its notification come from the updated row
            row = con.execute(
                "WITH doc AS (UPDATE documents SET latest = %(revision)s, updated_at = %(now)s"
                " WHERE kind = %(kind)s AND name = %(name)s AND latest = %(base)s"
                f" RETURNING latest), rev AS ({self._NEW_REVISION})" + self._NOTIFY,
                params,
            ).fetchone()
            if row is None:  # nothing written: the base is stale, or there is no document
                raise StaleRevision(kind, name, base_revision, self._latest(con, kind, name))
        return self._meta(kind, name, revision, new, now)

    # -- metadata ----------------------------------------------------------------------

    def get_meta(self, key: str) -> str | None:
        with self._con() as con:
            row = con.execute("SELECT value FROM meta WHERE key = %s", (key,)).fetchone()
        return None if row is None else str(row[0])

    def set_meta(self, key: str, value: str) -> None:
        with self._con() as con:
            con.execute(
                "INSERT INTO meta (key, value) VALUES (%s, %s)"
                " ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                (key, value),
            )

    # -- accounts ----------------------------------------------------------------------

    def set_user(self, name: str, password_hash: str) -> bool:
        """Add a user or replace its password hash; whether the user is new."""
        with self._con() as con:
            row = con.execute(
                "INSERT INTO users (name, password, created_at) VALUES (%s, %s, %s)"
                " ON CONFLICT (name) DO UPDATE SET password = excluded.password"
                " RETURNING (xmax = 0)",  # true when inserted, false when updated
                (name, password_hash, _now()),
            ).fetchone()
        return bool(row and row[0])

    def user_password(self, name: str) -> str | None:
        with self._con() as con:
            row = con.execute("SELECT password FROM users WHERE name = %s", (name,)).fetchone()
        return None if row is None else str(row[0])

    def count_users(self) -> int:
        with self._con() as con:
            row = con.execute("SELECT count(*) FROM users").fetchone()
        return int(row[0]) if row else 0

    def add_credential(
        self,
        secret: str,
        kind: CredentialKind,
        user: str,
        label: str | None,
        expires_at: str | None,
    ) -> None:
        with self._con() as con:
            con.execute(
                'INSERT INTO credentials (secret, kind, "user", label, created_at, expires_at)'
                " VALUES (%s, %s, %s, %s, %s, %s)",
                (secret, kind, user, label, _now(), expires_at),
            )

    def credential_user(self, secret: str, kind: CredentialKind, now: str) -> str | None:
        """The user of an unexpired credential (`now` and `expires_at` are ISO UTC)."""
        with self._con() as con:
            row = con.execute(
                'SELECT "user" FROM credentials WHERE secret = %s AND kind = %s'
                " AND (expires_at IS NULL OR expires_at > %s)",
                (secret, kind, now),
            ).fetchone()
        return None if row is None else str(row[0])

    def delete_credential(self, secret: str) -> None:
        with self._con() as con:
            con.execute("DELETE FROM credentials WHERE secret = %s", (secret,))

    # -- change events -----------------------------------------------------------------

    def change_feed(self) -> ChangeFeed:
        return ChangeFeed(self.url)


Listener = Callable[[DocumentKind | None, str | None], None]


class ChangeFeed:
    """A thread with one connection that LISTENs on the revisions channel and calls every
    listener with (kind, name) of each accepted write, from any process; with
    (None, None) after it (re)connected, when notifications may have been missed, so that
    every stream looks at the database again. `stop` ends it."""

    def __init__(self, url: str, *, reconnect_s: float = 1.0) -> None:
        self.url = url
        self._reconnect_s = reconnect_s
        self._listeners: list[Listener] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._listening = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dualflow-listen", daemon=True)

    def add_listener(self, listener: Listener) -> None:
        with self._lock:
            self._listeners.append(listener)

    def start(self, timeout_s: float = 10.0) -> None:
        self._thread.start()
        self._listening.wait(timeout_s)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _emit(self, kind: DocumentKind | None, name: str | None) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            try:
                listener(kind, name)
            except Exception:  # pragma: no cover - a listener's bug must not end the feed
                log.exception("change listener failed")

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                with psycopg.connect(self.url, autocommit=True, connect_timeout=10) as con:
                    con.execute(f"LISTEN {CHANNEL}")
                    self._listening.set()
                    self._emit(None, None)  # anything missed while not listening
                    while not self._stop.is_set():
                        for note in con.notifies(timeout=0.5):
                            self._deliver(note.payload)
            except psycopg.Error as exc:
                log.warning("change feed: %s; listening again in %.1f s", exc, self._reconnect_s)
                self._stop.wait(self._reconnect_s)

    def _deliver(self, payload: str) -> None:
        with contextlib.suppress(ValueError, KeyError, TypeError):
            data = json.loads(payload)
            self._emit(data["kind"], data["name"])
