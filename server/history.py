"""An editor's undo and redo stacks, rebuilt from the stored revisions (docs/editor.md,
"Undo and redo"), so that they survive a reload.

The editor writes every gesture as one revision whose comment is the gesture's label;
an undo is written as the inverted diff with the comment `undo <label>`, a redo as the
diff again with `redo <label>`. Replaying the revisions of one author in order gives the
stacks the editor held:

- an edit (any other revision by the author made of operations) goes on the undo stack
  and empties the redo stack;
- `undo <label>`, where the undo stack's top entry has that label, moves the entry to the
  redo stack (the editor only writes it when that entry was undone); `redo <label>`
  likewise moves the redo stack's top back;
- another author's revision empties the redo stack (its diffs may no longer apply, as in
  the editor); an import or restore by the author empties both.

Each entry is answered with the diff of its revision's documents, which is what the
editor's live history holds (the server's answer to an operations request is the diff of
the documents before and after). That diff is the revision's stored delta when it has one
(server/storage.py, "Delta revisions": the operations' diff, written with the revision),
so a large document's history reads no document; revisions stored before deltas existed
are diffed from their documents. Only the last `WINDOW` revisions are read, so a very
long history is cut at its old end.
"""

from __future__ import annotations

from dataclasses import dataclass

from blocks import Diff, Document, diff, document_from_json

from .storage import DocumentKind, Storage

WINDOW = 200  # revisions read, newest first
MAX_DEPTH = 100  # entries answered per stack


@dataclass(frozen=True)
class Entry:
    label: str
    before: int  # the revision the entry's change was made on
    after: int  # the revision it made


@dataclass(frozen=True)
class Stacks:
    undo: list[tuple[Entry, Diff]]  # oldest first: the last is undone first
    redo: list[tuple[Entry, Diff]]


def rebuild(storage: Storage, kind: DocumentKind, name: str, author: str, depth: int) -> Stacks:
    """The stacks `author` had after the latest revision, `depth` entries at most each."""
    metas = storage.list_revisions(kind, name)[-WINDOW:]
    undo: list[Entry] = []
    redo: list[Entry] = []
    for meta in metas:
        r = meta.revision
        if meta.author != author:
            redo.clear()
            continue
        if meta.change != "operations":  # an import or a restore replaces the document
            undo.clear()
            redo.clear()
            continue
        comment = meta.comment or ""
        if undo and comment == f"undo {undo[-1].label}":
            redo.append(undo.pop())
        elif redo and comment == f"redo {redo[-1].label}":
            undo.append(redo.pop())
        else:
            undo.append(Entry(comment or "edit", r - 1, r))
            redo.clear()

    documents: dict[int, Document] = {}  # consecutive entries share a revision: read once

    def document(revision: int) -> Document:
        if revision not in documents:
            rev = storage.get_revision(kind, name, revision)
            documents[revision] = document_from_json(rev.data)
        return documents[revision]

    def change(e: Entry) -> Diff:
        delta = storage.get_delta(kind, name, e.after)
        if delta is not None:
            return Diff.model_validate_json(delta)
        return diff(document(e.before), document(e.after))

    def with_diffs(entries: list[Entry]) -> list[tuple[Entry, Diff]]:
        out = []
        for e in entries[-depth:]:
            d = change(e)
            if d:  # an edit that changed nothing is not in the editor's history either
                out.append((e, d))
        return out

    return Stacks(with_diffs(undo), with_diffs(redo))
