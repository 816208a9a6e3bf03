"""Pass `lower`, 1. accesses: which thread reads and writes which leaf of the
resolved program (`collect`, filling `LowerState.access`).
"""

from __future__ import annotations

from blocks import expr as ex

from ..ir.res import Loc, ResPart, Src
from ._state import HAL, LowerState, _Access


class Accesses(LowerState):
    """Records every read and write of a datum leaf, by thread."""

    # ---- 1. accesses -----------------------------------------------------------------

    def _acc(self, loc: Src | None, thread: int, write: bool) -> None:
        if not isinstance(loc, Loc):
            return
        a = self.access.setdefault(loc, _Access())
        (a.writers if write else a.readers).add(thread)

    def _expr_reads(self, part: ResPart, typed: ex.TypedExpr | None, thread: int) -> None:
        if typed is None:
            return
        for name in ex.free_names(typed.expr):
            b = part.names.get(name)
            if b is not None:
                for s in b.srcs:
                    self._acc(s, thread, False)

    def collect(self) -> None:
        for s in self.thr.scopes:
            part = self.part_of(s)
            assert part.flow is not None
            t = s.thread
            for n in part.flow.scope_nodes(s.scope):
                if n.kind == "action":
                    for p in n.instances:
                        c = self.res.parts[p]
                        if c.impl == "composite":
                            for cp in c.copy_in:
                                self._acc(cp.src, t, False)
                                for d in cp.dst:
                                    self._acc(d, t, True)
                            for cp in c.copy_out:
                                self._acc(cp.src, t, False)
                                for d in cp.dst:
                                    self._acc(d, t, True)
                        else:
                            for io in c.ports.values():
                                for src in io.srcs:
                                    self._acc(src, t, False)
                                for dsts in io.dsts:
                                    for d in dsts:
                                        self._acc(d, t, True)
                                    if io.bidirectional and dsts:
                                        self._acc(dsts[0], t, False)
                    for e in n.external:
                        self._expr_reads(part, e.condition, t)
                elif n.kind == "case":
                    for _b, c, _t in n.branches:
                        self._expr_reads(part, c, t)
                elif n.kind == "wait":
                    for _i, c, _s, _t in n.conditions:
                        self._expr_reads(part, c, t)
                elif n.kind == "source":
                    self._expr_reads(part, n.interrupt, t)
        for d in self.res.datums:
            if d.hal is not None:
                for i in range(len(d.leaves)):
                    self._acc(Loc(d.id, i), HAL, d.hal.direction == "out")
