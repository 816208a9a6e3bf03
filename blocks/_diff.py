"""Diffs of records: what an editing operation changed, as data.

A document is a JSON tree. A list whose items are all objects with an `id`, and any
free-form object (a dict such as `layout` or an instance's `attributes`), is a keyed
**collection**: its items are addressed by key (the record id, the dict key), never by list
index. Every other value (a number, a string, a list of names such as `uses`, a list of
endpoints) is replaced whole.

A `Diff` is an ordered list of changes, each applied to the result of the one before:
- `add`: insert a record (or dict entry) with `key` at `index` of the collection at `path`;
- `remove`: take it away again (the old value and index are kept, so it can be undone);
- `replace`: the value at `path` (the last step names the value) goes from `old` to `new`.

Paths are lists of strings: object keys and record ids, e.g.
`["functions", "f3", "implementation", "dataflow", "nodes"]`. `diff(a, b)` computes the
changes from the two JSON trees (records matched by id), `invert` reverses them, and
`apply_diff` checks every old value while it applies them:
`apply_diff(a, diff(a, b)) == b` and `apply_diff(b, invert(diff(a, b))) == a`, exactly.
"""

from __future__ import annotations

import copy
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ._model import MAX_ELEMENTS, Document, Name

JSON = Any
# Keys of objects and record ids; a document's paths are a few steps deep.
Path = Annotated[list[Name], Field(max_length=64)]
Key = Name
Index = Annotated[int, Field(ge=0, le=MAX_ELEMENTS)]


