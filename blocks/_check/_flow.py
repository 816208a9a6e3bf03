"""Control-flow structure (F): scopes and starts, out-ports and their connections,
terminals and bodies, event sources, reachability, out-ports that lead nowhere, and the
conditions of cases, waits, interrupts and external events (docs/language.md §8,
§9.5).

The out-ports of a node (docs/language.md §8, and our rule for data-triggered sets) are
defined once, in blocks/_rules.py; `out_ports` here resolves an action's instances for it.

The helpers here (`out_ports`, `Flow`, `describe`) are shared by the causality and
conflict checkers.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field

from .. import _expr as ex
from .. import _rules as rules
from .. import _types as ty
from .._diagnostics import Diagnostic, Severity
from .._model import (
    ActionNode,
    BodyNode,
    CaseNode,
    ControlFlowNode,
    EndNode,
    FlowConnection,
    FunctionDecl,
    InstanceNode,
    InterruptTrigger,
    ParallelNode,
    SourceNode,
    StartNode,
    TerminalNode,
    TimerTrigger,
    WaitNode,
)
from .._rules import OutPort
from .._workspace import Part
from ._context import Context

CODES: dict[str, tuple[Severity, str]] = {
    "F001": ("error", "scope without a start"),
    "F002": ("error", "more than one start in a scope"),
    "F003": ("error", "connection from an out-port the node does not have"),
    "F004": ("error", "out-port with more than one connection"),
    "F005": ("error", "connection into a start"),
    "F006": ("error", "connection into an event source"),
    "F007": ("error", "connection across scopes"),
    "F008": ("error", "terminal with an event the part does not have"),
    "F009": ("error", "terminal in a device type"),
    "F010": ("error", "end at the top of a program or function"),
    "F011": ("error", "body outside a device type"),
    "F012": ("error", "device type without a body"),
    "F013": ("error", "more than one body"),
    "F014": ("error", "event source that drives nothing"),
    "F015": ("error", "event source connected to something other than an action"),
    "F016": ("warning", "unreachable node"),
    "F017": ("error", "out-port that leads nowhere"),
    "F018": ("error", "parallel block without paths"),
    "F019": ("error", "wait without conditions"),
    "F020": ("error", "syntax error in a condition"),
    "F021": ("error", "condition is not a valid BOOLEAN expression"),
    "F022": ("error", "condition names an unknown event source"),
    "F023": ("error", "condition needs either an expression or an event source"),
    "F024": ("error", "external event named like another out-port"),
}

# ---- shared helpers ------------------------------------------------------------------


def action_instances(ctx: Context, part: Part, node: ActionNode) -> list[InstanceNode] | None:
    """The instances an action holds, or None when one of them is not a function
    instance of the part's data-flow view (the view-consistency checker reports it)."""
    nodes = ctx.nodes(part)
    out: list[InstanceNode] = []
    for i in node.instances:
        n = nodes.get(i)
        if not isinstance(n, InstanceNode):
            return None
        out.append(n)
    return out or None


def out_ports(ctx: Context, part: Part, node: ControlFlowNode) -> list[OutPort] | None:
    """The out-ports of a node in order (the rule is blocks/_rules.py `out_ports`), or None
    when they cannot be known (an action whose instance or function does not resolve:
    other checkers report why)."""
    if not isinstance(node, ActionNode):
        return rules.out_ports(node)
    key = (part.dataflow.id, id(node))  # asked by several rules: built once per action
    if key in ctx.action_ports:
        return ctx.action_ports[key]
    got = _action_ports(ctx, part, node)
    ctx.action_ports[key] = got
    return got


def _action_ports(ctx: Context, part: Part, node: ActionNode) -> list[OutPort] | None:
    insts = action_instances(ctx, part, node)
    if insts is None:
        return None
    members: list[rules.Member] = []
    for inst in insts:
        iface = ctx.interface(part, inst)
        if iface is None:
            return None
        members.append(rules.Member(inst.id, inst.name, iface.events))
    return rules.out_ports(node, members)


