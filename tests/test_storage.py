"""The storage on both databases (SQLite and PostgreSQL, tests/conftest.py's
`database_url`): revisions, the base-revision check, two storages on one database,
migrations; SQLite's durability settings and URLs."""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from serverlib import free_port

from server import migrations
from server.storage import (
    AlreadyExists,
    NewRevision,
    NotFound,
    SqliteStorage,
    StaleRevision,
    Storage,
    StorageError,
    open_storage,
    sqlite_path,
)


def _new(
    text: str,
    *,
    author: str | None = None,
    comment: str | None = None,
    restored_from: int | None = None,
) -> NewRevision:
    return NewRevision(
        document=text,
        change="import",
        author=author,
        comment=comment,
        restored_from=restored_from,
    )


@pytest.fixture
def store(database_url: str) -> Iterator[Storage]:
    s = open_storage(database_url)
    yield s
    s.close()


@pytest.fixture
def sqlite_store(tmp_path: Path) -> Iterator[SqliteStorage]:
    s = SqliteStorage(tmp_path / "db" / "dualflow.db")
    yield s
    s.close()


def test_is_a_storage(store: Storage) -> None:
    assert isinstance(store, Storage)


def test_revisions_are_numbered_from_one(store: Storage) -> None:
    meta = store.create("program", "P", _new("a", author="ann", comment="first"))
    assert (meta.revision, meta.author, meta.comment) == (1, "ann", "first")
    ops = [{"op": "set_box"}]
    m2 = store.commit("program", "P", 1, NewRevision("b", "operations", operations=ops))
    m3 = store.commit("program", "P", 2, _new("c", restored_from=1))
    assert (m2.revision, m3.revision) == (2, 3)
    assert store.latest_revision("program", "P") == 3
    assert store.get_revision("program", "P").document == "c"
    rev2 = store.get_revision("program", "P", 2)
    assert (rev2.document, rev2.operations, rev2.meta.operation_count) == ("b", ops, 1)
    assert rev2.meta.change == "operations"
    assert [m.revision for m in store.list_revisions("program", "P")] == [1, 2, 3]
    assert store.list_revisions("program", "P")[2].restored_from == 1


def test_revisions_after_come_in_order_without_documents_in_pages(
    store: Storage,
) -> None:
    store.create("program", "P", _new("doc"))
    for i in range(1, 6):
        ops = [{"op": "set_box", "x": i}]
        store.commit("program", "P", i, NewRevision("d" * 1000, "operations", operations=ops))
    after = store.revisions_after("program", "P", 0, limit=100, max_bytes=1 << 20)
    assert [c.meta.revision for c in after] == [1, 2, 3, 4, 5, 6]
    assert after[0].operations is None and after[0].meta.change == "import"
    assert after[3].operations == [{"op": "set_box", "x": 3}]
    assert after[3].meta.operation_count == 1
    assert not hasattr(after[3], "document")
    page = store.revisions_after("program", "P", 2, limit=2, max_bytes=1 << 20)
    assert [c.meta.revision for c in page] == [3, 4]
    # past max_bytes of operations' text no more are added, but always one
    assert len(store.revisions_after("program", "P", 1, limit=100, max_bytes=0)) == 1
    assert store.revisions_after("program", "P", 6, limit=100, max_bytes=1 << 20) == []
    with pytest.raises(NotFound):
        store.revisions_after("program", "Q", 0, limit=10, max_bytes=1 << 20)


def test_stale_base_is_refused_and_nothing_is_written(store: Storage) -> None:
    store.create("program", "P", _new("a"))
    store.commit("program", "P", 1, _new("b"))
    with pytest.raises(StaleRevision) as info:
        store.commit("program", "P", 1, _new("lost"))
    assert (info.value.base_revision, info.value.current_revision) == (1, 2)
    assert store.latest_revision("program", "P") == 2
    assert [store.get_revision("program", "P", n).document for n in (1, 2)] == ["a", "b"]