class DiffError(ValueError):
    """A diff that does not apply to a document (a path that leads nowhere, an old value
    that does not match, a result that is not a valid document)."""

    def __init__(self, message: str, path: Path | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.path = list(path or [])


class _Change(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class AddRecord(_Change):
    """Insert `value` under `key` at position `index` of the collection at `path`."""

    kind: Literal["add"] = "add"
    path: Path
    key: Key
    index: Index
    value: JSON


class RemoveRecord(_Change):
    """Remove the record `key` (found at `index`, equal to `value`) from `path`."""

    kind: Literal["remove"] = "remove"
    path: Path
    key: Key
    index: Index
    value: JSON


class ReplaceValue(_Change):
    """The value at `path` goes from `old` to `new`."""

    kind: Literal["replace"] = "replace"
    path: Path
    old: JSON
    new: JSON


Change = Annotated[AddRecord | RemoveRecord | ReplaceValue, Field(discriminator="kind")]


class Diff(BaseModel):
    """An ordered list of changes, and the ids of the records they touch."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # Bounded for requests (`apply_diff`); a diff of two whole documents stays below it.
    changes: Annotated[list[Change], Field(max_length=10 * MAX_ELEMENTS)] = []

    def __bool__(self) -> bool:
        return bool(self.changes)

    @property
    def added(self) -> list[str]:
        """Ids of the records added (not removed again later in the diff)."""
        return _touched(self)[0]

    @property
    def updated(self) -> list[str]:
        """Ids of the records (innermost record on each changed path) that changed
        in place: a replaced value, or a record added to or removed from one of their
        own collections (an instance attribute, a layout box of an element)."""
        return _touched(self)[1]

    @property
    def removed(self) -> list[str]:
        """Ids of the records removed (that existed before the diff)."""
        return _touched(self)[2]



# --------------------------------------------------------------------------------------
# Strict JSON equality: 1, 1.0 and True differ, and so does the key order of objects,
# because canonical JSON text does.


def same(a: JSON, b: JSON) -> bool:
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def matches(current: JSON, old: JSON) -> bool:
    """Whether a value in the document is the one a change expects to find. Numbers compare
    by value (a client that reads `200.0` back as `200` must still be able to undo), and
    object keys in any order; a boolean is never a number."""
    if isinstance(current, bool) or isinstance(old, bool):
        return type(current) is type(old) and current == old
    if isinstance(current, int | float) and isinstance(old, int | float):
        return float(current) == float(old)
    if type(current) is not type(old):
        return False
    if isinstance(current, dict):
        return set(current) == set(old) and all(matches(current[k], old[k]) for k in current)
    if isinstance(current, list):
        return len(current) == len(old) and all(
            matches(x, y) for x, y in zip(current, old, strict=True)
        )
    return bool(current == old)


def _keyed_list(value: JSON) -> bool:
    """A list of records: every item an object with a string id, ids unique."""
    if not isinstance(value, list):
        return False
    ids: set[str] = set()
    for item in value:
        if not isinstance(item, dict) or not isinstance(item.get("id"), str):
            return False
        if item["id"] in ids:
            return False
        ids.add(item["id"])
    return True


def _entries(value: JSON) -> list[tuple[str, JSON]]:
    if isinstance(value, dict):
        return list(value.items())
    return [(item["id"], item) for item in value]


# --------------------------------------------------------------------------------------
# diff


def diff(before: JSON, after: JSON) -> Diff:
    """The changes that turn `before` into `after` (documents or their JSON trees)."""
    a = before.model_dump(mode="json") if isinstance(before, BaseModel) else before
    b = after.model_dump(mode="json") if isinstance(after, BaseModel) else after
    # Bounded for requests (`apply_diff`); a diff of two whole documents stays below it.
    changes: Annotated[list[Change], Field(max_length=10 * MAX_ELEMENTS)] = []
    _diff_value([], a, b, changes)
    return Diff(changes=changes)


def _diff_value(path: Path, a: JSON, b: JSON, out: list[Change]) -> None:
    # `same` implies `==`; the built-in comparison rules out changed subtrees quickly, so
    # that the strict walk runs once per unchanged subtree, not once per level above it.
    if a == b and same(a, b):
        return
    if isinstance(a, dict) and isinstance(b, dict):
        if "kind" in a and "kind" in b and not same(a["kind"], b["kind"]):
            # A different kind of record (a primitive implementation becoming composite):
            # its fields are not comparable, replace it whole.
            out.append(ReplaceValue(path=path, old=a, new=b))
            return
        if a.get("id") != b.get("id") or ("id" in a and list(a) != list(b)):
            # Another record, or a record whose fields changed order (never the case for
            # the document model): replace it whole, its id is its address.
            out.append(ReplaceValue(path=path, old=a, new=b))
            return
        _diff_collection(path, a, b, out)
        return
    if isinstance(a, list) and isinstance(b, list) and _keyed_list(a) and _keyed_list(b):
        _diff_collection(path, a, b, out)
        return
    out.append(ReplaceValue(path=path, old=a, new=b))


def _lcs(a: list[str], b: list[str]) -> set[str]:
    """Keys of a longest common subsequence (keys are unique in each list)."""
    n, m = len(a), len(b)
    if a == b:
        return set(a)
    table = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n - 1, -1, -1):
        for j in range(m - 1, -1, -1):
            if a[i] == b[j]:
                table[i][j] = table[i + 1][j + 1] + 1
            else:
                table[i][j] = max(table[i + 1][j], table[i][j + 1])
    keep: set[str] = set()
    i = j = 0
    while i < n and j < m:
        if a[i] == b[j]:
            keep.add(a[i])
            i += 1
            j += 1
        elif table[i + 1][j] >= table[i][j + 1]:
            i += 1
        else:
            j += 1
    return keep


def _diff_collection(path: Path, a: JSON, b: JSON, out: list[Change]) -> None:
    before = _entries(a)
    after = _entries(b)
    after_map = dict(after)
    before_map = dict(before)
    common_before = [k for k, _ in before if k in after_map]
    common_after = [k for k, _ in after if k in before_map]
    stay = _lcs(common_before, common_after)
    # Remove what disappears or moves, from the back so indexes stay those of the moment.
    current = [k for k, _ in before]
    for index in range(len(before) - 1, -1, -1):
        key, value = before[index]
        if key not in stay:
            out.append(RemoveRecord(path=path, key=key, index=index, value=value))
            del current[index]
    # Insert what is new or moved, in ascending target order: current[:i] == after[:i].
    for index, (key, value) in enumerate(after):
        if key not in stay:
            out.append(AddRecord(path=path, key=key, index=index, value=value))
            current.insert(index, key)
    for key, value in after:
        if key in stay:
            _diff_value([*path, key], before_map[key], value, out)


# --------------------------------------------------------------------------------------
# invert / apply


def invert(d: Diff) -> Diff:
    """The diff that undoes `d` (applied to the result of `d`)."""
    # Bounded for requests (`apply_diff`); a diff of two whole documents stays below it.
    changes: Annotated[list[Change], Field(max_length=10 * MAX_ELEMENTS)] = []
    for c in reversed(d.changes):
        if isinstance(c, AddRecord):
            changes.append(RemoveRecord(path=c.path, key=c.key, index=c.index, value=c.value))
        elif isinstance(c, RemoveRecord):
            changes.append(AddRecord(path=c.path, key=c.key, index=c.index, value=c.value))
        else:
            changes.append(ReplaceValue(path=c.path, old=c.new, new=c.old))
    return Diff(changes=changes)


def _step(node: JSON, key: str, path: Path) -> JSON:
    if isinstance(node, dict):
        if key not in node:
            raise DiffError(f"no {key!r} at /{'/'.join(path)}", path)
        return node[key]
    if isinstance(node, list):
        for item in node:
            if isinstance(item, dict) and item.get("id") == key:
                return item
        raise DiffError(f"no record {key!r} at /{'/'.join(path)}", path)
    raise DiffError(f"cannot enter a value at /{'/'.join(path)}", path)


def _resolve(root: JSON, path: Path) -> JSON:
    node = root
    for i, key in enumerate(path):
        node = _step(node, key, path[:i])
    return node


def _position(coll: JSON, key: str) -> int | None:
    for i, (k, _) in enumerate(_entries(coll)):
        if k == key:
            return i
    return None


def _apply_change(root: JSON, c: Change) -> JSON:
    if isinstance(c, ReplaceValue):
        if not c.path:
            if not matches(root, c.old):
                raise DiffError("the document is not the one the diff was made from", [])
            return copy.deepcopy(c.new)
        parent = _resolve(root, c.path[:-1])
        key = c.path[-1]
        current = _step(parent, key, c.path[:-1])
        if not matches(current, c.old):
            raise DiffError(f"value at /{'/'.join(c.path)} has changed", c.path)
        if isinstance(parent, dict):
            parent[key] = copy.deepcopy(c.new)
        else:
            if not isinstance(c.new, dict) or c.new.get("id") != key:
                raise DiffError(f"record at /{'/'.join(c.path)} must keep its id", c.path)
            parent[next(i for i, x in enumerate(parent) if x is current)] = copy.deepcopy(c.new)
        return root
    coll = _resolve(root, c.path)
    where = "/" + "/".join(c.path)
    if not (isinstance(coll, dict) or _keyed_list(coll)):
        raise DiffError(f"{where} is not a collection of records", c.path)
    if isinstance(c, AddRecord):
        if _position(coll, c.key) is not None:
            raise DiffError(f"{c.key!r} already exists in {where}", c.path)
        if not 0 <= c.index <= len(coll):
            raise DiffError(f"index {c.index} out of range in {where}", c.path)
        if isinstance(coll, list):
            if not isinstance(c.value, dict) or c.value.get("id") != c.key:
                raise DiffError(f"record added to {where} does not carry id {c.key!r}", c.path)
            coll.insert(c.index, copy.deepcopy(c.value))
        else:
            items = list(coll.items())
            items.insert(c.index, (c.key, copy.deepcopy(c.value)))
            coll.clear()
            coll.update(items)
        return root
    pos = _position(coll, c.key)
    if pos is None:
        raise DiffError(f"no record {c.key!r} in {where}", c.path)
    if pos != c.index:
        raise DiffError(f"{c.key!r} is at index {pos} of {where}, not {c.index}", c.path)
    value = coll[c.key] if isinstance(coll, dict) else coll[pos]
    if not matches(value, c.value):
        raise DiffError(f"record {c.key!r} in {where} has changed", c.path)
    if isinstance(coll, dict):
        del coll[c.key]
    else:
        del coll[pos]
    return root


def apply_json(tree: JSON, d: Diff) -> JSON:
    """Apply a diff to a JSON tree (a copy is changed and returned)."""
    root = copy.deepcopy(tree)
    for c in d.changes:
        root = _apply_change(root, c)
    return root


def apply_diff(doc: Document, d: Diff) -> Document:
    """Apply a diff to a document; the result is validated. Raises DiffError."""
    data = apply_json(doc.model_dump(mode="json"), d)
    try:
        return Document.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0] if exc.errors() else {"loc": (), "msg": "invalid"}
        loc = "/".join(str(p) for p in first["loc"])
        raise DiffError(f"the result is not a valid document at {loc}: {first['msg']}") from None


# --------------------------------------------------------------------------------------
# ids touched


def _touched(d: Diff) -> tuple[list[str], list[str], list[str]]:
    added: dict[str, None] = {}
    updated: dict[str, None] = {}
    removed: dict[str, None] = {}
    for c in d.changes:
        owners = [p for i, p in enumerate(c.path) if i > 0 and _is_record_step(c.path, i)]
        if isinstance(c, (AddRecord, RemoveRecord)):
            is_record = isinstance(c.value, dict) and c.value.get("id") == c.key
            if c.path == ["layout"] and isinstance(c.value, dict):
                updated.update(dict.fromkeys(c.value))  # the boxes of a whole view
            elif c.path[:1] == ["layout"] and len(c.path) == 2:
                updated[c.key] = None  # a layout box of element `key`
            elif is_record:
                target = added if isinstance(c, AddRecord) else removed
                other = removed if isinstance(c, AddRecord) else added
                if c.key in other:
                    del other[c.key]
                    updated[c.key] = None  # moved or replaced in place
                else:
                    target[c.key] = None
            elif owners:
                updated[owners[-1]] = None
        elif owners:
            updated[owners[-1]] = None
        elif c.path[:1] == ["layout"] and len(c.path) >= 3:
            updated[c.path[2]] = None
    for key in list(updated):
        if key in added or key in removed:
            del updated[key]
    return list(added), list(updated), list(removed)


# Object keys whose values are keyed lists of records in the document model: a path step
# right after one of them is a record id.
_RECORD_LISTS = frozenset(
    {
        "types",
        "attributes",
        "functions",
        "device_types",
        "inputs",
        "outputs",
        "fields",
        "nodes",
        "connections",
        "external",
        "branches",
        "conditions",
        "paths",
    }
)


def _is_record_step(path: Path, i: int) -> bool:
    # `attributes` is a list of declarations on documents and declarations, but a dict of
    # settings on instances and devices; a settings key is never the last record id
    # wanted, yet it is harmless to report its owner instead.
    return path[i - 1] in _RECORD_LISTS and not _in_settings(path, i)


def _in_settings(path: Path, i: int) -> bool:
    # ... "nodes", "<node id>", "attributes", "<setting>": a setting, not a record
    return path[i - 1] == "attributes" and i >= 3 and path[i - 3] == "nodes"
