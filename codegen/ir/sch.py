"""The schedule of a program (`SchProgram`), what pass `schedule` (codegen/thr2sch.py)
makes of its threads: per scope its states and activities; and its printer
(`print_sch`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .thr import ThrProgram

ResumeKind = Literal["wait", "call", "chain", "block", "body"]


@dataclass
class State:
    pc: int
    node: str
    mode: Literal["enter", "resume"]
    kind: str  # node kind, or the resume kind
    label: str


@dataclass
class Activity:
    id: int
    scope: int
    kind: Literal["main", "source"]
    source: str | None  # the source node driving it
    entry: str | None  # first node entered (None: idle from the start)
    nodes: list[str]  # reachable nodes, in order of discovery
    states: list[State] = field(default_factory=list)
    enter: dict[str, int] = field(default_factory=dict)  # node → pc of ENTER
    resume: dict[str, int] = field(default_factory=dict)  # node → pc of RESUME
    resume_kind: dict[str, ResumeKind] = field(default_factory=dict)
    polls: list[str] = field(default_factory=list)  # resume states that poll every tick

    def label(self, pc: int) -> str:
        if pc == 0:
            return "idle"
        return self.states[pc - 1].label


@dataclass
class ScopeSched:
    scope: int
    activities: list[int]
    timers: list[str]  # timer source nodes
    interrupts: list[str]  # interrupt source nodes
    part_with_paths: bool  # a top scope of a part that has parallel paths


@dataclass
class SchProgram:
    thr: ThrProgram
    scopes: list[ScopeSched]
    activities: list[Activity]
    callee: dict[tuple[int, str], int]  # (scope, action node) → inlined callee scope
    durative: dict[tuple[str, str], ResumeKind]  # (part, node) → how it waits


def print_sch(sch: SchProgram) -> str:
    thr = sch.thr
    out = [f"schedule of {thr.res.name}", ""]
    for t in thr.threads:
        rate = "base rate" if not t.periodic else f"every {t.rate[0]} ticks from {t.rate[1]}"
        out.append(f"T{t.id} {t.path}  [{rate}]")
        for sid in t.scopes:
            ss = sch.scopes[sid]
            s = thr.scopes[sid]
            part = thr.res.parts[s.part]
            assert part.flow is not None
            out.append(f"  scope S{sid} {s.name}")
            for tid in ss.timers:
                n = part.flow.nodes[tid]
                out.append(f"    timer {tid}: every {n.period} ticks from {n.phase}")
            for iid in ss.interrupts:
                out.append(f"    interrupt {iid}: {part.flow.nodes[iid].trigger_text}")
            for aid in ss.activities:
                a = sch.activities[aid]
                what = "main" if a.kind == "main" else f"source {a.source}"
                out.append(f"    activity A{a.id} {what}: starts at {a.entry or 'idle'}")
                for st in a.states:
                    n = part.flow.nodes[st.node]
                    nxt = ", ".join(f"{p}->{tg}" for p, tg in n.out.items() if tg is not None)
                    poll = "  (polls)" if st.mode == "resume" and st.node in a.polls else ""
                    out.append(
                        f"      pc {st.pc:2} {st.label}{poll}"
                        + (f"  [{nxt}]" if nxt and st.mode == "enter" else "")
                    )
        out.append("")
    return "\n".join(out)
