"""Pass `lower`: the dispatch of an activity: entering and resuming each node
(waits, calls, chains).
"""

from __future__ import annotations

from .._common import CodegenError
from ..ir.res import ResNode, ResPart
from ..ir.sch import Activity
from ..ir.seq import (
    ENDED,
    ERROR,
    Assign,
    Attempt,
    Bin,
    CallStmt,
    Comment,
    Dispatch,
    If,
    Leave,
    LLocal,
    Local,
    LSlot,
    Request,
    Slot,
    Stay,
    Stmt,
    Tick,
)
from ..ir.thr import Scope
from ._state import C, LowerState


class Dispatching(LowerState):
    """Entering and resuming the nodes of an activity."""

    # ---- the dispatch of an activity -------------------------------------------------

    def dispatch(self, s: Scope, a: Activity, part: ResPart) -> Dispatch:
        assert part.flow is not None
        cases: list[tuple[int, str, list[Stmt]]] = []
        for st in a.states:
            n = part.flow.nodes[st.node]
            if st.mode == "enter":
                body = self.enter(s, a, part, n)
            else:
                body = self.resume(s, a, part, n)
            cases.append((st.pc, st.label, self.at(n.ref, body)))
        return Dispatch(self.a_pc[a.id], cases, "r")

    def enter(self, s: Scope, a: Activity, part: ResPart, n: ResNode) -> list[Stmt]:
        t = s.thread
        kind = n.kind
        if kind == "end":
            return [Leave(C(ENDED))]
        if kind == "terminal":
            if n.event == "error":
                site = self.site("terminal", f"{part.path}:{n.id}", n.ref, "terminal error")
                return [*self.set_err(t, C(site)), Leave(C(ERROR))]
            if n.event not in part.events:
                raise CodegenError(f"terminal {n.event!r} is not an event of {part.path}", n.ref)
            return [Leave(C(part.events.index(n.event) + 1))]
        if kind == "case":
            chosen: list[Stmt] = self.take(s, a, part, n, "else")
            for bid, cond, _text in reversed(n.branches):
                test = self.cond(part, cond, t, s, n, bid)
                chosen = [If(test, self.take(s, a, part, n, bid), chosen)]
            return self._guarded(s, a, part, n, chosen)
        if kind == "wait":
            return self._wait(s, a, part, n, entering=True)
        if kind == "parallel":
            b = self.block_of[(s.id, n.id)]
            return [Request("fork", (C(b.id),)), Stay(a.resume[n.id])]
        if kind == "body":
            dev = self._device_thread(part)
            nxt = self.thr.threads[dev].next_link if dev is not None else None
            if nxt is None:
                return [
                    Comment("nothing uses this device: the body ends at once"),
                    *self.take(s, a, part, n, "out"),
                ]
            return [Request("start", (C(nxt),)), Stay(a.resume[n.id])]
        if kind == "action":
            rk = a.resume_kind.get(n.id)
            if rk == "call":
                return self._enter_call(s, a, part, n)
            if rk == "chain":
                return self._enter_chain(s, a, part, n)
            return self._action(s, a, part, n)
        if kind == "start":
            return self.take(s, a, part, n, "out")
        raise CodegenError(f"cannot run a {kind} node here", n.ref)

    def _guarded(
        self, s: Scope, a: Activity, part: ResPart, n: ResNode, stmts: list[Stmt]
    ) -> list[Stmt]:
        """Run statements that evaluate conditions: a run-time error in them ends the
        node with error."""
        err_handler = [*self.set_err(s.thread, Local("e")), *self.error_at(s, a, part, n)]
        return [Attempt(stmts, "e", err_handler)]

    def _wait(
        self, s: Scope, a: Activity, part: ResPart, n: ResNode, *, entering: bool
    ) -> list[Stmt]:
        t = s.thread
        chosen: list[Stmt] = [Stay(a.resume[n.id])]
        for cid, cond, src, _text in reversed(n.conditions):
            if cond is not None:
                test = self.cond(part, cond, t, s, n, cid)
            else:
                if entering:
                    continue  # an event is never seen on entry (docs/codegen.md)
                assert src is not None
                test = Slot(self.fired[(s.id, src)])
            chosen = [If(test, self.take(s, a, part, n, cid), chosen)]
        return self._guarded(s, a, part, n, chosen)

    def resume(self, s: Scope, a: Activity, part: ResPart, n: ResNode) -> list[Stmt]:
        kind = a.resume_kind[n.id]
        if kind == "wait":
            return self._wait(s, a, part, n, entering=False)
        if kind == "block":
            b = self.block_of[(s.id, n.id)]
            err = self.t_err[s.thread]
            on_error: list[Stmt] = [
                Assign(LSlot(err[0]), Slot(b.err[0])),
                Assign(LSlot(err[1]), Slot(b.err[1])),
                Assign(LSlot(err[2]), Slot(b.err[2])),
                *self.error_at(s, a, part, n),
            ]
            return [
                If(
                    Bin("eq", Slot(b.status), C(1), "INTEGER"),
                    self.take(s, a, part, n, "done"),
                    [
                        If(
                            Bin("eq", Slot(b.status), C(2), "INTEGER"),
                            on_error,
                            [Stay(a.resume[n.id])],
                        )
                    ],
                )
            ]
        if kind == "body":
            dev = self._device_thread(part)
            nxt = self.thr.threads[dev].next_link if dev is not None else None
            assert nxt is not None
            return [
                If(
                    Bin("ge", Slot(self.t_status[nxt]), C(2), "INTEGER"),
                    self.take(s, a, part, n, "out"),
                    [Stay(a.resume[n.id])],
                )
            ]
        # call / chain: external events first (they abort the action), then its reaction
        stmts: list[Stmt] = []
        externals: list[Stmt] = []
        for e in reversed(n.external):
            if e.condition is not None:
                test = self.cond(part, e.condition, s.thread, s, n, e.name)
            else:
                assert e.source is not None
                test = Slot(self.fired[(s.id, e.source)])
            externals = [
                If(test, [*self.abort_node(s, a, n), *self.take(s, a, part, n, e.name)], externals)
            ]
        if externals:
            stmts += self._guarded(s, a, part, n, externals)
        if kind == "call":
            callee = self.sch.callee[(s.id, n.id)]
            stmts.append(CallStmt("r", f"react_S{callee}", (Tick(), C(0))))
            stmts.append(
                If(
                    Bin("ne", Local("r"), C(0), "INTEGER"),
                    self.call_done(s, a, part, n),
                    [Stay(a.resume[n.id])],
                )
            )
            return stmts
        comp = self.res.parts[n.instances[0]]
        head = self.thr.entries[comp.path].chain[0]
        pd = self.part_decl[comp.path]
        err = self.t_err[s.thread]
        got: list[Stmt] = [
            Assign(LLocal("r"), Slot(pd.result)),
            If(
                Bin("eq", Local("r"), C(0), "INTEGER"),
                [Assign(LLocal("r"), C(ERROR))],
            ),
            If(
                Bin("eq", Local("r"), C(ERROR), "INTEGER"),
                [
                    Assign(LSlot(err[0]), Slot(pd.err[0])),
                    Assign(LSlot(err[1]), Slot(pd.err[1])),
                    Assign(LSlot(err[2]), Slot(pd.err[2])),
                ],
            ),
            *self.call_done(s, a, part, n),
        ]
        stmts.append(
            If(Bin("ge", Slot(self.t_status[head]), C(2), "INTEGER"), got, [Stay(a.resume[n.id])])
        )
        return stmts

    def _copy_in(
        self, s: Scope, a: Activity, part: ResPart, n: ResNode, comp: ResPart
    ) -> list[Stmt]:
        t = s.thread
        site = self.site("store", comp.path, comp.ref)
        copy: list[Stmt] = []
        for cp in comp.copy_in:
            v = self.read(cp.src, t, self.res.datums[cp.dst[0].datum].leaves[cp.dst[0].leaf][1])
            for d in cp.dst:
                copy += self.write(d, t, v, site)
        self.at(comp.ref, copy)  # the copies of the instance's ports
        if not copy:
            return []
        return self._guarded(s, a, part, n, copy)

    def _enter_call(self, s: Scope, a: Activity, part: ResPart, n: ResNode) -> list[Stmt]:
        comp = self.res.parts[n.instances[0]]
        callee = self.sch.callee[(s.id, n.id)]
        return [
            Comment(f"call {comp.path} ({comp.decl}), inlined in this thread"),
            *self._copy_in(s, a, part, n, comp),
            CallStmt(None, f"arm_S{callee}", (Tick(),)),
            CallStmt("r", f"react_S{callee}", (Tick(), C(1))),
            If(
                Bin("ne", Local("r"), C(0), "INTEGER"),
                self.call_done(s, a, part, n),
                [Stay(a.resume[n.id])],
            ),
        ]

    def _enter_chain(self, s: Scope, a: Activity, part: ResPart, n: ResNode) -> list[Stmt]:
        comp = self.res.parts[n.instances[0]]
        head = self.thr.entries[comp.path].chain[0]
        pd = self.part_decl[comp.path]
        return [
            Comment(f"enter {comp.path}: start its devices (docs/language.md §8.2)"),
            *self._copy_in(s, a, part, n, comp),
            Assign(LSlot(pd.result), C(0)),
            Request("start", (C(head),)),
            Stay(a.resume[n.id]),
        ]
