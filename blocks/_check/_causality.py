"""Causality (K): cycles of data triggering (docs/language.md §7) and instantaneous loops in the
control flow (docs/language.md §9.3).

When does time pass? (docs/diagnostics/flow.md, K002) Within one tick a thread passes
through as many nodes as its graph leads it to. Time passes only
- in an action that takes time: one holding a composite function (it may wait), or a
  function whose implementation is not known here; an action is instantaneous when all
  its instances are primitive functions or expression evaluators (docs/language.md §5);
- in a wait, or an external event, on an event source (a timer or an interrupt): an
  event is seen once, so waiting for it always lasts until a later event;
- at a body (the user's control flow runs there).
A boolean condition may already hold when its wait (or action) is entered, so a wait
condition or an external event with a boolean expression passes in zero time. A
parallel block passes in zero time when its paths can all (join `all`) or one of them
(join `first`) reach an end in zero time. A loop of control-flow connections with no
place where time passes is an instantaneous loop.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator

from .._dataflow import direct_edges, execution_order, triggered_sets
from .._diagnostics import Diagnostic, Severity
from .._graph import strongly_connected
from .._model import (
    ActionNode,
    BodyNode,
    CaseNode,
    ControlFlowNode,
    EndNode,
    FlowConnection,
    InstanceNode,
    ParallelNode,
    PrimitiveImpl,
    SourceNode,
    StartNode,
    TerminalNode,
    WaitNode,
)
from .._workspace import Part
from ._context import Context
from ._flow import Flow, action_instances, describe

CODES: dict[str, tuple[Severity, str]] = {
    "K001": ("error", "cycle of data triggering"),
    "K002": ("error", "instantaneous loop in the control flow"),
}


def check(ctx: Context) -> Iterator[Diagnostic]:
    for part in ctx.parts():
        yield from _data_cycles(ctx, part)
        yield from _instantaneous_loops(ctx, part)


# ---- data triggering -----------------------------------------------------------------


def _data_cycles(ctx: Context, part: Part) -> Iterator[Diagnostic]:
    view = part.dataflow
    nodes = ctx.nodes(part)
    edge_conn: dict[tuple[str, str], str] = {}
    for e in direct_edges(view):
        edge_conn.setdefault((e.source, e.sink), e.connection)
    for members in triggered_sets(view):
        if len(members) == 1 and not any(a == b for (a, b) in edge_conn if a in members):
            continue
        order = execution_order(view, members)
        if not order or not isinstance(order[0], list):
            continue
        view_order = {n.id: k for k, n in enumerate(view.nodes)}
        for found in order:
            assert isinstance(found, list)
            # Begin with the instance drawn first, so the report does not depend on ids.
            k0 = min(range(len(found)), key=lambda k: view_order.get(found[k], len(view_order)))
            cycle = found[k0:] + found[:k0]
            related: list[str] = []
            for k, inst in enumerate(cycle):
                nxt = cycle[(k + 1) % len(cycle)]
                related += [inst, edge_conn[(inst, nxt)]]
            names = [_inst_name(nodes.get(i), i) for i in [*cycle, cycle[0]]]
            yield ctx.diag(
                "K001",
                f"the direct connections {' → '.join(names)} form a cycle: no instance of "
                "it can run first. Break it with a variable (insert a variable into one "
                "of these connections)",
                view=view.id,
                element=cycle[0],
                related=related,
            )


def _inst_name(node: object, fallback: str) -> str:
    return node.name if isinstance(node, InstanceNode) else fallback


# ---- instantaneous loops -------------------------------------------------------------


class _Timing:
    """Which out-ports of a control-flow view can be taken in the tick the node was
    entered."""

    def __init__(self, ctx: Context, flow: Flow) -> None:
        self.ctx = ctx
        self.flow = flow
        self._instant_action: dict[str, bool] = {}
        self._through: dict[str, bool] = {}
        self._visiting: set[str] = set()

    def action_is_instantaneous(self, node: ActionNode) -> bool:
        got = self._instant_action.get(node.id)
        if got is None:
            got = self._compute_action(node)
            self._instant_action[node.id] = got
        return got

    def _compute_action(self, node: ActionNode) -> bool:
        part = self.flow.part
        insts = action_instances(self.ctx, part, node)
        if insts is None:
            return False
        for inst in insts:
            found = self.ctx.function(inst.function, part.document)
            if found is None:
                return False
            fn = found[0]
            if not (fn.generic or isinstance(fn.implementation, PrimitiveImpl)):
                return False
        return True

    def zero_time(self, node: ControlFlowNode, port: str) -> bool:
        """Can control leave `node` by `port` in the tick it entered `node`?"""
        if isinstance(node, StartNode | CaseNode):
            return True
        if isinstance(node, TerminalNode | EndNode | BodyNode | SourceNode):
            return False
        if isinstance(node, WaitNode):
            cond = next((c for c in node.conditions if c.id == port), None)
            return cond is not None and cond.source is None
        if isinstance(node, ParallelNode):
            return self.passes_through(node)
        assert isinstance(node, ActionNode)
        if self.action_is_instantaneous(node):
            return True
        ext = next((e for e in node.external if e.name == port), None)
        return ext is not None and ext.source is None

    def passes_through(self, par: ParallelNode) -> bool:
        """Can the block end in the tick it was entered?"""
        got = self._through.get(par.id)
        if got is not None:
            return got
        if par.id in self._visiting or not par.paths:
            return False
        self._visiting.add(par.id)
        ends = [
            self._path_ends_at_once(p.id) for p in par.paths if self.flow.paths.get(p.id) is par
        ]
        self._visiting.discard(par.id)
        got = bool(ends) and (all(ends) if par.join == "all" else any(ends))
        self._through[par.id] = got
        return got

    def _path_ends_at_once(self, scope: str) -> bool:
        nodes = self.flow.nodes
        todo = [n.id for n in nodes.values() if n.scope == scope and isinstance(n, StartNode)]
        seen = set(todo)
        while todo:
            cur = nodes[todo.pop()]
            if isinstance(cur, EndNode):
                return True
            for c in self.flow.outgoing(cur.id):
                if (
                    c.target in nodes
                    and c.target not in seen
                    and self.zero_time(cur, c.source.port)
                ):
                    seen.add(c.target)
                    todo.append(c.target)
        return False


def _instantaneous_loops(ctx: Context, part: Part) -> Iterator[Diagnostic]:
    flow = Flow.of(part)
    timing = _Timing(ctx, flow)
    succ: dict[str, list[FlowConnection]] = defaultdict(list)
    for c in part.controlflow.connections:
        src = flow.nodes.get(c.source.node)
        if src is None or c.target not in flow.nodes:
            continue
        if timing.zero_time(src, c.source.port):
            succ[src.id].append(c)
    order = [n.id for n in part.controlflow.nodes]
    for comp in strongly_connected(order, {k: [c.target for c in v] for k, v in succ.items()}):
        cycle = _a_cycle(comp, succ, order)
        if cycle is None:
            continue
        names = [describe(ctx, part, flow.nodes[n]) for n in [*cycle, cycle[0]]]
        yield ctx.diag(
            "K002",
            f"instantaneous loop: {' → '.join(names)} can go round without time passing, "
            "so the thread would never finish its tick. Make time pass on the loop: wait "
            "for an event source (e.g. a timer), or let a source drive the action",
            view=part.controlflow.id,
            element=cycle[0],
            related=cycle,
        )


def _a_cycle(
    comp: list[str], succ: dict[str, list[FlowConnection]], order: list[str]
) -> list[str] | None:
    """One cycle through the first node (in view order) of a component, or None when
    the component is a single node without a self-loop."""
    members = set(comp)
    first = comp[0]
    if len(comp) == 1 and not any(c.target == first for c in succ.get(first, [])):
        return None
    # Breadth-first from `first` back to `first` inside the component: a shortest loop.
    prev: dict[str, str] = {}
    frontier = [first]
    seen = {first}
    while frontier:
        nxt: list[str] = []
        for v in frontier:
            for c in succ.get(v, []):
                w = c.target
                if w == first:
                    path = [v]
                    while path[-1] != first:
                        path.append(prev[path[-1]])
                    return list(reversed(path))
                if w in members and w not in seen:
                    seen.add(w)
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return None
