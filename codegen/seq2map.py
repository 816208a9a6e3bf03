"""Pass `map` (seq2map): the sequential program → a mapped program: threads
assigned to tasks and processors (docs/targets.md), with the task table and a schedulability
estimate.

Mappings (docs/targets.md):
- `sequential`: one task, every thread in thread order, every tick.
- `single`: one processor; one task per distinct thread rate, rate-monotonic priorities
  (the shorter the period, the higher the priority; higher number = more urgent).
- `multi[:N]`: N processors (default: one more than the composite devices with periodic
  threads): each device's periodic threads form a task on processors 1..N-1 in turn; the
  rest is mapped as `single` on processor 0.
- a mapping file (JSON): tasks with thread patterns (fnmatch over thread paths, e.g.
  `PickAndPlace/*/loop`); a thread goes to the first task whose pattern matches.

A mapping changes speed and structure, never values (docs/language.md §9.3): a thread only ever
reacts at ticks of its rate's grid, and a task with period P runs its threads at the ticks of that
grid, so every mapping gives the same trace.
"""

from __future__ import annotations

import fnmatch
import json
import math
from dataclasses import replace
from pathlib import Path

from ._common import NEVER, CodegenError, Scalar
from .ir.map import MappedProgram, ProcessorLoad, Task
from .ir.seq import Attempt, Dispatch, If, Prim, SeqProgram, SlotDecl, Stmt

INT = Scalar("INTEGER")

# Nanoseconds per IR operation, for the estimate when nothing was measured.
NS_PER_OP = {"python": 60.0, "c": 2.0}


def seq2map(
    seq: SeqProgram,
    mapping: str = "sequential",
    language: str = "python",
    measured: dict[str, float] | None = None,
) -> MappedProgram:
    """`mapping`: a mapping name or the path of a mapping file. `measured`: task name →
    the longest execution time measured (ns) in a simulation run of the same mapping."""
    rates = [t.rate for t in seq.threads]
    if mapping == "sequential":
        tasks = [Task(0, "all", 1, 0, 1, 0, [t.id for t in seq.threads])]
        kind, procs = "sequential", 1
    elif mapping == "single":
        tasks = _by_rate(seq, [t.id for t in seq.threads], 0)
        kind, procs = "single", 1
    elif mapping == "multi" or mapping.startswith("multi:"):
        n = None
        if mapping.startswith("multi:"):
            try:
                n = int(mapping.split(":", 1)[1])
            except ValueError:
                raise CodegenError(
                    f"multi:N needs a number of processors, got {mapping!r}"
                ) from None
            if n < 1:
                raise CodegenError("multi:N needs at least one processor")
        tasks, procs = _multi(seq, n)
        kind = "multi"
    else:
        path = Path(mapping)
        if not path.is_file():
            raise CodegenError(
                f"unknown mapping {mapping!r}: use sequential, single, multi[:N] or a mapping file"
            )
        tasks, procs = _explicit(seq, path)
        kind = "explicit"
    del rates
    # one wake-up slot per task (the earliest wake tick of its threads)
    slots = list(seq.slots)
    for task in tasks:
        task.wake = len(slots)
        init = min((seq.slots[seq.threads[t].wake].init for t in task.threads), default=NEVER)
        slots.append(SlotDecl(len(slots), f"task {task.name}.wake", INT, init, "wake"))
    out = MappedProgram(
        replace(seq, slots=slots), _name(mapping), kind, procs, tasks, language=language
    )
    for task in tasks:
        task.ops = sum(_thread_ops(seq, t) for t in task.threads)
        if measured and task.name in measured:
            task.measured_ns = measured[task.name]
    out.loads = schedulability(out)
    return out


def _name(mapping: str) -> str:
    p = Path(mapping)
    return p.stem if p.suffix == ".json" else mapping


def _by_rate(
    seq: SeqProgram, threads: list[int], processor: int, start: int = 0, prefix: str = ""
) -> list[Task]:
    groups: dict[tuple[int, int], list[int]] = {}
    for t in threads:
        groups.setdefault(seq.threads[t].rate, []).append(t)
    periods = sorted({p for p, _ph in groups})
    tasks: list[Task] = []
    for (p, ph), members in sorted(groups.items()):
        prio = len(periods) - periods.index(p)  # shortest period: highest number
        name = f"{prefix}base" if p == 1 else f"{prefix}every_{p}" + (f"_from_{ph}" if ph else "")
        tasks.append(Task(start + len(tasks), name, p, ph, prio, processor, members))
    return tasks


