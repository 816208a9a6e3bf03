"""The declaration tables every back end writes into the generated program for its
runtime (and the run's metadata): threads, blocks, parts, commit entries, HAL bindings,
error sites, event sites and tasks. Their contents are computed here, once, from the
mapped program; a back end only formats the rows in its language
(codegen/backends/python/emit.py `tables`, codegen/backends/c/_emit.py `_declarations`,
the C output's metadata in codegen/backends/c/_output.py).

A row is the record's fields, column → value, in the order of the table's columns below;
a column that names a slot holds the IR slot index (`SeqProgram.slots`), which a back end
maps to its own storage. `about` names the element the row is about, for a provenance
comment. docs/runtime.md gives what the runtime does with each table.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .._common import ref_text
from ..ir.map import MappedProgram
from ..ir.seq import Assign, EventMark, LSlot, LTable, SeqProgram, walk

# The columns of each table: the fields of its IR declaration (codegen/ir/seq.py,
# codegen/ir/map.py) and, last, what the mapping or the program adds.
THREAD_COLUMNS = (
    "id", "path", "kind", "rate", "status", "wake", "nextwake", "err", "mail", "block",
    "part", "starter", "user", "flow_part", "descendants", "pcs", "task",
)  # fmt: skip
BLOCK_COLUMNS = ("id", "name", "join", "paths", "owner", "status", "count", "err")
PART_COLUMNS = ("id", "path", "result", "err", "threads", "waiter")
# `target`: the committed slot's index among the commit's targets; `conflict`: the error
# site of a write conflict on it (-1: none)
COMMIT_COLUMNS = ("id", "thread", "shadow", "committed", "others", "target", "conflict")
HAL_COLUMNS = (
    "symbol", "channel", "field", "slot", "device", "site", "user", "readers", "sites", "status",
)  # fmt: skip
ERROR_COLUMNS = ("code", "element", "ref")  # ref: the source reference as text
EVENT_COLUMNS = ("element", "port", "thread")  # thread: the one whose code marks it (-1: none)
TASK_COLUMNS = ("id", "name", "period", "phase", "priority", "processor", "threads", "wake")


@dataclass(frozen=True)
class Row:
    fields: dict[str, Any]
    about: str = ""  # the element, for a provenance comment

    def __getitem__(self, column: str) -> Any:
        return self.fields[column]


@dataclass(frozen=True)
class Tables:
    threads: list[Row]
    blocks: list[Row]
    parts: list[Row]
    commit: list[Row]
    hal: list[Row]
    errors: list[Row]
    events: list[Row]
    tasks: list[Row]
    targets: dict[int, int] = field(default_factory=dict)  # committed slot → target index


def _row(record: Any, columns: tuple[str, ...], about: str = "", **extra: Any) -> Row:
    """The columns of an IR declaration (tuples as lists), then `extra`."""
    out: dict[str, Any] = {}
    for c in columns:
        if c in extra:
            out[c] = extra[c]
        else:
            v = getattr(record, c)
            out[c] = list(v) if isinstance(v, tuple) else v
    return Row(out, about)


def thread_tasks(mapping: MappedProgram) -> dict[int, int]:
    """Each thread's task (its requests, logs and events go to the task's queues)."""
    return {t: task.id for task in mapping.tasks for t in task.threads}


def event_threads(seq: SeqProgram) -> dict[int, int]:
    """Each event site's thread: the thread of the first function that marks it."""
    out: dict[int, int] = {}
    for f in seq.functions.values():
        for s in walk(f.body):
            if isinstance(s, EventMark):
                out.setdefault(s.event, f.thread)
    return out


def error_rows(seq: SeqProgram) -> list[Row]:
    return [
        Row({"code": e.code, "element": e.element, "ref": ref_text(e.ref)}, e.element)
        for e in seq.errors
    ]


def event_rows(seq: SeqProgram) -> list[Row]:
    owner = event_threads(seq)
    return [
        Row(
            {"element": ev.element, "port": ev.port, "thread": owner.get(ev.id, -1)},
            f"{ev.element}.{ev.port}",
        )
        for ev in seq.events
    ]


def tables(seq: SeqProgram, mapping: MappedProgram) -> Tables:
    """The declaration tables of a mapped program (`mapping.seq` is `seq`)."""
    thread_task = thread_tasks(mapping)
    targets: dict[int, int] = {}
    for e in seq.commit:
        targets.setdefault(e.committed, len(targets))
    return Tables(
        threads=[
            _row(t, THREAD_COLUMNS, ref_text(t.ref), task=thread_task[t.id]) for t in seq.threads
        ],
        blocks=[_row(b, BLOCK_COLUMNS, b.name) for b in seq.blocks],
        parts=[_row(p, PART_COLUMNS, p.path) for p in seq.parts],
        commit=[
            _row(
                e,
                COMMIT_COLUMNS,
                seq.slots[e.committed].name,
                target=targets[e.committed],
                conflict=seq.conflicts.get(e.committed, -1),
            )
            for e in seq.commit
        ],
        hal=[_row(h, HAL_COLUMNS, f"{h.device}.{h.field}") for h in seq.hal],
        errors=error_rows(seq),
        events=event_rows(seq),
        tasks=[_row(t, TASK_COLUMNS, t.name) for t in mapping.tasks],
        targets=targets,
    )


def directly_assigned(prog: SeqProgram) -> set[int]:
    """The slots some statement assigns (directly, or through a table of slots)."""
    out: set[int] = set()
    for f in prog.functions.values():
        for st in walk(f.body):
            if isinstance(st, Assign):
                if isinstance(st.dst, LSlot):
                    out.add(st.dst.index)
                elif isinstance(st.dst, LTable):
                    out.update(prog.tables[st.dst.table])
    return out