def test_comments_and_authors_keep_every_character(store: Storage) -> None:
    # PostgreSQL's text holds no NUL: server/storage_pg.py stores such a text in a marked
    # JSON form; the marker itself at the start must read back too
    texts = ["a\x00b", "\ue000", '\ue000"x\x00"', "\\u0000", "\x07\u2028\U0001f600", ""]
    store.create("program", "P", _new("a", author=texts[0], comment=texts[1]))
    for k, text in enumerate(texts[1:], start=1):
        store.commit("program", "P", k, _new(str(k), author=text, comment=texts[k - 1]))
    metas = store.list_revisions("program", "P")
    assert [m.author for m in metas] == texts
    assert [m.comment for m in metas] == [texts[1], *texts[:-1]]
    assert store.get_revision("program", "P", 3).meta.author == texts[2]
    changes = store.revisions_after("program", "P", 0, limit=10, max_bytes=1 << 20)
    assert [c.meta.author for c in changes] == texts


def test_unknown_documents_and_revisions(store: Storage) -> None:
    with pytest.raises(NotFound):
        store.get_revision("program", "Nope")
    with pytest.raises(NotFound):
        store.list_revisions("program", "Nope")
    with pytest.raises(NotFound):
        store.commit("program", "Nope", 1, _new("x"))
    store.create("program", "P", _new("a"))
    with pytest.raises(NotFound) as info:
        store.get_revision("program", "P", 7)
    assert info.value.revision == 7


def test_names_are_per_kind_and_unique(store: Storage) -> None:
    store.create("program", "X", _new("p"))
    store.create("library", "X", _new("l"))
    with pytest.raises(AlreadyExists):
        store.create("program", "X", _new("again"))
    assert [s.name for s in store.list_documents("program")] == ["X"]
    assert store.get_revision("library", "X").document == "l"
    summary = store.list_documents("library")[0]
    assert (summary.kind, summary.latest_revision) == ("library", 1)


def test_concurrent_commits_on_one_base_admit_exactly_one(store: Storage) -> None:
    store.create("program", "P", _new("0"))
    results: list[str] = []
    barrier = threading.Barrier(8)

    def writer(i: int) -> None:
        barrier.wait()
        try:
            store.commit("program", "P", 1, _new(f"w{i}"))
            results.append("ok")
        except StaleRevision:
            results.append("stale")

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == ["ok"] + ["stale"] * 7
    assert store.latest_revision("program", "P") == 2


def test_two_storages_on_one_database_see_each_other(database_url: str) -> None:
    a = open_storage(database_url)
    b = open_storage(database_url)
    a.create("program", "P", _new("a"))
    b.commit("program", "P", 1, _new("b"))
    with pytest.raises(StaleRevision):
        a.commit("program", "P", 1, _new("lost"))
    assert a.get_revision("program", "P").document == "b"
    a.close()
    b.close()


def test_durability_pragmas(sqlite_store: SqliteStorage) -> None:
    store = sqlite_store
    store.create("program", "P", _new("a"))
    con = sqlite3.connect(store.path)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()
    own = store._connection()
    assert own.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


def test_meta(store: Storage) -> None:
    assert store.get_meta("seeded") is None
    store.set_meta("seeded", "a")
    store.set_meta("seeded", "b")
    assert store.get_meta("seeded") == "b"


def test_reopening_keeps_everything(database_url: str) -> None:
    s = open_storage(database_url)
    s.create("program", "P", _new("a"))
    s.commit("program", "P", 1, _new("b"))
    s.close()
    s = open_storage(database_url)
    assert [r.revision for r in s.list_revisions("program", "P")] == [1, 2]
    s.close()


@pytest.mark.parametrize(
    ("url", "path"),
    [
        ("var/dualflow.db", "var/dualflow.db"),
        ("/abs/x.db", "/abs/x.db"),
        ("sqlite:///rel/x.db", "rel/x.db"),
        ("sqlite:////abs/x.db", "/abs/x.db"),
    ],
)
def test_database_urls(url: str, path: str) -> None:
    assert sqlite_path(url) == Path(path)


@pytest.mark.parametrize(
    "url", ["", ":memory:", "sqlite://", "sqlite:///:memory:", "mysql://h/db", "sqlite://host/x"]
)
def test_bad_database_urls(url: str) -> None:
    with pytest.raises(ValueError):
        sqlite_path(url)


