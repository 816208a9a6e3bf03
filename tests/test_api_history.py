"""`GET …/history`: an editor's undo and redo stacks rebuilt from the stored revisions
(docs/editor.md, "Undo and redo"), so that they survive a reload. The stacks are replayed
as the editor writes them: the gesture's label as the comment, `undo <label>` and
`redo <label>` for its undo and redo."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from serverlib import client, error_of

from blocks import Diff, invert

OPS = "/api/programs/P/operations"
HISTORY = "/api/programs/P/history"


@pytest.fixture
def api(tmp_path: Path, both_databases: str) -> Iterator[Any]:
    """On SQLite and PostgreSQL (docs/testing.md, "Both databases")."""
    with client(tmp_path) as c:
        c.post("/api/programs", json={"name": "P"})
        yield c


def _latest(api: Any) -> dict[str, Any]:
    body: dict[str, Any] = api.get("/api/programs/P").json()
    return body


def _write(api: Any, author: str, comment: str, operations: list[dict[str, Any]]) -> Any:
    base = _latest(api)["revision"]
    r = api.post(
        OPS,
        json={
            "base_revision": base,
            "operations": operations,
            "author": author,
            "comment": comment,
        },
    )
    assert r.status_code == 200, r.text
    return r.json()


def _move(x: float) -> list[dict[str, Any]]:
    return [{"op": "set_box", "view": "cf2", "element": "s3", "box": {"x": x, "y": 0.0}}]


def _variable(name: str) -> list[dict[str, Any]]:
    return [{"op": "add_variable", "view": "df1", "type": "REAL", "name": name}]


def _undo(api: Any, author: str, entry: dict[str, Any]) -> Any:
    back = invert(Diff.model_validate(entry["diff"])).model_dump(mode="json")
    return _write(api, author, f"undo {entry['label']}", [{"op": "apply_diff", "diff": back}])


def _redo(api: Any, author: str, entry: dict[str, Any]) -> Any:
    return _write(
        api, author, f"redo {entry['label']}", [{"op": "apply_diff", "diff": entry["diff"]}]
    )


def _stacks(api: Any, author: str) -> tuple[list[str], list[str]]:
    r = api.get(HISTORY, params={"author": author})
    assert r.status_code == 200, r.text
    body = r.json()
    return [e["label"] for e in body["undo"]], [e["label"] for e in body["redo"]]


def _box_x(doc: dict[str, Any]) -> float | None:
    box = doc["layout"].get("cf2", {}).get("s3")
    return None if box is None else float(box["x"])


def test_the_stacks_come_back_and_their_diffs_undo_and_redo(api: Any) -> None:
    before = _latest(api)["document"]
    _write(api, "ann", "move start", _move(100))
    made = _write(api, "ann", "add x", _variable("x"))
    assert _stacks(api, "ann") == (["move start", "add x"], [])

    # A reload: undo the top entry with the diff the server answers.
    (top,) = api.get(HISTORY, params={"author": "ann"}).json()["undo"][-1:]
    assert top["revision"] == made["revision"] and top["diff"] == made["diff"]
    after_undo = _undo(api, "ann", top)["document"]
    assert [n["name"] for n in after_undo["body"]["dataflow"]["nodes"]] == []
    assert _stacks(api, "ann") == (["move start"], ["add x"])

    # Another reload: redo is there and brings x back; undo twice reaches the start.
    (again,) = api.get(HISTORY, params={"author": "ann"}).json()["redo"]
    redone = _redo(api, "ann", again)["document"]
    assert [n["name"] for n in redone["body"]["dataflow"]["nodes"]] == ["x"]
    assert _stacks(api, "ann") == (["move start", "add x"], [])
    for _ in range(2):
        entry = api.get(HISTORY, params={"author": "ann"}).json()["undo"][-1]
        _undo(api, "ann", entry)
    # Back to the start, but for the id counter, which never goes back (docs/operations.md).
    assert {**_latest(api)["document"], "next_id": 0} == {**before, "next_id": 0}
    assert _stacks(api, "ann") == ([], ["add x", "move start"])


def test_other_authors_keep_their_own_stacks_and_clear_the_redo(api: Any) -> None:
    _write(api, "ann", "move start", _move(100))
    _write(api, "ann", "add a", _variable("a"))
    entry = api.get(HISTORY, params={"author": "ann"}).json()["undo"][-1]
    _undo(api, "ann", entry)
    assert _stacks(api, "ann") == (["move start"], ["add a"])
    _write(api, "bob", "add b", _variable("b"))
    # Bob's revision is not on Ann's stacks, and her redo may no longer apply: gone, as in
    # the live editor when another page's change arrives.
    assert _stacks(api, "ann") == (["move start"], [])
    assert _stacks(api, "bob") == (["add b"], [])
    # Ann's undo still applies on top of Bob's change (it touches another element).
    entry = api.get(HISTORY, params={"author": "ann"}).json()["undo"][-1]
    doc = _undo(api, "ann", entry)["document"]
    assert _box_x(doc) != 100.0
    assert [n["name"] for n in doc["body"]["dataflow"]["nodes"]] == ["b"]


def test_an_import_by_the_author_empties_both_stacks(api: Any) -> None:
    _write(api, "ann", "add a", _variable("a"))
    latest = _latest(api)
    r = api.put(
        "/api/programs/P",
        json={"base_revision": latest["revision"], "document": latest["document"], "author": "ann"},
    )
    assert r.status_code == 200, r.text
    assert _stacks(api, "ann") == ([], [])


def test_refusals_name_the_parameter(api: Any) -> None:
    r = api.get(HISTORY)
    assert r.status_code == 422 and "author" in error_of(r)["element"]
    r = api.get(HISTORY, params={"author": "ann", "depth": 101})
    assert r.status_code == 422 and "depth" in error_of(r)["element"]
    r = api.get("/api/programs/Ghost/history", params={"author": "ann"})
    assert r.status_code == 404 and error_of(r)["code"] == "not_found"
    # A shipped library has no revisions: empty stacks.
    r = api.get("/api/libraries/std/history", params={"author": "ann"})
    assert r.status_code == 200 and r.json() == {"undo": [], "redo": []}
