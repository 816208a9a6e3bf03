"""The threads of a program (`ThrProgram`), what pass `threads` (codegen/res2thr.py)
makes of the resolved program: scopes, threads with their kinds and rates, entries;
and its printer (`print_thr`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from blocks import SourceRef

from .res import ResProgram

ThreadKind = Literal["device", "flow", "path"]


@dataclass
class Scope:
    """A scope instance: the top scope of a part instance's view, or one of its paths."""

    id: int
    part: str  # part path
    scope: str | None  # None = the view's top scope, else the parallel path id
    thread: int
    name: str  # readable: PickAndPlace/Grasp, PickAndPlace/Grasp/close
    ref: SourceRef
    # an inlined composite function's top scope: the caller's scope and action node
    caller: tuple[int, str] | None = None


@dataclass
class Thread:
    id: int
    path: str
    kind: ThreadKind
    part: str  # the part instance whose view the root scope is in
    root: int  # root scope id
    ref: SourceRef
    # who starts it: (thread, scope, node) of a parallel block or a body, or of the
    # action entering a part with devices; None for the program's first thread
    starter: tuple[int, int, str] | None = None
    block: str = ""  # path threads: the parallel node (in `part`)
    next_link: int | None = None  # device threads: what their body starts
    chain_of: str = ""  # device and flow threads: the part whose entry chain holds it
    user: str = ""  # device threads: the part whose own control flow handles their errors
    rate: tuple[int, int] = (1, 0)
    children: list[int] = field(default_factory=list)  # threads started inside it
    scopes: list[int] = field(default_factory=list)  # scope instances it runs

    @property
    def periodic(self) -> bool:
        return self.rate[0] > 1


@dataclass
class Entry:
    """How a composite part instance is entered: its chain of threads (devices, then
    its own flow), or inlined into the caller's thread (no composite devices)."""

    part: str
    chain: list[int]  # thread ids; empty = inlined (functions) / the root (program)


@dataclass
class ThrProgram:
    res: ResProgram
    threads: list[Thread]
    scopes: list[Scope]
    entries: dict[str, Entry]  # composite part path → entry
    top: dict[str, int]  # composite part path → the scope id of its top scope
    path_scope: dict[tuple[str, str], int]  # (part path, path id) → scope id
    root_thread: int

    def descendants(self, t: int) -> list[int]:
        out: list[int] = []
        todo = list(self.threads[t].children)
        while todo:
            c = todo.pop(0)
            out.append(c)
            todo.extend(self.threads[c].children)
        return out

    def thread_of_part(self, part: str) -> int:
        return self.scopes[self.top[part]].thread


def print_thr(thr: ThrProgram) -> str:
    out = [f"threads of {thr.res.name}  (root: {thr.threads[thr.root_thread].path})", ""]
    for t in thr.threads:
        rate = "base rate" if not t.periodic else f"every {t.rate[0]} ticks from {t.rate[1]}"
        head = f"T{t.id} {t.kind:6} {t.path}  [{rate}]"
        if t.starter is not None:
            st, _sc, node = t.starter
            head += f"  started by T{st} at {node}"
        if t.next_link is not None:
            head += f"  body starts T{t.next_link}"
        if t.user:
            head += f"  errors to {t.user}"
        out.append(head + f"  # {t.ref}")
        for sid in t.scopes:
            s = thr.scopes[sid]
            how = (
                f"  (inlined, called from {thr.scopes[s.caller[0]].name} at {s.caller[1]})"
                if s.caller
                else ""
            )
            out.append(f"    scope S{s.id} {s.name} [{s.scope or 'top'}]{how}")
        if t.children:
            out.append("    starts: " + ", ".join(f"T{c}" for c in t.children))
    out.append("")
    for part, e in thr.entries.items():
        if e.chain:
            out.append(f"entry {part}: " + " -> ".join(thr.threads[c].path for c in e.chain))
    return "\n".join(out) + "\n"
