"""The ports table of the revisions answered last (docs/api.md, "Ports"), so that reading a
document again does not resolve it again.

A revision's text never changes; its table (`blocks.document_ports`) depends on it and on
the libraries its imports resolved to. An entry therefore keeps, for every library the
computation asked the loader for, the latest stored revision of that library at the time
(0: none stored, the shipped one or nothing); it is used only while those are still the
latest, so a library changed by this process or another one makes its importers'
tables computed again. Validating an entry is one small query per such library, where
computing a table means validating the whole document (about 0.5 s at 2,000 blocks,
docs/performance.md). Writes put the table of the revision they made, so the pages that
follow the document (docs/editor.md, "Live changes") read it from here.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from blocks import Document, DocumentPorts, LibraryLoader, document_ports

from .storage import DocumentKind, NotFound, Storage

Key = tuple[DocumentKind, str, int]  # kind, name, revision (0: a shipped library)


@dataclass(frozen=True)
class _Entry:
    libraries: tuple[tuple[str, int], ...]  # (library name, its latest stored revision)
    ports: DocumentPorts


def _stored(storage: Storage, name: str) -> int:
    try:
        return storage.latest_revision("library", name)
    except NotFound:
        return 0


class PortsCache:
    def __init__(self, size: int = 16) -> None:
        self._size = size
        self._entries: OrderedDict[Key, _Entry] = OrderedDict()
        self._lock = threading.Lock()

    def table(
        self,
        key: Key,
        document: Callable[[], Document],
        storage: Storage,
        make_loader: Callable[[Storage], LibraryLoader],
    ) -> DocumentPorts:
        """The table of revision `key`; `document` gives its document when it has to be
        computed, with a loader of its own (`make_loader`: one that has read nothing yet,
        so that every library it loads is read after its revision was noted)."""
        with self._lock:
            entry = self._entries.get(key)
        if entry is not None and all(_stored(storage, n) == r for n, r in entry.libraries):
            with self._lock:
                if key in self._entries:
                    self._entries.move_to_end(key)
            return entry.ports
        seen: dict[str, int] = {}
        loader = make_loader(storage)

        def recording(name: str, version: str) -> Document | None:
            # Read before the loader reads: a library committed in between makes the
            # entry look stale next time (computed again), never fresh when it is not.
            seen.setdefault(name, _stored(storage, name))
            return loader(name, version)

        ports = document_ports(document(), recording)
        with self._lock:
            self._entries[key] = _Entry(tuple(seen.items()), ports)
            self._entries.move_to_end(key)
            while len(self._entries) > self._size:
                self._entries.popitem(last=False)
        return ports