def test_postgres_urls_open_postgres(pg_url: str) -> None:
    from server.storage_pg import PostgresStorage, redacted

    s = open_storage(pg_url)
    assert isinstance(s, PostgresStorage)
    s.close()
    assert redacted("postgresql://ann:secret@db.example:5433/dualflow") == (
        "postgresql://ann@db.example:5433/dualflow"
    )


def test_an_unreachable_postgres_is_a_storage_error() -> None:
    with pytest.raises(StorageError, match="cannot connect"):
        open_storage(f"postgresql://nobody@127.0.0.1:{free_port()}/none?connect_timeout=2")


def test_accounts_and_credentials(store: Storage) -> None:
    assert store.count_users() == 0
    assert store.set_user("ann", "h1") is True
    assert store.set_user("ann", "h2") is False
    assert (store.user_password("ann"), store.user_password("bob"), store.count_users()) == (
        "h2",
        None,
        1,
    )
    store.add_credential("s1", "token", "ann", "ci", None)
    store.add_credential("s2", "session", "ann", None, "2000-01-01T00:00:00+00:00")
    now = "2026-01-01T00:00:00+00:00"
    assert store.credential_user("s1", "token", now) == "ann"
    assert store.credential_user("s1", "session", now) is None
    assert store.credential_user("s2", "session", now) is None  # expired
    store.delete_credential("s1")
    assert store.credential_user("s1", "token", now) is None


def test_documents_list_in_byte_order(store: Storage) -> None:
    for name in ("b", "B", "a_", "A"):
        store.create("program", name, _new(name))
    assert [d.name for d in store.list_documents("program")] == ["A", "B", "a_", "b"]


def test_migrations_are_recorded_and_applied_once(database_url: str) -> None:
    s = open_storage(database_url)
    s.close()
    s = open_storage(database_url)  # a second open applies nothing
    s.close()
    versions = _migration_rows(database_url)
    assert versions == [step.version for step in migrations.STEPS]


def test_a_sqlite_file_from_before_the_version_table_is_taken_as_it_is(tmp_path: Path) -> None:
    path = tmp_path / "old.db"
    con = sqlite3.connect(path)
    con.executescript(
        "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"
        "CREATE TABLE documents (kind TEXT NOT NULL, name TEXT NOT NULL, latest INTEGER NOT"
        " NULL, created_at TEXT NOT NULL, updated_at TEXT NOT NULL, PRIMARY KEY (kind, name));"
        "INSERT INTO documents VALUES ('program', 'Old', 1, '2026-01-01T00:00:00+00:00',"
        " '2026-01-01T00:00:00+00:00');"
    )
    con.close()
    s = SqliteStorage(path)
    assert [d.name for d in s.list_documents("program")] == ["Old"]
    assert s.count_users() == 0  # the tables added since are there
    s.close()
    assert _migration_rows(f"sqlite:///{path}") == [step.version for step in migrations.STEPS]


def test_a_newer_schema_is_refused(database_url: str) -> None:
    open_storage(database_url).close()
    _execute(
        database_url,
        "INSERT INTO schema_migrations (version, name, applied_at) VALUES (999, 'x', 'now')",
    )
    with pytest.raises(migrations.SchemaTooNew, match="version 999"):
        open_storage(database_url)


def _execute(url: str, sql: str) -> list[tuple[object, ...]]:
    if url.startswith("sqlite:"):
        con = sqlite3.connect(sqlite_path(url), isolation_level=None)
        rows = con.execute(sql).fetchall()
        con.close()
        return rows
    import psycopg

    with psycopg.connect(url, autocommit=True) as pg:
        cur = pg.execute(sql)
        return cur.fetchall() if cur.description else []


def _migration_rows(url: str) -> list[int]:
    rows = _execute(url, "SELECT version FROM schema_migrations ORDER BY version")
    return [int(str(r[0])) for r in rows]


# --------------------------------------------------------------------------------------
# Delta revisions (schema 2)

