"""Pass `lower`: per scope instance `react_S<n>(k, mode)`, `arm_S<n>(k)` and
`abort_S<n>(k)`; starting sources and aborting nodes.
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
    Expr,
    Function,
    If,
    LLocal,
    Local,
    LSlot,
    Request,
    Return,
    Select,
    Slot,
    Stmt,
    Tick,
    Un,
    stamp_expr,
)
from ..ir.thr import Scope
from ._state import BOOL, CTL, C, LowerState


class Scopes(LowerState):
    """The functions of a scope instance."""

    # ---- scopes ----------------------------------------------------------------------

    def gen_scope(self, sid: int) -> None:
        s = self.thr.scopes[sid]
        ss = self.sch.scopes[sid]
        part = self.part_of(s)
        assert part.flow is not None
        flow = part.flow
        t = s.thread
        acts = [self.sch.activities[a] for a in ss.activities]
        main = acts[0]
        nw = self.t_nw[t]
        # arm: timers and activities
        arm: list[Stmt] = []
        for tid in ss.timers:
            n = flow.nodes[tid]
            arm += self.at(
                n.ref,
                [
                    Assign(LSlot(self.due[(sid, tid)]), self._first_due(n)),
                    Assign(LSlot(self.fired[(sid, tid)]), Const(False, BOOL)),
                    If(
                        Bin("lt", Slot(self.due[(sid, tid)]), Slot(nw), "INTEGER"),
                        [Assign(LSlot(nw), Slot(self.due[(sid, tid)]))],
                    ),
                ],
            )
        for iid in ss.interrupts:
            n = flow.nodes[iid]
            assert n.interrupt is not None
            cond = self.cond(part, n.interrupt, t, s, n, None)
            arm += self.at(
                n.ref,
                [
                    Attempt(
                        [Assign(LSlot(self.prev[(sid, iid)]), cond)],
                        "e",
                        [Assign(LSlot(self.prev[(sid, iid)]), Const(False, BOOL))],
                    ),
                    Assign(LSlot(self.fired[(sid, iid)]), Const(False, BOOL)),
                ],
            )
        for a in acts:
            pc = a.enter[a.entry] if (a.kind == "main" and a.entry is not None) else 0
            arm.append(Assign(LSlot(self.a_pc[a.id]), C(pc)))
        pdecl = self.part_decl.get(part.path) if s.scope is None else None
        if pdecl is not None and s.caller is not None:
            arm.append(Assign(LSlot(pdecl.result), C(0)))
        self.functions[f"arm_S{sid}"] = Function(
            f"arm_S{sid}",
            ["k"],
            self.take_locals({"e": CTL, "c": BOOL, "ev": CTL}),
            arm,
            f"arm {s.name}",
            s.ref,
            t,
        )
        # abort: everything running in the scope
        abort: list[Stmt] = []
        for a in acts:
            pcs = Slot(self.a_pc[a.id])
            for node, rpc in a.resume.items():
                stmts = self.at(flow.nodes[node].ref, self.abort_node(s, a, flow.nodes[node]))
                if stmts:
                    abort.append(If(Bin("eq", pcs, C(rpc), "INTEGER"), stmts))
            abort.append(Assign(LSlot(self.a_pc[a.id]), C(0)))
        self.functions[f"abort_S{sid}"] = Function(
            f"abort_S{sid}", ["k"], self.take_locals({}), abort, f"abort {s.name}", s.ref, t
        )
        # react
        body: list[Stmt] = []
        pd = self.part_decl.get(part.path) if s.scope is None else None
        if pd is not None and any(
            tt.kind == "path" and tt.part == part.path for tt in self.thr.threads
        ):
            # a terminal reached in one of the part's paths ends it (docs/language.md §8)
            err = self.t_err[t]
            handle: list[Stmt] = [
                Assign(LLocal("r"), Slot(pd.result)),
                Assign(LSlot(pd.result), C(0)),
                CallStmt(None, f"abort_S{sid}", (Tick(),)),
            ]
            if "error" in part.events:
                eidx = part.events.index("error") + 1
                handle.append(
                    If(
                        Bin("eq", Local("r"), C(eidx), "INTEGER"),
                        [
                            Assign(LSlot(err[0]), Slot(pd.err[0])),
                            Assign(LSlot(err[1]), Slot(pd.err[1])),
                            Assign(LSlot(err[2]), Slot(pd.err[2])),
                            Assign(LLocal("r"), C(ERROR)),
                        ],
                    )
                )
            handle.append(Return(Local("r")))
            body.append(If(Bin("ne", Slot(pd.result), C(0), "INTEGER"), handle))
        # raise mode: the deepest frame of the main activity
        body.append(If(Bin("eq", Local("mode"), C(2), "INTEGER"), self.raise_code(s, main)))
        fire: list[Stmt] = []
        for tid in ss.timers:
            n = flow.nodes[tid]
            due, fired = self.due[(sid, tid)], self.fired[(sid, tid)]
            driven = next((a for a in acts if a.source == tid), None)
            on_fire: list[Stmt] = [
                Assign(LSlot(due), Bin("add", Slot(due), C(n.period), "INTEGER")),
                Assign(LSlot(fired), Const(True, BOOL)),
            ]
            if driven is not None and driven.entry is not None:
                on_fire.append(self.start_source(s, driven, part, tid))
            fire += self.at(
                n.ref,
                [
                    If(
                        Bin("ge", Tick(), Slot(due), "INTEGER"),
                        on_fire,
                        [Assign(LSlot(fired), Const(False, BOOL))],
                    )
                ],
            )
        for iid in ss.interrupts:
            n = flow.nodes[iid]
            assert n.interrupt is not None
            prev, fired = self.prev[(sid, iid)], self.fired[(sid, iid)]
            driven = next((a for a in acts if a.source == iid), None)
            on_fire = (
                [self.start_source(s, driven, part, iid)]
                if driven is not None and driven.entry
                else []
            )
            trigger: list[Stmt] = [
                Attempt(
                    [Assign(LLocal("c"), self.cond(part, n.interrupt, t, s, n, None))],
                    "e",
                    [Assign(LLocal("c"), Const(False, BOOL))],
                ),
                Assign(
                    LSlot(fired),
                    Bin("and", Local("c"), Un("not", Slot(prev), "BOOLEAN"), "BOOLEAN"),
                ),
                Assign(LSlot(prev), Local("c")),
            ]
            if on_fire:
                trigger.append(If(Slot(fired), on_fire))
            fire += self.at(n.ref, trigger)
        if fire:
            body.append(If(Bin("eq", Local("mode"), C(0), "INTEGER"), fire))
        for a in [*acts[1:], acts[0]]:  # source activities first, then the main one
            disp = self.dispatch(s, a, part)
            stmts: list[Stmt] = [
                disp,
                If(
                    Bin("ne", Local("r"), C(0), "INTEGER"),
                    [CallStmt(None, f"abort_S{sid}", (Tick(),)), Return(Local("r"))],
                ),
            ]
            if a.kind == "source":
                body.append(If(Bin("eq", Local("mode"), C(0), "INTEGER"), stmts))
            else:
                body += stmts
        # next wake-up: timers and polling states
        for tid in ss.timers:
            due = self.due[(sid, tid)]
            body += self.at(
                flow.nodes[tid].ref,
                [If(Bin("lt", Slot(due), Slot(nw), "INTEGER"), [Assign(LSlot(nw), Slot(due))])],
            )
        poll_conds: list[Expr] = []
        for a in acts:
            for node in a.polls:
                at_node = Bin("eq", Slot(self.a_pc[a.id]), C(a.resume[node]), "INTEGER")
                poll_conds.append(stamp_expr(at_node, flow.nodes[node].ref))
        if ss.interrupts:
            poll_conds = [Const(True, BOOL)]
        if poll_conds:
            cond = poll_conds[0]
            for c in poll_conds[1:]:
                cond = Bin("or", cond, c, "BOOLEAN")
            k1 = Bin("add", Tick(), C(1), "INTEGER")
            body.append(If(cond, [If(Bin("lt", k1, Slot(nw), "INTEGER"), [Assign(LSlot(nw), k1)])]))
        body.append(Return(C(0)))
        self.functions[f"react_S{sid}"] = Function(
            f"react_S{sid}",
            ["k", "mode"],
            self.take_locals({"r": CTL, "e": CTL, "ev": CTL, "c": BOOL}),
            body,
            f"scope {s.name} [{s.scope or 'top'}] of {part.decl}",
            s.ref,
            t,
        )

    def _first_due(self, n: ResNode) -> Expr:
        """The first tick > k of the grid phase + i·period."""
        # phase if k < phase else phase + ((k - phase) DIV period + 1) * period
        k_minus = Bin("sub", Tick(), C(n.phase), "INTEGER")
        steps = Bin("add", Bin("idiv", k_minus, C(n.period), "INTEGER"), C(1), "INTEGER")
        later = Bin("add", C(n.phase), Bin("mul", steps, C(n.period), "INTEGER"), "INTEGER")
        return Select(Bin("lt", Tick(), C(n.phase), "INTEGER"), C(n.phase), later)

    def start_source(self, s: Scope, a: Activity, part: ResPart, source: str) -> Stmt:
        """A source fired: start its activity, or raise an overrun if it still runs."""
        assert a.entry is not None
        assert part.flow is not None
        pc = Slot(self.a_pc[a.id])
        entry = part.flow.nodes[a.entry]
        site = self.site("overrun", f"{part.path}:{a.entry}", entry.ref)
        over: list[Stmt] = self.at(entry.ref, self.set_err(s.thread, C(site)))
        # the running action ends with error: at its current state
        for node, rpc in a.resume.items():
            n = part.flow.nodes[node]
            stmts = [*self.abort_node(s, a, n), *self.error_at(s, a, part, n, in_dispatch=False)]
            over.append(If(Bin("eq", pc, C(rpc), "INTEGER"), self.at(n.ref, stmts)))
        return If(
            Bin("ne", pc, C(0), "INTEGER"),
            over,
            [Assign(LSlot(self.a_pc[a.id]), C(a.enter[a.entry]))],
        )

    def set_err(self, thread: int, site: Expr) -> list[Stmt]:
        err = self.t_err[thread]
        return [
            Assign(LSlot(err[0]), site),
            Assign(LSlot(err[1]), Tick()),
            Assign(LSlot(err[2]), Local("ev")),
        ]

    def abort_node(self, s: Scope, a: Activity, n: ResNode) -> list[Stmt]:
        """Stop a durative node that is running (an external event, an overrun, the end
        of its scope)."""
        kind = a.resume_kind.get(n.id)
        part = self.part_of(s)
        if kind == "call":
            callee = self.sch.callee[(s.id, n.id)]
            return [CallStmt(None, f"abort_S{callee}", (Tick(),))]
        if kind == "chain":
            comp = self.res.parts[n.instances[0]]
            head = self.thr.entries[comp.path].chain[0]
            return [Request("abort", (C(head),))]
        if kind == "block":
            b = self.block_of[(s.id, n.id)]
            return [Request("abort", (C(p),)) for p in b.paths]
        if kind == "body":
            dev = self._device_thread(part)
            nxt = self.thr.threads[dev].next_link if dev is not None else None
            return [Request("abort", (C(nxt),))] if nxt is not None else []
        return []

    def _device_thread(self, part: ResPart) -> int | None:
        for t in self.thr.threads:
            if t.kind == "device" and t.part == part.path:
                return t.id
        return None
