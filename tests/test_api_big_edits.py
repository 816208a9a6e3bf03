"""Edits of large documents (docs/api.md, "Large documents"; docs/architecture.md, "Edits of
large documents"): every revision stored as a delta reads back as written (history,
restore, export, another Storage object on the file); the document cache follows writes
made through another Storage object; a local edit answers the diff the edit of the whole
document gives; a large document's diagnostics come from the background check. The stored
revisions and the second Storage object are tested on both databases (tests/conftest.py's
`both_databases`).

The documents here are small; `inline_check_max_bytes=0` makes every document "large", so
the paths the 100,000-block program takes (bench/api_load.py) run in a second."""

from __future__ import annotations

import json
import sqlite3
import sys
from pathlib import Path
from typing import Any

import pytest
from serverlib import client, error_of

from blocks import (
    Diff,
    OperationError,
    apply_json,
    apply_ops,
    canonical_text,
    check,
    document_from_json,
    document_to_json,
    package_libraries,
    parse_operations,
)
from server.doccache import DocumentCache
from server.localedit import apply_local
from server.routers.deps import library_loader
from server.storage import NewRevision, open_storage, sqlite_path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from _big import big_program, edit_batch

DOC = big_program(40, "P")  # 20 evaluators, 20 variables, 20 actions, every block boxed
TREE = document_to_json(DOC)
DF, CF = DOC.body.dataflow.id, DOC.body.controlflow.id
VARIABLES = [n.id for n in DOC.body.dataflow.nodes if n.kind == "variable"]


def _create(api: Any, tree: dict[str, Any] = TREE) -> int:
    r = api.post("/api/programs", json={"document": tree})
    assert r.status_code == 201, r.text
    return int(r.json()["revision"])


def _edit(api: Any, base: int, ops: list[dict[str, Any]], answer: str) -> dict[str, Any]:
    body = {"base_revision": base, "operations": ops, "author": "t", "answer": answer}
    r = api.post("/api/programs/P/operations", json=body)
    assert r.status_code == 200, r.text
    out: dict[str, Any] = r.json()
    return out


def _stored_snapshots(url: str) -> tuple[int, int]:
    """Revisions of P and how many of them hold their whole document, on either database."""
    sql = "SELECT count(*), count(document) FROM revisions WHERE name = 'P'"
    if url.startswith("postgresql"):
        import psycopg

        with psycopg.connect(url) as pg:
            row = pg.execute(sql).fetchone()
    else:
        with sqlite3.connect(sqlite_path(url)) as con:
            row = con.execute(sql).fetchone()
    assert row is not None
    return int(row[0]), int(row[1])


def test_every_revision_reads_back_as_the_replay_of_the_answers(
    tmp_path: Path, both_databases: str
) -> None:
    with client(tmp_path, inline_check_max_bytes=0) as api:
        api.app.state.documents = DocumentCache(snapshot_every=3)
        revision = _create(api)
        expected = {revision: json.loads(json.dumps(TREE))}
        tree = expected[revision]
        diffs: dict[int, dict[str, Any]] = {}
        for k in range(10):
            # 1 op (set_box: local), 2 (and update_variable: local), 3 (and a rename:
            # the whole document), each answered as a diff or with the document
            answer = "diff" if k % 2 else "document"
            out = _edit(api, revision, edit_batch(DOC, 1 + k % 3, salt=k), answer)
            assert out["revision"] == revision + 1
            assert out["diagnostics_status"] == "pending"
            tree = apply_json(tree, Diff.model_validate(out["diff"]))
            if answer == "document":
                assert out["document"] == tree and out["ports"] is not None
            else:
                assert out["document"] is None and out["ports"] is None
            revision = out["revision"]
            expected[revision] = tree
            diffs[revision] = out["diff"]
        total, snapshots = _stored_snapshots(both_databases)
        assert total == 11 and 1 < snapshots < total  # deltas, and snapshots now and then
        for number, want in expected.items():
            got = api.get("/api/programs/P", params={"revision": number}).json()
            assert got["document"] == want, number
            text = api.get("/api/programs/P/export", params={"revision": number}).text
            assert text == canonical_text(want)
        # the undo stack is rebuilt from the stored revisions: the answers' diffs
        history = api.get("/api/programs/P/history", params={"author": "t"}).json()
        assert [e["diff"] for e in history["undo"]] == [diffs[r] for r in sorted(diffs)]
        # restore an old revision (stored as a delta) as the latest
        r = api.post("/api/programs/P/revisions/3/restore", json={"base_revision": revision})
        assert r.status_code == 200, r.text
        assert r.json()["document"] == expected[3]
        expected[revision + 1] = expected[3]
    reopened = open_storage(both_databases)
    try:
        for number, want in expected.items():
            assert reopened.get_revision("program", "P", number).document == canonical_text(want)
    finally:
        reopened.close()