@dataclass
class Flow:
    """One control-flow view, indexed: nodes by id, scopes (None = the view, else a
    parallel path id) with their parallel node, and connections by source."""

    part: Part
    nodes: dict[str, ControlFlowNode]
    paths: dict[str, ParallelNode]  # path id -> the parallel node holding it
    by_source: dict[tuple[str, str], list[FlowConnection]] = field(default_factory=dict)
    by_node: dict[str, list[FlowConnection]] = field(default_factory=dict)

    @classmethod
    def of(cls, part: Part) -> Flow:
        cf = part.controlflow
        nodes = {n.id: n for n in cf.nodes}
        paths: dict[str, ParallelNode] = {}
        for n in cf.nodes:
            if isinstance(n, ParallelNode):
                for p in n.paths:
                    paths.setdefault(p.id, n)
        by_source: dict[tuple[str, str], list[FlowConnection]] = defaultdict(list)
        by_node: dict[str, list[FlowConnection]] = defaultdict(list)
        for c in cf.connections:
            by_source[(c.source.node, c.source.port)].append(c)
            by_node[c.source.node].append(c)
        return cls(part, nodes, paths, dict(by_source), dict(by_node))

    @property
    def view(self) -> str:
        return self.part.controlflow.id

    def scopes(self) -> list[str | None]:
        return [None, *self.paths]

    def known_scope(self, node: ControlFlowNode) -> bool:
        return node.scope is None or node.scope in self.paths

    def outgoing(self, node: str) -> list[FlowConnection]:
        return self.by_node.get(node, [])

    def source_driven(self) -> set[str]:
        """Actions run by an event source (targets of a source's `event`)."""
        out: set[str] = set()
        for n in self.nodes.values():
            if isinstance(n, SourceNode):
                for c in self.by_source.get((n.id, "event"), []):
                    out.add(c.target)
        return out


def describe(ctx: Context, part: Part, node: ControlFlowNode) -> str:
    """A node as a control engineer reads it: actions by their instance names."""
    if isinstance(node, ActionNode):
        nodes = ctx.nodes(part)
        names = [getattr(nodes.get(i), "name", None) or i for i in node.instances]
        return f"'{' + '.join(names)}'" if names else f"action {node.id}"
    if isinstance(node, SourceNode):
        t = node.trigger
        if isinstance(t, TimerTrigger):
            return f"timer({t.period}, {t.phase})"
        return f"interrupt({t.condition})"
    if isinstance(node, TerminalNode):
        return f"terminal '{node.event}'"
    return _by_position(ctx, part, node, depth=0)


def _by_position(ctx: Context, part: Part, node: ControlFlowNode, depth: int) -> str:
    """A node without a name of its own (a wait, case, parallel, start, ...) by where it
    is: after the node that leads into it ("the wait after 'Grasp'"), never by its id."""
    if isinstance(node, StartNode):
        return "the start" if node.scope is None else "the start of a parallel path"
    cf = part.controlflow
    pred = next((c for c in cf.connections if c.target == node.id), None)
    if pred is not None and depth < 3:
        src = next((n for n in cf.nodes if n.id == pred.source.node), None)
        if src is not None:
            before = (
                _by_position(ctx, part, src, depth + 1)
                if not isinstance(src, ActionNode | SourceNode | TerminalNode)
                else describe(ctx, part, src)
            )
            return f"the {node.kind} after {before}"
    return f"an unconnected {node.kind}"


def condition_text(condition: str | None, source: str | None) -> str:
    """A wait's condition or a case's branch by what it tests (`source`: the event
    source already described)."""
    return f"'{condition}'" if condition else f"on the event of {source}"


def describe_scope(flow: Flow, scope: str | None) -> str:
    if scope is None:
        return "the view"
    par = flow.paths.get(scope)
    if par is None:
        return f"path {scope}"
    name = next((p.name for p in par.paths if p.id == scope), None)
    return f"path '{name}' of a parallel block" if name else "a path of a parallel block"


def part_events(part: Part) -> list[str] | None:
    """The events a terminal of this part may name; None for a device type (no
    terminals: use `end`)."""
    if part.kind == "program":
        return ["done", "error"]
    if isinstance(part.decl, FunctionDecl):
        return [*part.decl.events, *([] if "error" in part.decl.events else ["error"])]
    return None


def check_condition(
    ctx: Context, part: Part, text: str
) -> tuple[str, str, tuple[int, int] | None] | None:
    """A condition expression must parse and type-check as BOOLEAN in the part's scope
    (NOW() allowed). Returns (code, message, span) when it does not."""
    try:
        parsed = ex.parse_expr(text)
    except ex.ExprSyntaxError as exc:
        return "F020", exc.message, exc.span
    try:
        ex.typecheck_expected(parsed, ctx.scope(part), ty.BOOLEAN)
    except ex.ExprError as exc:
        return "F021", exc.message, exc.span
    return None


# ---- the checks ----------------------------------------------------------------------


def check(ctx: Context) -> Iterator[Diagnostic]:
    for part in ctx.parts():
        flow = Flow.of(part)
        yield from _scopes(ctx, flow)
        yield from _connections(ctx, flow)
        yield from _terminals_and_bodies(ctx, flow)
        yield from _sources(ctx, flow)
        yield from _reachability(ctx, flow)
        yield from _leads_nowhere(ctx, flow)
        yield from _conditions(ctx, flow)


