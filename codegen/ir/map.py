"""The mapped program (`MappedProgram`), what pass `map` (codegen/seq2map.py) makes of
the sequential program: its tasks on processors; its printer (`print_map`) and the
task and load tables the API and the command line show.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from .seq import SeqProgram


@dataclass
class Task:
    id: int
    name: str
    period: int  # ticks
    phase: int
    priority: int  # higher = more urgent
    processor: int
    threads: list[int]
    wake: int = -1  # slot: the earliest wake-up tick of its threads
    ops: int = 0  # estimated operations of one release (worst case)
    measured_ns: float | None = None  # max execution time measured in a run


@dataclass
class ProcessorLoad:
    processor: int
    tasks: list[str]
    work_per_tick_ns: float  # the most work released in one tick (over a hyperperiod)
    utilisation: float  # Σ work / period, as a fraction of the tick
    schedulable: bool
    source: str  # "estimated" or "measured"


@dataclass
class MappedProgram:
    seq: SeqProgram
    name: str
    kind: str  # sequential, single, multi, explicit
    processors: int
    tasks: list[Task]
    loads: list[ProcessorLoad] = field(default_factory=list)
    language: str = "python"
    # The run configuration's attribute overrides the program was generated with (the
    # output's README lists them); set by the pass driver, which has them.
    overrides: dict[str, str] = field(default_factory=dict)


def print_map(m: MappedProgram) -> str:
    seq = m.seq
    out = [
        f"mapping {m.name} ({m.kind}) of {seq.name}: {m.processors} processor(s), "
        f"tick {seq.tick:g} s",
        "",
    ]
    out.append(f"{'task':24} {'period':>10} {'priority':>8} {'proc':>4}  threads")
    for t in m.tasks:
        period = f"{t.period * seq.tick * 1000:g} ms"
        names = ", ".join(seq.threads[i].path for i in t.threads)
        out.append(f"{t.name:24} {period:>10} {t.priority:>8} {t.processor:>4}  {names}")
    out.append("")
    out.append("schedulability (per processor: the most work released in one tick vs the tick):")
    for ld in m.loads:
        verdict = "ok" if ld.schedulable else "OVERLOADED"
        out.append(
            f"  processor {ld.processor}: {ld.work_per_tick_ns / 1000:.2f} us per tick of "
            f"{seq.tick * 1e6:g} us, utilisation {ld.utilisation * 100:.2f}% "
            f"({ld.source}) {verdict}"
        )
    return "\n".join(out) + "\n"


def task_table(m: MappedProgram) -> list[dict[str, Any]]:
    seq = m.seq
    return [
        {
            "task": t.name,
            "period_s": t.period * seq.tick,
            "phase_s": t.phase * seq.tick,
            "priority": t.priority,
            "processor": t.processor,
            "threads": [seq.threads[i].path for i in t.threads],
            "estimated_ops": t.ops,
            "measured_ns": t.measured_ns,
        }
        for t in m.tasks
    ]


def load_table(m: MappedProgram) -> list[dict[str, Any]]:
    return [
        {
            "processor": ld.processor,
            "tasks": ld.tasks,
            "work_per_tick_s": ld.work_per_tick_ns * 1e-9,
            "tick_s": m.seq.tick,
            "utilisation": ld.utilisation,
            "schedulable": ld.schedulable,
            "times": ld.source,
        }
        for ld in m.loads
    ]