def test_two_storage_objects_on_one_database_see_each_others_writes(
    tmp_path: Path, both_databases: str
) -> None:
    other = open_storage(both_databases)
    try:
        with client(tmp_path, inline_check_max_bytes=0) as api:
            base = _create(api)
            box = {
                "op": "set_box",
                "view": DF,
                "element": VARIABLES[0],
                "box": {"x": 5.0, "y": 6.0},
            }
            base = _edit(api, base, [box], "diff")["revision"]  # the app's cache holds it
            # the other object stores a revision the app's cache has not seen
            changed = json.loads(other.get_revision("program", "P").document)
            changed["layout"][DF][VARIABLES[1]] = {"x": 77.0, "y": 88.0, "w": None, "h": None}
            meta = other.commit(
                "program", "P", base, NewRevision(canonical_text(changed), "import")
            )
            stale = api.post(
                "/api/programs/P/operations",
                json={"base_revision": base, "operations": [box], "answer": "diff"},
            )
            assert stale.status_code == 409
            assert error_of(stale)["current_revision"] == meta.revision
            box2 = _box(DF, VARIABLES[0], 9.0)
            out = _edit(api, meta.revision, [box2], "diff")
            after = api.get("/api/programs/P").json()["document"]
            assert after["layout"][DF][VARIABLES[1]]["x"] == 77.0  # theirs
            assert after["layout"][DF][VARIABLES[0]]["x"] == 9.0  # ours
            assert after == apply_json(changed, Diff.model_validate(out["diff"]))
            # a variable added (the whole document edited), then moved (a local edit):
            # the positions the cache keeps for local edits follow
            added = _edit(
                api, out["revision"], [{"op": "add_variable", "view": DF, "type": "REAL"}], "diff"
            )
            (new_id,) = added["created"]
            moved = _edit(api, added["revision"], [_box(DF, new_id, 12.0)], "diff")
            layout = api.get("/api/programs/P").json()["document"]["layout"]
            assert layout[DF][new_id]["x"] == 12.0
            assert moved["diff"]["changes"][0]["path"][:2] == ["layout", DF]
            # and the other object reads the app's delta revision
            latest = api.get("/api/programs/P").json()["document"]
            assert other.get_revision("program", "P").document == canonical_text(latest)
    finally:
        other.close()


def _both(tree: dict[str, Any], ops: list[dict[str, Any]]) -> Any:
    """The local edit's diff and the whole document's, or the two refusals' codes."""
    parsed = parse_operations(ops)
    doc = document_from_json(json.loads(json.dumps(tree)))
    try:
        local = apply_local(tree, parsed, package_libraries)
    except OperationError as exc:
        local_out: Any = ("refused", exc.code)
    else:
        local_out = None if local is None else local.diff
    try:
        whole: Any = apply_ops(doc, parsed).diff
    except OperationError as exc:
        whole = ("refused", exc.code)
    return local_out, whole


def _box(view: str, element: str, x: float) -> dict[str, Any]:
    return {"op": "set_box", "view": view, "element": element, "box": {"x": x, "y": 1.0}}


CONNECTION = DOC.body.dataflow.connections[3].id
ACTION = next(n.id for n in DOC.body.controlflow.nodes if n.kind == "action")
CONSTANT = next(n.id for n in DOC.body.dataflow.nodes if n.kind == "constant")
LOCAL_CASES = {
    "a box moved": [_box(DF, VARIABLES[2], 3.0)],
    "a new box (a connection's)": [_box(DF, CONNECTION, 4.0)],
    "boxes in both views": [_box(CF, ACTION, 1.0), _box(DF, VARIABLES[0], 2.0)],
    "a box cleared": [{"op": "clear_box", "view": DF, "element": VARIABLES[3]}],
    "a variable's type and initial value": [
        {"op": "update_variable", "view": DF, "node": VARIABLES[4], "type": "LREAL"},
        {"op": "update_variable", "view": DF, "node": VARIABLES[5], "initial": 2.5},
    ],
    "a constant": [{"op": "update_constant", "view": DF, "node": CONSTANT, "value": 4.0}],
    "refused: no such element": [_box(DF, "nope", 1.0)],
    "refused: not a variable": [
        {"op": "update_variable", "view": DF, "node": CONSTANT, "initial": 1.0}
    ],
}


@pytest.mark.parametrize("ops", LOCAL_CASES.values(), ids=LOCAL_CASES.keys())
def test_a_local_edit_answers_the_diff_of_the_whole_document(ops: list[dict[str, Any]]) -> None:
    local, whole = _both(TREE, ops)
    assert local is not None, "a local edit"
    assert local == whole
    if isinstance(whole, Diff):
        assert apply_json(TREE, local) == document_to_json(
            apply_ops(DOC, parse_operations(ops)).document
        )


