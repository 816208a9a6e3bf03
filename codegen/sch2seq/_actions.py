"""Pass `lower`: actions (primitive and expression-evaluator instances,
data-triggered sets) and conditions.
"""

from __future__ import annotations

from blocks import expr as ex

from .._common import CodegenError, Scalar
from ..ir.res import ResNode, ResPart
from ..ir.sch import Activity
from ..ir.seq import (
    Assign,
    Attempt,
    Bin,
    Comment,
    Expr,
    If,
    Leave,
    LLocal,
    Local,
    LValue,
    Prim,
    Stmt,
)
from ..ir.thr import Scope
from ._expressions import _Compiler
from ._state import C, LowerState, data_local, port_ref


class Actions(LowerState):
    """Instantaneous actions and conditions."""

    # ---- actions ---------------------------------------------------------------------

    def _action(self, s: Scope, a: Activity, part: ResPart, n: ResNode) -> list[Stmt]:
        """An instantaneous action: one primitive or expression-evaluator instance, or a
        data-triggered set of them, in topological order (docs/language.md §7.5)."""
        t = s.thread
        body: list[Stmt] = []
        insts = [self.res.parts[p] for p in n.instances]
        single = len(insts) == 1
        body += self.sensor_guards(insts)
        if not single:
            body.append(Assign(LLocal(self.control_local("q")), C(0)))
        for idx, c in enumerate(insts):
            ev_local = "q" if single else f"q{idx}"
            body += self.at(
                c.ref, [Comment(f"{c.path}: {c.decl}"), *self._instance(c, t, ev_local)]
            )
            if not single:
                # the set's event: the first member ending with another event than its first
                for ei, e in enumerate(c.events):
                    if ei == 0 or e == "error":
                        continue
                    port = f"{c.name}.{e}"
                    code = list(n.out).index(port) if port in n.out else -1
                    body.append(
                        If(
                            Bin(
                                "and",
                                Bin("eq", Local("q"), C(0), "INTEGER"),
                                Bin("eq", Local(ev_local), C(ei), "INTEGER"),
                                "BOOLEAN",
                            ),
                            [Assign(LLocal("q"), C(code + 1))],
                        )
                    )
        # leave by the event
        after: list[Stmt] = []
        if single:
            c = insts[0]
            chain: list[Stmt] = [Leave(C(0))]
            for ei in reversed(range(len(c.events))):
                e = c.events[ei]
                if e == "error":
                    continue
                chain = [
                    If(Bin("eq", Local("q"), C(ei), "INTEGER"), self.take(s, a, part, n, e), chain)
                ]
            after = chain
        else:
            ports = list(n.out)
            chain = self.take(s, a, part, n, "done")
            for i, p in reversed(list(enumerate(ports))):
                if "." in p:
                    chain = [
                        If(
                            Bin("eq", Local("q"), C(i + 1), "INTEGER"),
                            self.take(s, a, part, n, p),
                            chain,
                        )
                    ]
            after = chain
        handler = [*self.set_err(t, Local("e")), *self.error_at(s, a, part, n)]
        return [Attempt(body, "e", handler), *after]

    def _instance(self, c: ResPart, t: int, ev_local: str) -> list[Stmt]:
        out: list[Stmt] = []
        name = c.name
        store_site = self.site("range", c.path, c.ref, "value out of the subrange")
        if c.impl == "generic":
            for pname, io in c.ports.items():
                if io.direction == "input":
                    for i, src in enumerate(io.srcs):
                        out.append(
                            Assign(
                                LLocal(self.local(data_local(name, pname, i), io.scalars[i])),
                                self.read(src, t, io.scalars[i]),
                            )
                        )
            env = {
                pname: [Local(data_local(name, pname, i)) for i in range(len(io.srcs))]
                for pname, io in c.ports.items()
                if io.direction == "input"
            }
            results: list[tuple[LValue, Expr, Scalar]] = []
            for pname, typed in c.formulas.items():
                io = c.ports[pname]
                vals = _Compiler(self, c, t, env=env, types=c.input_types).leaves(typed)
                for i, v in enumerate(vals):
                    local = self.local(data_local(name, pname, i), io.scalars[i])
                    results.append((LLocal(local), v, io.scalars[i]))
            for lv, v, sc in results:
                out.append(
                    Assign(lv, v, sc if sc.checked else None, store_site if sc.checked else -1)
                )
            for pname, io in c.ports.items():
                if io.direction != "output":
                    continue
                for i, dsts in enumerate(io.dsts):
                    for d in dsts:
                        out += self.write(d, t, Local(data_local(name, pname, i)), store_site)
            out.append(Assign(LLocal(self.control_local(ev_local)), C(0)))
            return out
        # a primitive: its body lives with the back end, under its symbol
        inputs: dict[str, list[Expr]] = {}
        outputs: dict[str, list[str]] = {}
        scalars: dict[str, list[Scalar]] = {}
        for pname, io in c.ports.items():
            scalars[pname] = io.scalars
            if io.direction == "input":
                inputs[pname] = [self.read(s, t, io.scalars[i]) for i, s in enumerate(io.srcs)]
            else:
                outputs[pname] = [
                    self.local(data_local(name, pname, i), sc) for i, sc in enumerate(io.scalars)
                ]
                if io.bidirectional:
                    inputs[pname] = [
                        self.read(ds[0] if ds else None, t, io.scalars[i])
                        if ds
                        else self.read(None, t, io.scalars[i])
                        for i, ds in enumerate(io.dsts)
                    ]
        site = self.site("primitive", c.path, c.ref)
        sites = {
            code: self.site(code, c.path, c.ref)
            for code in ("div_by_zero", "domain", "overflow", "range")
        }
        out.append(
            Prim(
                c.symbol,
                c.path,
                c.length,
                c.attrs,
                inputs,
                outputs,
                scalars,
                self.control_local(ev_local),  # after the port locals
                c.events,
                site,
                sites,
                params=self._param_slots(c),
            )
        )
        for pname, io in c.ports.items():
            if io.direction != "output":
                continue
            for i, dsts in enumerate(io.dsts):
                for d in dsts:
                    out += self.write(d, t, Local(outputs[pname][i]), store_site)
        return out

    # ---- conditions ------------------------------------------------------------------

    def _param_slots(self, c: ResPart) -> dict[str, int]:
        """Tunable lowering: the primitive's attributes that are tunable parameters →
        their "param" slots (one per parameter, its compiled value at start)."""
        out: dict[str, int] = {}
        for name, param in c.params.items():
            if param not in self.res.tunable:
                continue
            got = self.param_slots.get(param)
            if got is None:
                value, sc = c.attrs[name]
                assert sc is not None
                got = self.slot(f"param {param}", sc, value, "param", ref=c.ref)
                self.param_slots[param] = got
            out[name] = got
        return out

    def cond(
        self,
        part: ResPart,
        typed: ex.TypedExpr,
        thread: int,
        s: Scope,
        n: ResNode,
        port: str | None,
    ) -> Expr:
        """The condition of node n (of its out-port `port`: a branch, a wait condition, an
        external event; None: an interrupt's trigger). Its error sites and expressions
        carry that node's reference."""
        ref = port_ref(n.ref, port) if port else n.ref
        vals = _Compiler(self, part, thread, ref=ref, element=f"{part.path}:{n.id}").leaves(typed)
        if len(vals) != 1:
            raise CodegenError("a condition must be one BOOLEAN", ref)
        return vals[0]
