"""Pass `schedule` (thr2sch): threads → per thread the state machines of its scopes.

A scope instance runs **activities**: its main activity (from its `start`) and one per
event source that drives an action (a periodic loop is such an activity). Each activity is
a state machine over the nodes it can reach; its program counter (`pc`) is

- `0`: idle (a source activity waiting for its next event; a main activity whose start is
  unconnected, or that has nothing left to do);
- `ENTER n`: control has just arrived at node n and runs it (instantaneous nodes are only
  ever in this state during a reaction, docs/language.md §9.3 step 3);
- `RESUME n`: a durative node waiting for a later tick: a `wait`, an action running an
  inlined composite (`call`) or a part with devices (`chain`), a `parallel` block waiting
  for its paths (`block`), a `body` waiting for the link it started.

Within one tick a reaction passes from `ENTER` to `ENTER` as far as the graph leads and
stops at a `RESUME` (or idle, or the end of the scope). The order in a reaction: the
scope's sources fire (timers due at this tick, interrupt edges), source activities react
in node order, then the main activity (docs/language.md §9.3 steps 2 and 3).

Data-triggered sets run in topological order of their direct connections (already fixed
by the resolve pass in each action's instance list).
"""

from __future__ import annotations

from typing import Literal

from ._common import CodegenError
from .ir.res import ResNode, ResPart
from .ir.sch import Activity, ResumeKind, SchProgram, ScopeSched, State
from .ir.thr import ThrProgram


def thr2sch(thr: ThrProgram) -> SchProgram:
    res = thr.res
    callee: dict[tuple[int, str], int] = {}
    for s in thr.scopes:
        if s.caller is not None:
            callee[s.caller] = s.id
    durative: dict[tuple[str, str], ResumeKind] = {}
    for part in res.parts.values():
        if part.flow is None:
            continue
        for n in part.flow.nodes.values():
            kind = _resume_kind(thr, part, n)
            if kind is not None:
                durative[(part.path, n.id)] = kind
    scopes: list[ScopeSched] = []
    activities: list[Activity] = []
    for s in thr.scopes:
        part = res.parts[s.part]
        assert part.flow is not None
        nodes = part.flow.scope_nodes(s.scope)
        timers = [n.id for n in nodes if n.kind == "source" and n.interrupt is None]
        interrupts = [n.id for n in nodes if n.kind == "source" and n.interrupt is not None]
        acts: list[int] = []
        start = part.flow.nodes[part.flow.starts[s.scope]]
        main = _activity(len(activities), s.id, "main", None, start.id, part, durative)
        activities.append(main)
        acts.append(main.id)
        for n in nodes:
            if n.kind == "source" and n.out.get("event"):
                a = _activity(len(activities), s.id, "source", n.id, n.out["event"], part, durative)
                activities.append(a)
                acts.append(a.id)
        seen: dict[str, int] = {}
        for aid in acts:
            for node, _pc in activities[aid].resume.items():
                if node in seen:
                    raise CodegenError(
                        "this durative node can be reached from two activities of one scope "
                        "(its start and an event source, or two sources): give each its own path",
                        part.flow.nodes[node].ref,
                    )
                seen[node] = aid
        with_paths = s.scope is None and any(
            sc != s.id and thr.scopes[sc].part == s.part for sc in _part_scopes(thr, s.part)
        )
        scopes.append(ScopeSched(s.id, acts, timers, interrupts, with_paths))
    return SchProgram(thr, scopes, activities, callee, durative)


def _part_scopes(thr: ThrProgram, part: str) -> list[int]:
    return [s.id for s in thr.scopes if s.part == part]


def _resume_kind(thr: ThrProgram, part: ResPart, n: ResNode) -> ResumeKind | None:
    if n.kind == "wait":
        return "wait"
    if n.kind == "parallel":
        return "block"
    if n.kind == "body":
        return "body"
    if n.kind == "action":
        for p in n.instances:
            c = thr.res.parts[p]
            if c.impl == "composite":
                return "chain" if thr.entries.get(c.path) and thr.entries[c.path].chain else "call"
    return None


def _activity(
    aid: int,
    scope: int,
    kind: Literal["main", "source"],
    source: str | None,
    first: str,
    part: ResPart,
    durative: dict[tuple[str, str], ResumeKind],
) -> Activity:
    assert part.flow is not None
    flow = part.flow
    entry = first
    if kind == "main":
        entry = flow.nodes[first].out.get("out")  # type: ignore[assignment]
    act = Activity(aid, scope, kind, source, entry, [])
    if entry is None:
        return act
    todo = [entry]
    while todo:
        nid = todo.pop(0)
        if nid in act.enter:
            continue
        n = flow.nodes[nid]
        act.nodes.append(nid)
        pc = len(act.states) + 1
        act.enter[nid] = pc
        act.states.append(State(pc, nid, "enter", n.kind, f"enter {_describe(part, n)}"))
        rk = durative.get((part.path, nid))
        if rk is not None:
            pc = len(act.states) + 1
            act.resume[nid] = pc
            act.resume_kind[nid] = rk
            act.states.append(State(pc, nid, "resume", rk, f"in {_describe(part, n)}"))
            if rk == "wait" and any(c is not None for _i, c, _s, _t in n.conditions):
                act.polls.append(nid)
            if rk in ("call", "chain") and any(e.condition is not None for e in n.external):
                act.polls.append(nid)
        for port, target in n.out.items():
            if target is not None and target not in act.enter:
                todo.append(target)
            del port
    return act


def _describe(part: ResPart, n: ResNode) -> str:
    if n.kind == "action":
        names = [p.rsplit("/", 1)[-1] for p in n.instances]
        return f"{n.id} ({', '.join(names)})"
    if n.kind == "terminal":
        return f"{n.id} (terminal {n.event})"
    return f"{n.id} ({n.kind})"