def _multi(seq: SeqProgram, n: int | None) -> tuple[list[Task], int]:
    by_device: dict[str, list[int]] = {}
    devices = [t for t in seq.threads if t.kind == "device"]
    for t in seq.threads:
        if t.rate[0] <= 1:
            continue
        owner = next(
            (
                d.path
                for d in sorted(devices, key=lambda d: -len(d.path))
                if t.path.startswith(d.path + "/")
            ),
            None,
        )
        if owner is not None:
            by_device.setdefault(owner, []).append(t.id)
    procs = n if n is not None else len(by_device) + 1
    tasks: list[Task] = []
    assigned: set[int] = set()
    if procs > 1:
        for i, (dev, members) in enumerate(by_device.items()):
            proc = 1 + i % (procs - 1)
            for sub in _by_rate(
                seq, members, proc, len(tasks), prefix=dev.rsplit("/", 1)[-1] + "_"
            ):
                tasks.append(sub)
            assigned.update(members)
    rest = [t.id for t in seq.threads if t.id not in assigned]
    tasks += _by_rate(seq, rest, 0, len(tasks))
    for i, t in enumerate(tasks):
        t.id = i
    return tasks, procs


def _explicit(seq: SeqProgram, path: Path) -> tuple[list[Task], int]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise CodegenError(f"{path}: cannot read the mapping file: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("tasks"), list):
        raise CodegenError(f"{path}: a mapping file is an object with a list `tasks`")
    procs = int(data.get("processors", 1))
    tasks: list[Task] = []
    taken: set[int] = set()
    for i, spec in enumerate(data["tasks"]):
        if not isinstance(spec, dict) or not isinstance(spec.get("threads"), list):
            raise CodegenError(
                f"{path}: tasks[{i}] needs `threads`: a list of thread paths or patterns"
            )
        members = []
        for t in seq.threads:
            if t.id in taken:
                continue
            if any(fnmatch.fnmatchcase(t.path, str(pat)) for pat in spec["threads"]):
                members.append(t.id)
        taken.update(members)
        proc = int(spec.get("processor", 0))
        if not 0 <= proc < procs:
            raise CodegenError(f"{path}: tasks[{i}] is on processor {proc}, the target has {procs}")
        name = str(spec.get("name", f"task{i}"))
        if not members:
            raise CodegenError(f"{path}: task {name!r} matches no thread")
        period, phase = _common_rate(seq, members)
        if "period" in spec:
            want = round(float(spec["period"]) / seq.tick)
            if want < 1 or period % want:
                raise CodegenError(
                    f"{path}: task {name!r} cannot run every {spec['period']} s: its threads need "
                    f"every {period * seq.tick:g} s"
                )
            period = want
            phase = phase % want
        tasks.append(
            Task(len(tasks), name, period, phase, int(spec.get("priority", 1)), proc, members)
        )
    rest = [t.id for t in seq.threads if t.id not in taken]
    if rest:
        p, ph = _common_rate(seq, rest)
        tasks.append(Task(len(tasks), "default", p, ph, 1, 0, rest))
    return tasks, procs


def _common_rate(seq: SeqProgram, threads: list[int]) -> tuple[int, int]:
    g = 0
    for t in threads:
        g = math.gcd(g, seq.threads[t].rate[0])
    phases = {seq.threads[t].rate[1] % g for t in threads} if g > 1 else {0}
    if g <= 1 or len(phases) != 1:
        return 1, 0
    return g, phases.pop()


# ---- schedulability ------------------------------------------------------------------


def _count(body: list[Stmt]) -> int:
    n = 0
    for s in body:
        n += 1
        if isinstance(s, If):
            n += max(_count(s.then), _count(s.orelse))
        elif isinstance(s, Attempt):
            n += _count(s.body) + _count(s.handler)
        elif isinstance(s, Dispatch):
            n += sum(_count(b) for _pc, _l, b in s.cases)
        elif isinstance(s, Prim):
            n += 20 + 10 * (s.length or 1)
    return n


def _thread_ops(seq: SeqProgram, t: int) -> int:
    """Operations of the functions the thread runs (an upper bound of one reaction)."""
    return sum(_count(f.body) for f in seq.functions.values() if f.thread == t)


def schedulability(m: MappedProgram) -> list[ProcessorLoad]:
    seq = m.seq
    tick_ns = seq.tick * 1e9
    per_op = NS_PER_OP.get(m.language, 60.0)
    loads: list[ProcessorLoad] = []
    for proc in range(m.processors):
        tasks = [t for t in m.tasks if t.processor == proc]
        if not tasks:
            loads.append(ProcessorLoad(proc, [], 0.0, 0.0, True, "estimated"))
            continue
        hyper = 1
        for t in tasks:
            hyper = hyper * t.period // math.gcd(hyper, t.period)
        hyper = min(hyper, 100_000)
        measured = all(t.measured_ns is not None for t in tasks)

        def work(t: Task, measured: bool = measured) -> float:
            return (
                float(t.measured_ns) if measured and t.measured_ns is not None else t.ops * per_op
            )

        peak = 0.0
        for k in range(hyper):
            w = sum(work(t) for t in tasks if (k - t.phase) % t.period == 0)
            peak = max(peak, w)
        util = sum(work(t) / t.period for t in tasks) / tick_ns
        loads.append(
            ProcessorLoad(
                proc,
                [t.name for t in tasks],
                peak,
                util,
                peak <= tick_ns,
                "measured" if measured else "estimated",
            )
        )
    return loads
