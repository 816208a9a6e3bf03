"""The latest revision of recently edited documents, kept in memory as JSON trees, so that an
edit costs what it changes instead of reading, parsing and writing the whole document
(docs/architecture.md, "Edits of large documents").

The storage stays the truth. An entry holds the JSON tree (`blocks.document_to_json`'s
form) of one revision of one document and is used only while that revision is still the
latest stored one: every use first asks the storage for the latest revision number (one
small query), so a write by another `Storage` object or another process makes the entry
stale and it is read again. Writes go through `edit`, one at a time per document (a lock
per document): the change is committed first and applied to the tree only once the
commit returned, so a refused or failed write leaves the entry as it was; a failure while
applying it drops the entry (the next edit reads the document again).

The trees are bounded by the total size of their canonical text (`max_bytes`; a tree takes
about three times its text in memory): the least recently used entries are dropped first,
and a document larger than the bound is never kept (each of its edits reads it again).

Snapshots: an edit is stored as a delta (server/storage.py); after `SNAPSHOT_EVERY`
deltas, or once the deltas since the last snapshot add up to the document's size, the
entry says a snapshot is due (`Edited.snapshot_due`) and the caller writes one after its
answer has been sent (`write_snapshot`), so reading any revision replays a bounded number
of deltas.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

from blocks import Diff, apply_json

from .storage import DocumentKind, RevisionMeta, Storage

SNAPSHOT_EVERY = 64  # deltas after a snapshot at most before the next one
DEFAULT_MAX_BYTES = 160 * 1024 * 1024  # canonical text of all trees kept

Key = tuple[DocumentKind, str]
T = TypeVar("T")
# What a write computes from an entry: its own result, the diff, the commit, the new tree.
Change = tuple[T, Diff, Callable[[], RevisionMeta], dict[str, Any] | None]


@dataclass
class Entry:
    """One document's latest revision as the cache holds it (changed only under the
    document's lock, by `DocumentCache.edit`)."""

    revision: int
    tree: dict[str, Any]
    size: int  # bytes of canonical text, as read, plus the deltas since
    chain: int  # deltas since the last snapshot
    chain_bytes: int = 0
    index: dict[int, Any] = field(default_factory=dict)  # server/localedit.py's, of the tree


@dataclass(frozen=True)
class Edited:
    meta: RevisionMeta
    snapshot_due: bool


@dataclass
class _Slot:
    lock: threading.Lock = field(default_factory=threading.Lock)
    entry: Entry | None = None


class DocumentCache:
    def __init__(
        self, max_bytes: int = DEFAULT_MAX_BYTES, *, snapshot_every: int = SNAPSHOT_EVERY
    ) -> None:
        self.max_bytes = max_bytes
        self.snapshot_every = snapshot_every
        self._slots: dict[Key, _Slot] = {}
        self._order: OrderedDict[Key, int] = OrderedDict()  # kept entries: key -> size
        self._lock = threading.Lock()
        self.loads = 0  # documents read from the storage (for tests and the benchmark)

    def _slot(self, key: Key) -> _Slot:
        with self._lock:
            slot = self._slots.get(key)
            if slot is None:
                slot = self._slots[key] = _Slot()
            return slot

    def _load(self, storage: Storage, kind: DocumentKind, name: str) -> Entry:
        rev = storage.get_revision(kind, name)
        self.loads += 1
        return Entry(rev.meta.revision, rev.data, rev.size, rev.replayed)

    def _keep(self, key: Key, slot: _Slot, entry: Entry | None) -> None:
        """Keep (or forget, for None) the entry of `key`, within the bound."""
        slot.entry = entry if entry is not None and entry.size <= self.max_bytes else None
        with self._lock:
            self._order.pop(key, None)
            if slot.entry is None:
                return
            self._order[key] = slot.entry.size
            total = sum(self._order.values())
            for old in list(self._order):
                if total <= self.max_bytes or old == key:
                    break
                total -= self._order.pop(old)
                self._slots[old].entry = None  # its next use reads it again

    @contextmanager
    def held(
        self, storage: Storage, kind: DocumentKind, name: str, revision: int | None = None
    ) -> Iterator[Entry | None]:
        """The entry of the latest revision while the caller reads it (under the document's
        lock, so no edit changes the tree meanwhile; it must not be changed), or None when
        the cache does not hold it or `revision` is not the latest. A whole-document read
        of a document being edited uses it instead of building a second tree of it."""
        key = (kind, name)
        slot = self._slot(key)
        with slot.lock:
            entry = slot.entry
            if entry is not None:
                latest = storage.latest_revision(kind, name)
                if entry.revision != latest or revision not in (None, latest):
                    entry = None
            yield entry

    def forget(self, kind: DocumentKind, name: str) -> None:
        slot = self._slot((kind, name))
        with slot.lock:
            self._keep((kind, name), slot, None)

    def edit(
        self,
        storage: Storage,
        kind: DocumentKind,
        name: str,
        change: Callable[[Entry], Change[T]],
    ) -> tuple[T, Edited]:
        """Run one write on the latest revision, under the document's lock.

        `change(entry)` gets the current entry (its tree must not be changed) and returns
        (its own result, the diff its revision makes, the commit to run, the new tree or
        None). The commit runs; then the tree is replaced by the new one, or the diff is
        applied to it in place (in time proportional to the paths it follows)."""
        key = (kind, name)
        slot = self._slot(key)
        with slot.lock:
            entry = slot.entry
            if entry is None or entry.revision != storage.latest_revision(kind, name):
                entry = self._load(storage, kind, name)
            try:
                out, d, commit, new_tree = change(entry)
            except BaseException:
                self._keep(key, slot, entry)  # unchanged: the tree was only read
                raise
            meta = commit()
            try:
                if new_tree is not None:
                    entry.tree, entry.index = new_tree, {}
                else:
                    entry.tree = apply_json(entry.tree, d, in_place=True)
                    lists = (["nodes"], ["connections"])
                    if any(c.kind != "replace" and c.path[-1:] in lists for c in d.changes):
                        entry.index = {}  # records added or removed: positions moved
            except Exception:  # pragma: no cover - the diff was made from this tree
                self._keep(key, slot, None)
                return out, Edited(meta, False)
            grown = len(d.model_dump_json())
            entry.revision = meta.revision
            entry.size += grown
            entry.chain += 1
            entry.chain_bytes += grown
            due = entry.chain >= self.snapshot_every or entry.chain_bytes >= entry.size
            if due:
                entry.chain, entry.chain_bytes = 0, 0
            self._keep(key, slot, entry)
            return out, Edited(meta, due)


def write_snapshot(storage: Storage, kind: DocumentKind, name: str, revision: int) -> None:
    """Store the whole text of `revision` (read back through its deltas), so that reads
    of it and of the revisions after it start there. Runs after an answer was sent."""
    text = storage.get_revision(kind, name, revision).document
    storage.store_snapshot(kind, name, revision, text)