def test_a_view_losing_its_last_box_and_other_operations() -> None:
    tree = json.loads(json.dumps(TREE))
    first = next(iter(tree["layout"][CF]))
    tree["layout"][CF] = {first: tree["layout"][CF][first]}  # one box left in the view
    local, whole = _both(tree, [{"op": "clear_box", "view": CF, "element": first}])
    assert local == whole and whole.changes[0].path == ["layout"]  # the view's boxes go
    del tree["layout"][CF]
    local, whole = _both(tree, [_box(CF, first, 1.0)])  # and come back
    assert local == whole
    # not local (the caller edits the whole document): a rename, a box that moves
    rename = [{"op": "rename", "view": DF, "element": VARIABLES[0], "name": "z"}]
    assert _both(TREE, rename)[0] is None
    moved = [{"op": "clear_box", "view": DF, "element": VARIABLES[3]}, _box(DF, VARIABLES[3], 8.0)]
    assert _both(TREE, moved)[0] is None
    assert _both(TREE, moved[1:] + moved)[0] is None


def _error_edit(base: int) -> list[dict[str, Any]]:
    # a BOOL variable fed by a REAL output: a type error
    return [{"op": "update_variable", "view": DF, "node": VARIABLES[6], "type": "BOOL"}]


def test_a_large_documents_diagnostics_come_from_the_background_check(tmp_path: Path) -> None:
    with client(tmp_path, inline_check_max_bytes=0) as api:
        base = _create(api)
        out = _edit(api, base, _error_edit(base), "diff")
        assert (out["diagnostics_status"], out["diagnostics"]) == ("pending", [])
        checks = api.app.state.checks
        assert checks.wait("program", "P", out["revision"], timeout=120.0)
        got = api.get("/api/programs/P/check", params={"revision": out["revision"]}).json()
        doc = document_from_json(api.get("/api/programs/P").json()["document"])
        want = check(doc, library_loader(api.app.state.storage))
        assert got["errors"] >= 1
        assert got["diagnostics"] == [d.model_dump(mode="json") for d in want]
    with client(tmp_path / "b", inline_check_max_bytes=0, background_check_max_bytes=0) as api:
        base = _create(api)
        out = _edit(api, base, _error_edit(base), "diff")
        assert (out["diagnostics_status"], out["diagnostics"]) == ("on_request", [])
        assert api.app.state.checks.result("program", "P") is None  # never checked by itself
        got = api.get("/api/programs/P/check").json()  # but on request
        assert got["revision"] == out["revision"] and got["errors"] >= 1


def test_small_documents_keep_their_diagnostics_in_the_answer(tmp_path: Path) -> None:
    with client(tmp_path) as api:
        base = _create(api)
        out = _edit(api, base, _error_edit(base), "diff")
        assert out["diagnostics_status"] == "included" and out["document"] is None
        assert any(d["severity"] == "error" for d in out["diagnostics"])


def test_a_drawing_of_a_held_document_is_counted_from_the_cache(tmp_path: Path) -> None:
    # The edit cache holds P's tree; the drawing's refusal counts it there (no second
    # tree, docs/performance.md) and answers what the storage's revision gives.
    blocks = len(DOC.body.dataflow.nodes) + len(DOC.body.controlflow.nodes)
    with client(tmp_path, inline_check_max_bytes=0, max_drawing_blocks=blocks - 1) as api:
        base = _create(api)
        refused = api.get("/api/programs/P/drawing.svg")
        rev = _edit(
            api,
            base,
            [{"op": "set_box", "view": DF, "element": VARIABLES[0], "box": {"x": 5.0, "y": 6.0}}],
            "diff",
        )["revision"]
        documents = api.app.state.documents
        with documents.held(api.app.state.storage, "program", "P") as entry:
            assert entry is not None and entry.revision == rev
        with documents.held(api.app.state.storage, "program", "P", base) as entry:
            assert entry is None  # not the latest revision
        held = api.get("/api/programs/P/drawing.svg")
        assert held.status_code == 413 and held.json() == refused.json()
        assert api.get("/api/programs/P/drawing.pdf").json() == refused.json()
    with client(tmp_path / "b", inline_check_max_bytes=0, max_drawing_blocks=blocks) as api:
        base = _create(api)
        rev = _edit(
            api,
            base,
            [{"op": "set_box", "view": DF, "element": VARIABLES[0], "box": {"x": 5.0, "y": 6.0}}],
            "diff",
        )["revision"]
        r = api.get("/api/programs/P/drawing.svg")
        assert r.status_code == 200 and f"-r{rev}.svg" in r.headers["content-disposition"]
