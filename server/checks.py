"""Background checks of large documents (docs/api.md, "Large documents").

An edit of a document larger than `inline_check_max_bytes` is answered without waiting
for the checker (`diagnostics_status: "pending"`); the route asks for the new revision's
check here (`want`). One daemon thread per app checks, one document at a time, the latest
revision asked for of each document: a revision that is no longer the latest when its
turn comes, or once its check is done, is dropped (the newer one is checked instead), so
a burst of edits costs one check after it, not one per edit. Results are kept per document
(the latest checked revision only); the document's event stream sends each one as `event:
diagnostics` (server/events.py) and GET …/check answers from it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from blocks import Diagnostic, LibraryLoader, check, document_from_json

from .storage import DocumentKind, NotFound, Storage

Key = tuple[DocumentKind, str]


class BackgroundChecks:
    def __init__(self, storage: Storage, make_loader: Callable[[Storage], LibraryLoader]) -> None:
        self._storage = storage
        self._make_loader = make_loader
        self._wanted: dict[Key, int] = {}
        self._done: dict[Key, tuple[int, list[Diagnostic]]] = {}
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self._closed = False
        self.dropped = 0  # checks not run or not kept because a newer revision came

    def want(self, kind: DocumentKind, name: str, revision: int) -> None:
        with self._cond:
            key = (kind, name)
            if self._wanted.get(key, 0) < revision:
                self._wanted[key] = revision
            if self._thread is None and not self._closed:
                self._thread = threading.Thread(
                    target=self._run, name="dualflow-checks", daemon=True
                )
                self._thread.start()
            self._cond.notify_all()

    def result(self, kind: DocumentKind, name: str) -> tuple[int, list[Diagnostic]] | None:
        """The latest check done of the document: (its revision, its diagnostics)."""
        with self._cond:
            return self._done.get((kind, name))

    def running(self, kind: DocumentKind, name: str, revision: int) -> bool:
        """Whether a check of exactly `revision` is asked for and not done yet."""
        with self._cond:
            key = (kind, name)
            return self._wanted.get(key) == revision and self._done.get(key, (0, []))[0] < revision

    def wait(self, kind: DocumentKind, name: str, revision: int, timeout: float) -> bool:
        """Wait until the check of `revision` is done or no longer asked for (a newer
        revision came), `timeout` s at most; whether it is done."""
        key = (kind, name)
        with self._cond:
            self._cond.wait_for(
                lambda: (
                    self._done.get(key, (0, []))[0] >= revision or self._wanted.get(key) != revision
                ),
                timeout,
            )
            return self._done.get(key, (0, []))[0] == revision

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _next(self) -> tuple[Key, int] | None:
        with self._cond:
            while not self._closed:
                for key, revision in self._wanted.items():
                    if self._done.get(key, (0, []))[0] < revision:
                        return key, revision
                self._cond.wait()
            return None

    def _latest(self, key: Key) -> int:
        try:
            return self._storage.latest_revision(*key)
        except NotFound:
            return 0

    def _run(self) -> None:
        while (job := self._next()) is not None:
            (kind, name), revision = job
            latest = self._latest((kind, name))
            if latest != revision:
                self.dropped += 1
                with self._cond:  # a newer one will be asked for (or the document is gone)
                    if self._wanted.get((kind, name)) == revision:
                        if latest > revision:
                            self._wanted[(kind, name)] = latest
                        else:
                            del self._wanted[(kind, name)]
                    self._cond.notify_all()
                continue
            try:
                doc = document_from_json(self._storage.get_revision(kind, name, revision).data)
                diagnostics = check(doc, self._make_loader(self._storage))
                del doc
            except Exception:  # pragma: no cover - a stored document always loads
                with self._cond:
                    self._wanted.pop((kind, name), None)
                    self._cond.notify_all()
                continue
            with self._cond:
                if self._wanted.get((kind, name), 0) > revision:
                    self.dropped += 1  # stale on arrival: the newer one is checked next
                    self._cond.notify_all()
                    continue
                self._done[(kind, name)] = (revision, diagnostics)
                self._cond.notify_all()
