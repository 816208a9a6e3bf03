"""Local edits: operations that touch a few records of a document's top-level views, applied
in time proportional to those records instead of the whole document (docs/architecture.md,
"Edits of large documents").

`apply_local(tree, ops, loader)` builds a *projection* of the document's JSON tree: the
same document with the node and connection lists of its two top-level views cut down to
the elements the operations name, and its layout to their boxes (plus the last other box
of the same view, so that a view's boxes become empty in the projection exactly when they
do in the document, and a box taken away and set again moves in both). The operations
run on it with `blocks.apply_ops`, the editor's own code, all or nothing and validated;
the diff it answers is then moved to the whole tree: record paths are the same (they are
made of ids), and the positions of added or removed layout boxes are those in the whole
document. The result is the diff `blocks.diff` gives
for the whole documents (tests/test_api_big_edits.py compares the two).

Only operations whose effect is confined to the records they name are local
(`LOCAL_OPS`); any other operation, a view inside a function, or a diff that changes a
projected list itself makes `apply_local` answer None, and the caller applies the
operations to the whole document. So does a box that moves (taken away and set again in
one request): its new position is the whole document's business.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from blocks import (
    Diff,
    LibraryLoader,
    Operation,
    apply_ops,
    document_from_json,
)

# The operations that change only the records they name (blocks/_ops/layout.py,
# blocks/_ops/dataflow.py): a box, a variable's type or initial value, a constant.
LOCAL_OPS = frozenset({"set_box", "clear_box", "update_variable", "update_constant"})
_VIEWS = ("dataflow", "controlflow")


@dataclass(frozen=True)
class LocalResult:
    diff: Diff
    created: list[str]


def _target(op: Any) -> tuple[str, str] | None:
    if op.op not in LOCAL_OPS:
        return None
    return op.view, op.element if op.op in ("set_box", "clear_box") else op.node


def _records(items: list[Any], ids: set[str], index: dict[int, Any]) -> list[Any]:
    """The records of `items` with these ids, in their order, found by an index of the
    list's ids kept in `index` (every hit checked, rebuilt when one is stale; whoever
    adds records to or removes them from the list empties `index`)."""
    held = index.get(id(items))
    if held is not None and held[0] is items and len(items) == held[2]:
        pos: dict[str, int] = held[1]
        found = [(pos[i], i) for i in ids if i in pos]
        if all(items[k]["id"] == i for k, i in found):
            return [items[k] for k, _ in sorted(found)]
    pos = {x["id"]: k for k, x in enumerate(items)}
    index[id(items)] = (items, pos, len(items))
    return [items[k] for k in sorted(pos[i] for i in ids if i in pos)]


def _boxes(boxes: dict[str, Any], ids: set[str]) -> dict[str, Any]:
    """The boxes of `ids` and the last box of another element, in the view's order. The
    other box makes the projection's boxes empty exactly when the whole view's are, and
    a box that moves to the end moves past it. Found from the end; a full scan only when
    more than one of the boxes comes before the other one."""
    tail: list[str] = []
    other: str | None = None
    for k in reversed(boxes):
        if k not in ids:
            other = k
            break
        tail.append(k)
    before = [k for k in ids if k in boxes and k not in tail]
    if len(before) > 1:
        return {k: b for k, b in boxes.items() if k in ids or k == other}
    keys = [*before, *([other] if other is not None else []), *reversed(tail)]
    return {k: boxes[k] for k in keys}


def _project(
    tree: dict[str, Any], want: dict[str, set[str]], index: dict[int, Any]
) -> dict[str, Any] | None:
    body = tree.get("body")
    if not isinstance(body, dict):
        return None
    views = {body[k]["id"]: k for k in _VIEWS}
    if any(v not in views for v in want):
        return None
    pbody = dict(body)
    for key in _VIEWS:
        view = body[key]
        ids = want.get(view["id"], set())
        pview = dict(view)
        for coll in ("nodes", "connections"):
            pview[coll] = _records(view[coll], ids, index) if ids else []
        pbody[key] = pview
    layout: dict[str, Any] = {}
    for vid, boxes in tree["layout"].items():
        ids = want.get(vid)
        if ids is not None:
            layout[vid] = _boxes(boxes, ids)
    projected = dict(tree)
    projected["body"] = pbody
    projected["layout"] = layout
    return projected


def apply_local(
    tree: dict[str, Any],
    ops: Sequence[Operation],
    loader: LibraryLoader,
    index: dict[int, Any] | None = None,
) -> LocalResult | None:
    """The diff the operations make to the document `tree` (not changed), or None when
    they are not local. Raises what `blocks.apply_ops` raises for a refused operation.
    `index`: where the ids of the tree's long lists are kept from one call to the next
    (the document cache's entry keeps it with the tree)."""
    want: dict[str, set[str]] = {}
    for op in ops:
        target = _target(op)
        if target is None:
            return None
        want.setdefault(target[0], set()).add(target[1])
    projected = _project(tree, want, {} if index is None else index)
    if projected is None:
        return None
    result = apply_ops(document_from_json(projected), list(ops), loader=loader)
    moved = _move(result.diff, tree, projected)
    if moved is None:
        return None
    return LocalResult(moved, list(result.created))


def _move(d: Diff, tree: dict[str, Any], projected: dict[str, Any]) -> Diff | None:
    """The projection's diff as a diff of the whole tree, or None when it changes what the
    projection cut (a projected list or mapping as a whole)."""
    cut: set[tuple[str, ...]] = {(), ("body",), ("layout",)}
    for key in _VIEWS:
        cut |= {("body", key), ("body", key, "nodes"), ("body", key, "connections")}
    cut |= {("layout", vid) for vid in projected["layout"]}
    keys_p: dict[tuple[str, ...], list[str]] = {}  # the keys of a cut mapping, as changed
    keys_t: dict[tuple[str, ...], list[str]] = {}

    def keys(store: dict[tuple[str, ...], list[str]], root: dict[str, Any], at: tuple[str, ...]):
        if at not in store:
            node: Any = root
            for step in at:
                node = node[step]
            store[at] = list(node)
        return store[at]

    removed: dict[tuple[str, ...], set[str]] = {}
    changes: list[Any] = []
    for c in d.changes:
        at = tuple(c.path)
        if c.kind == "replace":
            if at in cut:
                return None
            changes.append(c)
            continue
        if at not in cut:
            changes.append(c)  # inside a record: its positions are the whole tree's
            continue
        if at not in (("layout",),) and at[:1] != ("layout",):
            return None  # a node or connection added or removed: not local
        kp, kt = keys(keys_p, projected, at), keys(keys_t, tree, at)
        if c.kind == "add":
            if c.key in removed.setdefault(at, set()) or c.index != len(kp):
                return None  # not appended: its position in the whole is not known here
            kp.append(c.key)
            changes.append(c.model_copy(update={"index": len(kt)}))
            kt.append(c.key)
            if at == ("layout",):
                cut.discard(("layout", c.key))  # a new view's boxes: whole in both
        else:
            if c.key not in kt:
                return None
            removed.setdefault(at, set()).add(c.key)
            index = kt.index(c.key)
            kp.remove(c.key)
            kt.remove(c.key)
            changes.append(c.model_copy(update={"index": index}))
    return Diff(changes=changes)
