"""Versioned migrations of the database schema, one list for SQLite and PostgreSQL.

    STEPS               the ordered steps: version n turns a database at version n-1 into
                        one at version n (the first creates the schema from nothing)
    LATEST              the version the code expects (the last step's)
    upgrade_sqlite(con) apply the missing steps to a SQLite connection
    upgrade_postgres(con)   the same on a PostgreSQL (psycopg) connection
    current_version(…)  the version a database is at

Every database carries a table `schema_migrations (version, name, applied_at)` with one
row per applied step. An upgrade applies the missing steps in order, each in one
transaction with its row, so a crash leaves a database at a step boundary. On PostgreSQL
the upgrade holds an advisory lock, so that several server processes starting on one
database at once apply each step exactly once; on SQLite the write transaction
(`BEGIN IMMEDIATE`) does the same.

Adding a step is one entry at the end of STEPS: its SQL for each database (statements
separated by `;`). The baseline (version 1) is written with `IF NOT EXISTS`, so SQLite
files made before the version table existed (their schema is version 1) take it as they
are. Why a list of SQL and not Alembic: the schema is five tables, both backends run the
same statements but for a handful of type names, and a list in the package needs no
dependency, no configuration file and no ORM model of tables the storage writes by hand
(docs/api.md, "Storage and settings").
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any


@dataclass(frozen=True)
class Step:
    version: int
    name: str
    sqlite: str
    postgres: str


# The baseline: the schema of server/storage.py as it was before versioned migrations.
# PostgreSQL spells the same columns with its own types; times are ISO text in both, so
# that both answer identical JSON; `user` is quoted (a reserved word in PostgreSQL).
# Accounts (server/auth.py, docs/security.md): `password` is an argon2id hash, `secret` a
# SHA-256 digest.
_BASELINE = """
CREATE TABLE IF NOT EXISTS meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS documents (
    kind       TEXT NOT NULL CHECK (kind IN ('program', 'library')),
    name       TEXT NOT NULL,
    latest     INTEGER NOT NULL CHECK (latest >= 1),
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    PRIMARY KEY (kind, name)
);
CREATE TABLE IF NOT EXISTS revisions (
    kind          TEXT NOT NULL,
    name          TEXT NOT NULL,
    revision      INTEGER NOT NULL CHECK (revision >= 1),
    created_at    TEXT NOT NULL,
    change        TEXT NOT NULL,
    author        TEXT,
    comment       TEXT,
    operations    TEXT,
    restored_from INTEGER,
    document      TEXT NOT NULL,
    PRIMARY KEY (kind, name, revision),
    FOREIGN KEY (kind, name) REFERENCES documents (kind, name)
);
CREATE TABLE IF NOT EXISTS users (
    name       TEXT PRIMARY KEY,
    password   TEXT NOT NULL,
    created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS credentials (
    secret     TEXT PRIMARY KEY,
    kind       TEXT NOT NULL CHECK (kind IN ('token', 'session')),
    "user"     TEXT NOT NULL REFERENCES users (name) ON DELETE CASCADE,
    label      TEXT,
    created_at TEXT NOT NULL,
    expires_at TEXT
);
INSERT INTO meta (key, value) VALUES ('schema_version', '1') ON CONFLICT (key) DO NOTHING
"""

STEPS: tuple[Step, ...] = (
    Step(1, "baseline: documents, revisions, meta, users, credentials", _BASELINE, _BASELINE),
)
LATEST = STEPS[-1].version

_TABLE = (
    "CREATE TABLE IF NOT EXISTS schema_migrations ("
    " version INTEGER PRIMARY KEY, name TEXT NOT NULL, applied_at TEXT NOT NULL)"
)
# PostgreSQL: the advisory lock key of an upgrade (any constant of the application's own)
_PG_LOCK = 0x44_46_4C_57  # "DFLW"


class SchemaTooNew(Exception):
    """The database was upgraded by a newer Dualflow: this one does not know its schema."""

    def __init__(self, found: int) -> None:
        super().__init__(
            f"the database is at schema version {found}, this Dualflow knows versions up to "
            f"{LATEST}: upgrade Dualflow"
        )
        self.found = found


def _statements(sql: str) -> list[str]:
    return [s for s in (part.strip() for part in sql.split(";")) if s]


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="microseconds")


def _check_known(found: int) -> None:
    if found > LATEST:
        raise SchemaTooNew(found)


# -- SQLite ----------------------------------------------------------------------------


def sqlite_version(con: sqlite3.Connection) -> int:
    con.execute(_TABLE)
    row = con.execute("SELECT max(version) FROM schema_migrations").fetchone()
    return int(row[0] or 0)


def upgrade_sqlite(con: sqlite3.Connection) -> list[int]:
    """Apply the missing steps (the connection in autocommit mode, as SqliteStorage
    keeps it); the versions applied."""
    applied: list[int] = []
    for step in STEPS:
        con.execute("BEGIN IMMEDIATE")
        try:
            if sqlite_version(con) < step.version:
                for statement in _statements(step.sqlite):
                    con.execute(statement)
                con.execute(
                    "INSERT INTO schema_migrations (version, name, applied_at) VALUES (?, ?, ?)",
                    (step.version, step.name, _now()),
                )
                applied.append(step.version)
            found = sqlite_version(con)
        except BaseException:
            con.execute("ROLLBACK")
            raise
        con.execute("COMMIT")
    _check_known(found)
    return applied


def schema_version(storage: Any) -> int:
    """The version of a storage's database (one read: it also shows the database answers)."""
    from .storage import SqliteStorage

    if isinstance(storage, SqliteStorage):
        with storage._read() as con:
            row = con.execute("SELECT max(version) FROM schema_migrations").fetchone()
    else:
        with storage._tx() as con:  # PostgresStorage
            row = con.execute("SELECT max(version) FROM schema_migrations").fetchone()
    return int(row[0] or 0)


# -- PostgreSQL ------------------------------------------------------------------------


def postgres_version(con: Any) -> int:
    con.execute(_TABLE)
    row = con.execute("SELECT max(version) FROM schema_migrations").fetchone()
    return int(row[0] or 0)


def upgrade_postgres(con: Any) -> list[int]:
    """Apply the missing steps on a psycopg connection (not in a transaction); the
    versions applied. Each step is one transaction under the upgrade's advisory lock."""
    applied: list[int] = []
    found = 0
    for step in STEPS:
        with con.transaction():
            con.execute("SELECT pg_advisory_xact_lock(%s)", (_PG_LOCK,))
            if postgres_version(con) < step.version:
                for statement in _statements(step.postgres):
                    con.execute(statement)
                con.execute(
                    "INSERT INTO schema_migrations (version, name, applied_at) VALUES (%s, %s, %s)",
                    (step.version, step.name, _now()),
                )
                applied.append(step.version)
            found = postgres_version(con)
    _check_known(found)
    return applied
