"""Pass `lower`: errors and transitions: taking an out-port, unhandled and
raised errors, the end of a call.
"""

from __future__ import annotations

from ..ir.res import ResNode, ResPart
from ..ir.sch import Activity
from ..ir.seq import (
    ERROR,
    Assign,
    Attempt,
    Bin,
    CallStmt,
    Const,
    EventMark,
    Goto,
    If,
    Leave,
    LLocal,
    Local,
    LSlot,
    Request,
    Return,
    Slot,
    Stmt,
    Tick,
)
from ..ir.thr import Scope
from ._state import C, LowerState, port_ref


class Transitions(LowerState):
    """Taking transitions and raising errors."""

    # ---- errors and transitions ------------------------------------------------------

    def take(self, s: Scope, a: Activity, part: ResPart, n: ResNode, port: str) -> list[Stmt]:
        """Leave node n by out-port `port` (the statements carry that port's reference)."""
        return self.at(port_ref(n.ref, port), self._take(s, a, part, n, port))

    def _take(self, s: Scope, a: Activity, part: ResPart, n: ResNode, port: str) -> list[Stmt]:
        target = n.out.get(port)
        if target is not None:
            ev = self.event(part, n.id, port, n.ref)
            assert part.flow is not None
            tn = part.flow.nodes[target]
            if (
                tn.kind == "terminal"
                and tn.event == "error"
                and n.kind == "action"
                and len(n.instances) == 1
                and port != "error"
            ):
                # `terminal error` reached from an event of an action (Grasp.missed): the
                # error is that event, raised by that instance (the terminal is `via`)
                inst = self.res.parts[n.instances[0]]
                site = self.site(
                    port, inst.path, inst.ref, f"terminal {tn.id} reached from {n.id}.{port}"
                )
                return [
                    EventMark(ev),
                    Assign(LLocal("ev"), C(ev)),
                    *self.set_err(s.thread, C(site)),
                    Leave(C(ERROR)),
                ]
            return [EventMark(ev), Assign(LLocal("ev"), C(ev)), Goto(a.enter[target])]
        if port == "error" or n.roles.get(port) == "error":
            return self.unhandled(s, a, part)
        return [Leave(C(0))]  # unconnected: back to waiting (source activity) / idle

    def unhandled(self, s: Scope, a: Activity, part: ResPart) -> list[Stmt]:
        """An error no node handles: it ends the scope (docs/language.md §9.5), except in an
        event-driven loop of a device, where it goes to the device's user and the loop goes on."""
        if a.kind == "source" and part.kind == "device":
            user = self._device_user(part)
            if user is not None:
                return [Request("forward", (C(s.thread), C(user))), Leave(C(0))]
        return [Leave(C(ERROR))]

    def _device_user(self, part: ResPart) -> int | None:
        p = part
        while p.kind == "device" and p.parent:
            p = self.res.parts[p.parent]
        if p.path in self.thr.top:
            return self.thr.thread_of_part(p.path)
        return None

    def error_at(
        self, s: Scope, a: Activity, part: ResPart, n: ResNode, *, in_dispatch: bool = True
    ) -> list[Stmt]:
        """Node n ends with `error` (the thread's error slots hold it)."""
        stmts = self.at(
            n.ref,
            self.take(s, a, part, n, "error") if "error" in n.out else self.unhandled(s, a, part),
        )
        if in_dispatch:
            return stmts
        # outside the dispatch loop: set the pc, or return the result
        return self._outside(s, a, stmts)

    def raise_code(self, s: Scope, main: Activity) -> list[Stmt]:
        """mode 2: an asynchronous error (device fault, forwarded error, write conflict)
        at the deepest frame of the main activity; then the activity goes on."""
        part = self.part_of(s)
        assert part.flow is not None
        pc = Slot(self.a_pc[main.id])
        chain: list[Stmt] = [CallStmt(None, f"abort_S{s.id}", (Tick(),)), Return(C(ERROR))]
        for node, rpc in reversed(list(main.resume.items())):
            n = part.flow.nodes[node]
            kind = main.resume_kind[node]
            if kind == "call":
                callee = self.sch.callee[(s.id, node)]
                done = self.call_done(s, main, part, n, in_dispatch=False)
                stmts: list[Stmt] = [
                    CallStmt("r", f"react_S{callee}", (Tick(), C(2))),
                    If(Bin("ne", Local("r"), C(0), "INTEGER"), done, [Return(C(0))]),
                ]
            else:
                stmts = [
                    *self.abort_node(s, main, n),
                    *self.error_at(s, main, part, n, in_dispatch=False),
                ]
            chain = [If(Bin("eq", pc, C(rpc), "INTEGER"), self.at(n.ref, stmts), chain)]
        return chain

    def call_done(
        self, s: Scope, a: Activity, part: ResPart, n: ResNode, *, in_dispatch: bool = True
    ) -> list[Stmt]:
        """An inlined callee (or a chain) ended with result `r`: copy its discrete
        outputs, leave by its event (docs/language.md §9.3)."""
        comp = self.res.parts[n.instances[0]]
        t = s.thread
        err_site = self.site("store", f"{comp.path}", comp.ref)
        copy: list[Stmt] = []
        for cp in comp.copy_out:
            v = self.read(cp.src, t)
            for d in cp.dst:
                copy += self.write(d, t, v, err_site)
        self.at(comp.ref, copy)  # the copies of the instance's ports
        cases: list[Stmt] = []
        error_case = self.error_at(s, a, part, n, in_dispatch=in_dispatch)
        per_event: list[Stmt] = []
        for i, e in enumerate(comp.events):
            if e == "error":
                continue
            go = self.take(s, a, part, n, e)
            if not in_dispatch:
                go = self._outside(s, a, go)
            per_event = [If(Bin("eq", Local("r"), C(i + 1), "INTEGER"), go, per_event)]
        if copy:
            cases.append(
                Attempt(copy, "e", [*self.set_err(t, Local("e")), Assign(LLocal("r"), C(ERROR))])
            )
        cases.append(If(Bin("eq", Local("r"), C(ERROR), "INTEGER"), error_case, per_event))
        return self.at(n.ref, cases)

    def _outside(self, s: Scope, a: Activity, stmts: list[Stmt]) -> list[Stmt]:
        out: list[Stmt] = []
        for st in stmts:
            if isinstance(st, Goto):
                out.append(Assign(LSlot(self.a_pc[a.id]), C(st.pc), ref=st.ref))
            elif isinstance(st, Leave):
                out.append(Assign(LSlot(self.a_pc[a.id]), C(0), ref=st.ref))
                if not (isinstance(st.code, Const) and st.code.value == 0):
                    out.append(CallStmt(None, f"abort_S{s.id}", (Tick(),), ref=st.ref))
                    out.append(Return(st.code, ref=st.ref))
            else:
                out.append(st)
        return out
