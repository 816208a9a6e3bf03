"""Pass `resolve`: control flow: the scope of an instance's expressions and its
control-flow view resolved to nodes (`ResFlow`).
"""

from __future__ import annotations

from typing import Any

from blocks import AttrInfo, DataTriggering, SourceRef, out_ports
from blocks import Part as DefPart
from blocks import expr as ex
from blocks import types as ty
from blocks.model import (
    ActionNode,
    BodyNode,
    CaseNode,
    EndNode,
    InterruptTrigger,
    ParallelNode,
    SourceNode,
    StartNode,
    TerminalNode,
    TimerTrigger,
    WaitNode,
)

from .._common import CodegenError
from ..ir.res import External, ResFlow, ResNode, ResPart
from ._state import ResolveState


class Flows(ResolveState):
    """Resolving control-flow views."""

    def _lookup(self, me: ResPart, env: dict[str, AttrInfo], dp: DefPart) -> Any:
        base = self.ctx.scope(dp)

        def lookup(name: str) -> ex.Symbol | None:
            # Variables, devices and ports shadow attributes (as in the checker's scope).
            if name in me.names:
                sym = base(name)
                kind = sym.kind if sym is not None and sym.kind != "attribute" else "variable"
                return ex.Symbol(kind=kind, type=me.names[name].type)
            a = env.get(name)
            if a is not None and a.type is not None:
                return ex.Symbol(kind="attribute", type=a.type, value=a.value)
            return None

        return lookup

    def _flow(
        self,
        me: ResPart,
        dp: DefPart,
        env: dict[str, AttrInfo],
        view: str,
        children: dict[str, ResPart],
    ) -> ResFlow:
        doc = dp.document
        lookup = self._lookup(me, env, dp)
        conns = {(c.source.node, c.source.port): c.target for c in dp.controlflow.connections}
        nodes: dict[str, ResNode] = {}
        starts: dict[str | None, str] = {}
        path_names: dict[str, str] = {}
        path_block: dict[str, str] = {}

        def cond(text: str, where: SourceRef) -> ex.TypedExpr:
            try:
                return ex.typecheck_expected(text, lookup, ty.BOOLEAN)
            except ex.ExprError as exc:
                raise CodegenError(f"condition {text!r}: {exc.message}", where) from None

        def ticks(text: str, where: SourceRef, what: str) -> int:
            value = self.ctx.fold_constant(text, ty.REAL, env.get)
            if value is None:
                raise CodegenError(f"timer {what} {text!r} is not a constant", where)
            k = round(float(value) / self.tick)
            if abs(k * self.tick - float(value)) > 1e-9 * max(abs(float(value)), self.tick):
                raise CodegenError(
                    f"timer {what} {text!r} = {value:g} s is not a whole multiple of the tick "
                    f"({self.tick:g} s)",
                    where,
                )
            return k

        triggering: DataTriggering | None = None
        for n in dp.controlflow.nodes:
            r = SourceRef(document=doc.name, view=view, element=n.id)
            ports = out_ports(self.ctx, dp, n)
            if ports is None:
                raise CodegenError("the out-ports of this node cannot be known", r)
            rn = ResNode(
                id=n.id,
                kind=n.kind,
                scope=n.scope,
                ref=r,
                out={p.name: conns.get((n.id, p.name)) for p in ports},
                roles={p.name: p.role for p in ports},
            )
            if isinstance(n, StartNode):
                starts[n.scope] = n.id
            elif isinstance(n, ActionNode):
                if triggering is None:
                    triggering = DataTriggering(dp.dataflow)
                order = triggering.order(frozenset(n.instances))
                if order and isinstance(order[0], list):
                    raise CodegenError("cycle of data triggering", r)
                rn.instances = [children[i].path for i in order]  # type: ignore[index]
                for e in n.external:
                    c = cond(e.condition, r) if e.condition is not None else None
                    rn.external.append(External(e.name, c, e.source, e.condition or ""))
            elif isinstance(n, CaseNode):
                rn.branches = [(b.id, cond(b.condition, r), b.condition) for b in n.branches]
            elif isinstance(n, WaitNode):
                rn.conditions = [
                    (
                        c.id,
                        cond(c.condition, r) if c.condition is not None else None,
                        c.source,
                        c.condition or "",
                    )
                    for c in n.conditions
                ]
            elif isinstance(n, ParallelNode):
                rn.join = n.join
                for p in n.paths:
                    rn.paths.append((p.id, p.name or p.id))
                    path_names[p.id] = p.name or p.id
                    path_block[p.id] = n.id
            elif isinstance(n, SourceNode):
                if isinstance(n.trigger, TimerTrigger):
                    rn.period = ticks(n.trigger.period, r, "period")
                    rn.phase = ticks(n.trigger.phase, r, "phase")
                    if rn.period <= 0 or rn.phase < 0:
                        raise CodegenError("timer period must be positive, phase not negative", r)
                    rn.trigger_text = f"timer({n.trigger.period}, {n.trigger.phase})"
                else:
                    assert isinstance(n.trigger, InterruptTrigger)
                    rn.interrupt = cond(n.trigger.condition, r)
                    rn.trigger_text = f"interrupt({n.trigger.condition})"
            elif isinstance(n, TerminalNode):
                rn.event = n.event
            elif isinstance(n, EndNode | BodyNode):
                pass
            nodes[n.id] = rn
        scopes: list[str | None] = [None, *path_names]
        for s in scopes:
            if s not in starts:
                raise CodegenError(
                    f"scope {s or 'of the view'} has no start",
                    SourceRef(document=doc.name, view=view, element=s),
                )
        return ResFlow(view, nodes, starts, scopes, path_names, path_block)