def _scopes(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    view = flow.view
    starts: dict[str | None, list[StartNode]] = defaultdict(list)
    for n in flow.nodes.values():
        if not flow.known_scope(n):
            continue  # reported by the view-consistency rules (V014)
        if isinstance(n, StartNode):
            starts[n.scope].append(n)
        if isinstance(n, ParallelNode) and not n.paths:
            yield ctx.diag(
                "F018",
                f"{describe(ctx, flow.part, n)} has no paths: add a path (with its own start) "
                "or remove the block",
                view=view,
                element=n.id,
            )
        if isinstance(n, WaitNode) and not n.conditions:
            yield ctx.diag(
                "F019",
                f"{describe(ctx, flow.part, n)} has no conditions and would wait forever: "
                "add a condition",
                view=view,
                element=n.id,
            )
    for scope in flow.scopes():
        found = starts.get(scope, [])
        where = describe_scope(flow, scope)
        if not found:
            par = flow.paths.get(scope) if scope is not None else None
            yield ctx.diag(
                "F001",
                f"{where} has no start: add one start node",
                view=view,
                element=scope,
                related=[par.id] if par is not None else [],
            )
        for extra in found[1:]:
            yield ctx.diag(
                "F002",
                f"{where} has more than one start: keep exactly one",
                view=view,
                element=extra.id,
                related=[found[0].id],
            )


def _connections(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    view, part = flow.view, flow.part
    for c in part.controlflow.connections:
        src = flow.nodes.get(c.source.node)
        dst = flow.nodes.get(c.target)
        if src is None or dst is None:
            continue  # reported by the view-consistency rules (V012, V013)
        ports = out_ports(ctx, part, src)
        if ports is not None and c.source.port not in {p.name for p in ports}:
            names = ", ".join(f"'{p.name}'" for p in ports) or "none"
            what = "event" if isinstance(src, ActionNode) else "out-port"
            yield ctx.diag(
                "F003",
                f"{describe(ctx, part, src)} has no {what} '{c.source.port}' (its out-ports: "
                f"{names})",
                view=view,
                element=c.id,
                port=c.source.port,
                related=[src.id],
            )
        if isinstance(dst, StartNode):
            yield ctx.diag(
                "F005",
                "a connection leads into a start: a start is entered when its scope begins, "
                "connect to the node after it instead",
                view=view,
                element=c.id,
                related=[dst.id],
            )
        elif isinstance(dst, SourceNode):
            yield ctx.diag(
                "F006",
                f"a connection leads into the event source {describe(ctx, part, dst)}: a "
                "source is armed whenever its scope is active and needs no incoming "
                "connection",
                view=view,
                element=c.id,
                related=[dst.id],
            )
        if flow.known_scope(src) and flow.known_scope(dst) and src.scope != dst.scope:
            here, there = describe_scope(flow, src.scope), describe_scope(flow, dst.scope)
            yield ctx.diag(
                "F007",
                f"the connection from {describe(ctx, part, src)} ({here}) to "
                f"{describe(ctx, part, dst)} ({there}) crosses a "
                "scope: the nodes of a path connect only within the path; leave a path "
                "through an end and continue from the parallel block's 'done'",
                view=view,
                element=c.id,
                related=[src.id, dst.id],
            )
    for (node, port), conns in flow.by_source.items():
        if len(conns) > 1 and node in flow.nodes:
            yield ctx.diag(
                "F004",
                f"'{port}' of {describe(ctx, part, flow.nodes[node])} has {len(conns)} "
                "connections: an out-port leads to exactly one next node (use a parallel "
                "block to do several things at once)",
                view=view,
                element=node,
                port=port,
                related=[c.id for c in conns],
            )


def _terminals_and_bodies(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    view, part = flow.view, flow.part
    events = part_events(part)
    bodies: list[BodyNode] = []
    for n in flow.nodes.values():
        if isinstance(n, TerminalNode):
            if events is None:
                yield ctx.diag(
                    "F009",
                    f"a device type's control flow has no terminals (terminal '{n.event}'): "
                    "end it with an end node",
                    view=view,
                    element=n.id,
                )
            elif n.event not in events:
                allowed = ", ".join(f"'{e}'" for e in events)
                yield ctx.diag(
                    "F008",
                    f"terminal '{n.event}' is not an event of {part.name} (use one of {allowed})",
                    view=view,
                    element=n.id,
                )
        elif isinstance(n, EndNode) and n.scope is None and part.kind != "device_type":
            allowed = ", ".join(f"'{e}'" for e in events or [])
            yield ctx.diag(
                "F010",
                f"an end at the top of {part.name} ends nothing: end the "
                f"{'program' if part.kind == 'program' else 'function'} with a terminal "
                f"({allowed})",
                view=view,
                element=n.id,
            )
        elif isinstance(n, BodyNode):
            if part.kind != "device_type":
                yield ctx.diag(
                    "F011",
                    f"a body node belongs only in a device type's control flow, not in "
                    f"{part.name}: remove it",
                    view=view,
                    element=n.id,
                )
            else:
                bodies.append(n)
    if part.kind == "device_type":
        if not bodies:
            yield ctx.diag(
                "F012",
                f"device type {part.name} has no body node: add one where the control "
                "flow of whoever uses the device runs",
                view=view,
            )
        for extra in bodies[1:]:
            yield ctx.diag(
                "F013",
                f"device type {part.name} has more than one body node: keep exactly one",
                view=view,
                element=extra.id,
                related=[bodies[0].id],
            )


def _referenced_sources(flow: Flow) -> dict[str, list[str]]:
    """source id named by a wait condition or an external event -> the nodes naming it."""
    refs: dict[str, list[str]] = defaultdict(list)
    for n in flow.nodes.values():
        if isinstance(n, WaitNode):
            for cond in n.conditions:
                if cond.source is not None:
                    refs[cond.source].append(n.id)
        elif isinstance(n, ActionNode):
            for e in n.external:
                if e.source is not None:
                    refs[e.source].append(n.id)
    return refs


def _sources(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    view, part = flow.view, flow.part
    refs = _referenced_sources(flow)
    for n in flow.nodes.values():
        if not isinstance(n, SourceNode):
            continue
        conns = flow.by_source.get((n.id, "event"), [])
        if not conns and n.id not in refs:
            yield ctx.diag(
                "F014",
                f"the event source {describe(ctx, part, n)} drives nothing: connect its "
                "'event' to the action it runs (or name it in a wait or an external event)",
                view=view,
                element=n.id,
            )
        for c in conns:
            dst = flow.nodes.get(c.target)
            if dst is not None and not isinstance(dst, ActionNode):
                yield ctx.diag(
                    "F015",
                    f"the event source {describe(ctx, part, n)} is connected to "
                    f"{describe(ctx, part, dst)}: a source runs exactly one action",
                    view=view,
                    element=n.id,
                    related=[c.id, dst.id],
                )


def reachable(flow: Flow) -> set[str]:
    """Nodes reached from the start of the view: entering a parallel block reaches its
    paths' starts; every event source of an active scope is armed, so counts as reached
    (and with it the action it drives)."""
    by_scope: dict[str | None, list[ControlFlowNode]] = defaultdict(list)
    for n in flow.nodes.values():
        by_scope[n.scope].append(n)
    seen: set[str] = set()
    todo: list[str] = []

    def activate(scope: str | None) -> None:
        for n in by_scope.get(scope, []):
            if isinstance(n, StartNode | SourceNode) and n.id not in seen:
                seen.add(n.id)
                todo.append(n.id)

    activate(None)
    while todo:
        cur = flow.nodes[todo.pop()]
        if isinstance(cur, ParallelNode):
            for p in cur.paths:
                if flow.paths.get(p.id) is cur:
                    activate(p.id)
        for c in flow.outgoing(cur.id):
            if c.target in flow.nodes and c.target not in seen:
                seen.add(c.target)
                todo.append(c.target)
    return seen


def _reachability(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    seen = reachable(flow)
    has_start = {n.scope for n in flow.nodes.values() if isinstance(n, StartNode)}
    for n in flow.nodes.values():
        if n.id in seen or not flow.known_scope(n) or n.scope not in has_start:
            continue
        par = flow.paths.get(n.scope) if n.scope is not None else None
        if par is not None and par.id not in seen:
            continue  # the whole block is unreachable: reported once, on the block
        yield ctx.diag(
            "F016",
            f"{describe(ctx, flow.part, n)} can never run: no path from the start of "
            f"{describe_scope(flow, n.scope)} leads to it",
            view=flow.view,
            element=n.id,
        )


def _leads_nowhere(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    """Every out-port control can leave by must lead somewhere, except `error` (it
    propagates, docs/language.md §9.5), the events of a source-driven action (an unconnected one
    goes back to waiting for the source's next event) and the start of a scope that holds an
    event source (the scope may be driven by its sources alone)."""
    view, part = flow.view, flow.part
    driven = flow.source_driven()
    with_sources = {n.scope for n in flow.nodes.values() if isinstance(n, SourceNode)}
    for n in flow.nodes.values():
        if isinstance(n, SourceNode):
            continue  # F014
        if isinstance(n, ActionNode) and n.id in driven:
            continue
        if isinstance(n, StartNode) and n.scope in with_sources:
            continue  # a scope driven by its sources alone (the Servo's loop path)
        ports = out_ports(ctx, part, n) or []
        for p in ports:
            if p.role == "error" or (n.id, p.name) in flow.by_source:
                continue
            if isinstance(n, ActionNode):
                what = "external event" if p.role == "external" else "event"
                msg = (
                    f"{what} '{p.name}' of {describe(ctx, part, n)} leads nowhere: connect "
                    "it, e.g. to a terminal"
                )
            elif isinstance(n, CaseNode):
                branch = next((b for b in n.branches if b.id == p.name), None)
                label = (
                    "the else branch"
                    if p.role == "else"
                    else f"branch {condition_text(branch.condition if branch else None, None)}"
                )
                msg = f"{label} of {describe(ctx, part, n)} leads nowhere: connect it"
            elif isinstance(n, WaitNode):
                cond = next((c for c in n.conditions if c.id == p.name), None)
                src = flow.nodes.get(cond.source) if cond and cond.source else None
                src_text = describe(ctx, part, src) if src is not None else None
                text = condition_text(cond.condition, src_text) if cond else "a condition"
                msg = f"condition {text} of {describe(ctx, part, n)} leads nowhere: connect it"
            elif isinstance(n, ParallelNode):
                msg = (
                    f"'done' of {describe(ctx, part, n)} leads nowhere: connect it to what "
                    "follows"
                )
            elif isinstance(n, BodyNode):
                msg = (
                    "the body's 'out' leads nowhere: connect it to what the device does "
                    "after its user's control flow ended (e.g. an end)"
                )
            else:
                msg = (
                    f"the start of {describe_scope(flow, n.scope)} leads nowhere: connect "
                    "it to the first node"
                )
            yield ctx.diag("F017", msg, view=view, element=n.id, port=p.name)


def _conditions(ctx: Context, flow: Flow) -> Iterator[Diagnostic]:
    view, part = flow.view, flow.part
    sources = {n.id for n in flow.nodes.values() if isinstance(n, SourceNode)}

    def expr(text: str, element: str, port: str | None, what: str) -> Iterator[Diagnostic]:
        bad = check_condition(ctx, part, text)
        if bad is not None:
            code, detail, span = bad
            yield ctx.diag(
                code, f"{what}: {detail}", view=view, element=element, port=port, span=span
            )

    def source_or_condition(
        condition: str | None, source: str | None, element: str, port: str, what: str
    ) -> Iterator[Diagnostic]:
        if (condition is None) == (source is None):
            yield ctx.diag(
                "F023",
                f"{what} must have either a boolean condition or an event source, "
                f"{'not both' if condition is not None else 'it has neither'}",
                view=view,
                element=element,
                port=port,
            )
        if source is not None and source not in sources:
            yield ctx.diag(
                "F022",
                f"{what} names {source}, which is not an event source of this view",
                view=view,
                element=element,
                port=port,
            )
        if condition is not None:
            yield from expr(condition, element, port, what)

    for n in flow.nodes.values():
        if isinstance(n, CaseNode):
            for b in n.branches:
                yield from expr(
                    b.condition,
                    n.id,
                    b.id,
                    f"a branch of {describe(ctx, part, n)}",
                )
        elif isinstance(n, WaitNode):
            for cond in n.conditions:
                yield from source_or_condition(
                    cond.condition,
                    cond.source,
                    n.id,
                    cond.id,
                    f"a condition of {describe(ctx, part, n)}",
                )
        elif isinstance(n, SourceNode) and isinstance(n.trigger, InterruptTrigger):
            yield from expr(n.trigger.condition, n.id, None, "the interrupt condition")
        elif isinstance(n, ActionNode):
            internal = [p.name for p in (out_ports(ctx, part, n) or []) if p.role != "external"]
            seen: set[str] = set()
            for e in n.external:
                what = f"external event '{e.name}' of {describe(ctx, part, n)}"
                if e.name in internal or e.name in seen:
                    yield ctx.diag(
                        "F024",
                        f"{what} has the name of another out-port of the action: rename it",
                        view=view,
                        element=n.id,
                        port=e.name,
                    )
                seen.add(e.name)
                yield from source_or_condition(e.condition, e.source, n.id, e.name, what)