_SCHEMA_1_REVISIONS = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE documents (
    kind TEXT NOT NULL CHECK (kind IN ('program', 'library')), name TEXT NOT NULL,
    latest INTEGER NOT NULL CHECK (latest >= 1), created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL, PRIMARY KEY (kind, name));
CREATE TABLE revisions (
    kind TEXT NOT NULL, name TEXT NOT NULL, revision INTEGER NOT NULL CHECK (revision >= 1),
    created_at TEXT NOT NULL, change TEXT NOT NULL, author TEXT, comment TEXT,
    operations TEXT, restored_from INTEGER, document TEXT NOT NULL,
    PRIMARY KEY (kind, name, revision),
    FOREIGN KEY (kind, name) REFERENCES documents (kind, name));
INSERT INTO meta VALUES ('schema_version', '1');
INSERT INTO documents VALUES ('program', 'Old', 2, '2026-01-01T00:00:00+00:00',
    '2026-01-01T00:00:00+00:00');
INSERT INTO revisions VALUES ('program', 'Old', 1, '2026-01-01T00:00:00+00:00', 'create',
    NULL, NULL, NULL, NULL, '{"a": 1}');
INSERT INTO revisions VALUES ('program', 'Old', 2, '2026-01-01T00:00:00+00:00', 'operations',
    'ann', 'x', '[]', NULL, '{"a": 2}')
"""


def test_a_schema_1_database_is_upgraded_and_keeps_every_revision(tmp_path: Path) -> None:
    db = tmp_path / "old.db"
    with sqlite3.connect(db) as con:
        con.executescript(_SCHEMA_1_REVISIONS)
    store = SqliteStorage(db)
    try:
        assert store.get_meta("schema_version") == "2"
        assert [store.get_revision("program", "Old", r).document for r in (1, 2)] == [
            '{"a": 1}',
            '{"a": 2}',
        ]
        assert store.get_revision("program", "Old", 2).meta.author == "ann"
        delta = '{"changes": [{"kind": "replace", "path": ["a"], "old": 2, "new": 3}]}'
        store.commit("program", "Old", 2, NewRevision(None, "operations", delta=delta))
        third = store.get_revision("program", "Old", 3)
        assert third.document == '{\n  "a": 3\n}\n' and third.replayed == 1
        store.store_snapshot("program", "Old", 3, third.document)
        assert store.get_revision("program", "Old", 3).replayed == 0
    finally:
        store.close()
    again = SqliteStorage(db)  # opening an upgraded database changes nothing
    try:
        assert again.get_revision("program", "Old", 3).document == third.document
    finally:
        again.close()


def test_a_revision_without_document_needs_a_delta_and_a_revision_before(store: Storage) -> None:
    with pytest.raises(ValueError, match="needs its document"):
        store.create("program", "P", NewRevision(None, "create", delta='{"changes": []}'))
    store.create("program", "P", NewRevision('{"a": 1}', "create"))
    with pytest.raises(ValueError, match="needs its document"):
        store.commit("program", "P", 1, NewRevision(None, "operations"))
    assert store.latest_revision("program", "P") == 1


def test_delta_revisions_read_back_through_the_snapshot_before_them(store: Storage) -> None:
    store.create("program", "P", NewRevision('{"a": 1}', "create"))
    for n in (2, 3, 4):
        delta = f'{{"changes": [{{"kind": "replace", "path": ["a"], "old": {n - 1}, "new": {n}}}]}}'
        store.commit("program", "P", n - 1, NewRevision(None, "operations", delta=delta))
    got = [store.get_revision("program", "P", r) for r in (1, 2, 3, 4)]
    assert [g.data for g in got] == [{"a": 1}, {"a": 2}, {"a": 3}, {"a": 4}]
    assert [g.replayed for g in got] == [0, 1, 2, 3]
    assert store.get_delta("program", "P", 1) is None
    assert store.get_delta("program", "P", 3) is not None
    store.store_snapshot("program", "P", 3, got[2].document)
    assert store.get_revision("program", "P", 4).replayed == 1
    assert store.get_revision("program", "P", 4).document == got[3].document
