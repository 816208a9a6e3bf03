"""Pass `lower`: the thread declarations, the HAL bindings and each thread's
`react_T<n>(k)` and `start_T<n>(k)`.
"""

from __future__ import annotations

from machine import STATUS_NAMES  # the device fault codes of the simulation target's HAL

from .._common import NEVER
from ..ir.res import Loc, ResPart
from ..ir.seq import (
    Assign,
    Bin,
    CallStmt,
    Function,
    HalBinding,
    If,
    Local,
    LSlot,
    Raise,
    Request,
    Slot,
    Stmt,
    ThreadDecl,
    Tick,
)
from ..ir.thr import Thread
from ._state import CTL, HAL, INT, C, LowerState, _Access

# the sensors whose target reports a status (docs/runtime.md, "The HAL of the simulation
# target"): an action reading them is guarded by it
STATUS_SENSORS = frozenset({"std.PositionSensor"})


class Threads(LowerState):
    """The threads and the target's HAL."""

    def thread_decl(self, t: Thread) -> ThreadDecl:
        td = ThreadDecl(
            id=t.id,
            path=t.path,
            kind=t.kind,
            ref=t.ref,
            rate=t.rate,
            react=f"react_T{t.id}",
            start=f"start_T{t.id}",
            status=self.t_status[t.id],
            wake=self.t_wake[t.id],
            nextwake=self.t_nw[t.id],
            err=self.t_err[t.id],
            mail=self.t_mail[t.id],
            starter=t.starter[0] if t.starter is not None else -1,
            descendants=self.thr.descendants(t.id),
        )
        if t.kind == "path":
            assert t.starter is not None
            td.block = self.block_of[(t.starter[1], t.starter[2])].id
            pd = self.part_decl.get(t.part)
            td.part = pd.id if pd is not None else -1
        if t.kind == "device" and t.user:
            td.user = self.thr.thread_of_part(t.user) if t.user in self.thr.top else -1
        if t.kind == "flow":
            td.flow_part = self.part_decl[t.part].id
        td.pcs = [self.a_pc[a] for sid in t.scopes for a in self.sch.scopes[sid].activities]
        return td

    # ---- HAL -------------------------------------------------------------------------

    def alloc_hal_status(self) -> None:
        """A status slot per std.PositionSensor field: the runtime writes the status it
        polls there, the actions reading the field check it (`sensor_guards`)."""
        for d in self.res.datums:
            if d.hal is not None and d.hal.symbol in STATUS_SENSORS:
                self.hal_status[d.id] = self.slot(f"{d.path}.status", INT, 0, "status")

    def sensor_guards(self, insts: list[ResPart]) -> list[Stmt]:
        """No command from a faulted value (docs/language.md §9.5): before an action
        computes anything, each sensor field it reads whose polled status is a fault
        fails the action with that status's error. The sites are those of the device's
        HAL binding; they are filled in by `resolve_sensor_guards` once `gen_hal` has
        allocated them (so the error table keeps its order)."""
        seen: list[int] = []
        for c in insts:
            for io in c.ports.values():
                locs = list(io.srcs) if io.direction == "input" else []
                if io.bidirectional:
                    locs += [ds[0] for ds in io.dsts if ds]
                for src in locs:
                    guarded = isinstance(src, Loc) and src.datum in self.hal_status
                    if guarded and src.datum not in seen:  # type: ignore[union-attr]
                        seen.append(src.datum)  # type: ignore[union-attr]
        out: list[Stmt] = []
        for did in seen:
            st = self.hal_status[did]
            dev = self.res.datums[did].owner
            other = Raise(-1)
            self.guard_raises.append((other, "device_fault", dev))
            chain: list[Stmt] = [other]
            for code in sorted(STATUS_NAMES, reverse=True):
                r = Raise(-1)
                self.guard_raises.append((r, STATUS_NAMES[code], dev))
                chain = [If(Bin("eq", Slot(st), C(code), "INTEGER"), [r], chain)]
            out.append(If(Bin("ne", Slot(st), C(0), "INTEGER"), chain))
        return out

    def resolve_sensor_guards(self) -> None:
        for r, code, dev in self.guard_raises:
            r.site = self.error_ids[(code, dev)]

    def gen_hal(self) -> list[HalBinding]:
        out: list[HalBinding] = []
        for d in self.res.datums:
            if d.hal is None:
                continue
            dev = d.owner
            part = self.res.parts[dev]
            user = self._user_thread(part)
            users: set[int] = set()
            for dd in self.res.datums:
                if dd.hal is not None and dd.owner == dev:
                    for j in range(len(dd.leaves)):
                        aa = self.access.get(Loc(dd.id, j), _Access())
                        users |= (aa.readers | aa.writers) - {HAL}
            for i in range(len(d.leaves)):
                loc = Loc(d.id, i)
                site = self.site("device_fault", dev, part.ref, f"fault of {dev}")
                sites = {st: self.site(name, dev, part.ref) for st, name in STATUS_NAMES.items()}
                out.append(
                    HalBinding(
                        d.hal.symbol,
                        d.hal.channel,
                        d.hal.field,
                        self.committed[loc],
                        dev,
                        site,
                        user,
                        sorted(users),
                        sites,
                        self.hal_status.get(d.id, -1),
                    )
                )
        return out

    def _user_thread(self, dev: ResPart) -> int:
        """The thread whose control flow a fault of a primitive device is raised in: the
        innermost non-device part using it, transitively."""
        p = self.res.parts[dev.parent] if dev.parent else self.res.root
        while p.kind == "device" and p.parent:
            p = self.res.parts[p.parent]
        return self.thr.thread_of_part(p.path)

    # ---- threads ---------------------------------------------------------------------

    def gen_thread(self, t: Thread) -> None:
        root = t.root
        err = self.t_err[t.id]
        mail = self.t_mail[t.id]
        body: list[Stmt] = [
            Assign(LSlot(self.t_nw[t.id]), C(NEVER)),
            If(
                Bin("ge", Slot(mail[0]), C(0), "INTEGER"),
                [
                    Assign(LSlot(err[0]), Slot(mail[0])),
                    Assign(LSlot(err[1]), Slot(mail[1])),
                    Assign(LSlot(err[2]), Slot(mail[2])),
                    Assign(LSlot(mail[0]), C(-1)),
                    CallStmt("r", f"react_S{root}", (Tick(), C(2))),
                ],
                [CallStmt("r", f"react_S{root}", (Tick(), C(0)))],
            ),
            If(
                Bin("ne", Local("r"), C(0), "INTEGER"),
                [Request("end", (C(t.id), Local("r"))), Assign(LSlot(self.t_wake[t.id]), C(NEVER))],
                [Assign(LSlot(self.t_wake[t.id]), Slot(self.t_nw[t.id]))],
            ),
        ]
        self.functions[f"react_T{t.id}"] = Function(
            f"react_T{t.id}",
            ["k"],
            self.take_locals({"r": CTL}),
            body,
            f"thread {t.path}",
            t.ref,
            t.id,
        )
        sbody: list[Stmt] = [
            Assign(LSlot(self.t_nw[t.id]), C(NEVER)),
            CallStmt(None, f"arm_S{root}", (Tick(),)),
        ]
        main = self.sch.activities[self.sch.scopes[root].activities[0]]
        if main.entry is not None:
            sbody.append(Assign(LSlot(self.t_wake[t.id]), Bin("add", Tick(), C(1), "INTEGER")))
        else:
            sbody.append(Assign(LSlot(self.t_wake[t.id]), Slot(self.t_nw[t.id])))
        self.functions[f"start_T{t.id}"] = Function(
            f"start_T{t.id}",
            ["k"],
            self.take_locals({}),
            sbody,
            f"start thread {t.path} (at the commit of tick k)",
            t.ref,
            t.id,
        )
