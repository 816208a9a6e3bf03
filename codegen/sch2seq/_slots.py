"""Pass `lower`, 2-3. slots: the data slots (committed, shadows and the commit
log; reading and writing a leaf) and the control slots and tables (threads, activities,
timers, interrupts, blocks, parts).
"""

from __future__ import annotations

from blocks import types as ty

from .._common import NEVER, Scalar, machine_value
from ..ir.res import Const as RConst
from ..ir.res import Loc, ResPart, Src
from ..ir.seq import Assign, BlockDecl, CommitEntry, Const, Expr, Log, LSlot, PartDecl, Slot, Stmt
from ._state import BOOL, HAL, INT, LowerState, _lang_type


class Slots(LowerState):
    """Allocates the slots and reads and writes data leaves through them."""

    # ---- 2. data slots ---------------------------------------------------------------

    def alloc_data(self) -> None:
        for d in self.res.datums:
            for i, (_p, sc) in enumerate(d.leaves):
                loc = Loc(d.id, i)
                self.committed[loc] = self.slot(d.leaf_name(i), sc, d.init[i], "data", ref=d.ref)
        for d in self.res.datums:
            for i, (_p, sc) in enumerate(d.leaves):
                loc = Loc(d.id, i)
                a = self.access.get(loc)
                if a is None:
                    continue
                threads = (a.readers | a.writers) - {HAL}
                writers = a.writers - {HAL}
                if not writers or (len(threads) < 2 and len(writers) < 2):
                    continue
                shadows: list[tuple[int, int]] = []
                for t in sorted(writers):
                    sl = self.slot(
                        f"{d.leaf_name(i)}@T{t}",
                        sc,
                        d.init[i],
                        "shadow",
                        ref=d.ref,
                        thread=t,
                        committed=self.committed[loc],
                    )
                    shadows.append((t, sl))
                for t, sl in shadows:
                    entry = CommitEntry(
                        len(self.commit),
                        t,
                        sl,
                        self.committed[loc],
                        [o for tt, o in shadows if tt != t],
                    )
                    self.commit.append(entry)
                    self.shadow[(loc, t)] = (sl, entry.id)

    def read(self, src: Src | None, thread: int, scalar: Scalar | None = None) -> Expr:
        if src is None:
            assert scalar is not None
            return Const(machine_value(scalar, ty.default_value(_lang_type(scalar))), scalar)
        if isinstance(src, RConst):
            return Const(src.value, src.scalar)
        sh = self.shadow.get((src, thread))
        if sh is not None:
            return Slot(sh[0])
        return Slot(self.committed[src])

    def read_slot(self, src: Src, thread: int) -> int:
        """A slot to read `src` from (constants get a read-only slot, for tables)."""
        if isinstance(src, RConst):
            key = (src.value, src.scalar.kind)
            got = self.const_slots.get(key)
            if got is None:
                got = self.slot(f"const {src.value!r}", src.scalar, src.value, "const")
                self.const_slots[key] = got
            return got
        sh = self.shadow.get((src, thread))
        return sh[0] if sh is not None else self.committed[src]

    def write(self, loc: Loc, thread: int, value: Expr, site: int) -> list[Stmt]:
        sc = self.res.datums[loc.datum].leaves[loc.leaf][1]
        check = sc if sc.checked else None
        sh = self.shadow.get((loc, thread))
        if sh is not None:
            return [Assign(LSlot(sh[0]), value, check, site if check else -1), Log(sh[1])]
        return [Assign(LSlot(self.committed[loc]), value, check, site if check else -1)]

    # ---- 3. control slots and tables -------------------------------------------------

    def alloc_control(self) -> None:
        thr = self.thr
        self.t_status = {}
        self.t_wake = {}
        self.t_nw = {}
        self.t_err = {}
        self.t_mail = {}
        for t in thr.threads:
            self.t_status[t.id] = self.slot(
                f"T{t.id}.status", INT, 1 if t.id == thr.root_thread else 0, "status", thread=t.id
            )
            self.t_wake[t.id] = self.slot(
                f"T{t.id}.wake", INT, 0 if t.id == thr.root_thread else NEVER, "wake", thread=t.id
            )
            self.t_nw[t.id] = self.slot(f"T{t.id}.nextwake", INT, NEVER, "nextwake", thread=t.id)
            self.t_err[t.id] = tuple(  # type: ignore[assignment]
                self.slot(f"T{t.id}.err.{w}", INT, -1, "error", thread=t.id)
                for w in ("site", "tick", "via")
            )
            self.t_mail[t.id] = tuple(  # type: ignore[assignment]
                self.slot(f"T{t.id}.mail.{w}", INT, -1, "mail", thread=t.id)
                for w in ("site", "tick", "via")
            )
        self.a_pc = {}
        for a in self.sch.activities:
            s = thr.scopes[a.scope]
            what = "main" if a.kind == "main" else a.source
            self.a_pc[a.id] = self.slot(
                f"{s.name}[{s.scope or 'top'}].{what}.pc", INT, 0, "pc", thread=s.thread
            )
            self.states[self.a_pc[a.id]] = {0: "idle", **{st.pc: st.label for st in a.states}}
        self.due = {}
        self.fired = {}
        self.prev = {}
        for ss in self.sch.scopes:
            s = thr.scopes[ss.scope]
            for tid in ss.timers:
                self.due[(s.id, tid)] = self.slot(
                    f"{s.name}.{tid}.due", INT, NEVER, "due", thread=s.thread
                )
                self.fired[(s.id, tid)] = self.slot(
                    f"{s.name}.{tid}.fired", BOOL, False, "fired", thread=s.thread
                )
            for iid in ss.interrupts:
                self.prev[(s.id, iid)] = self.slot(
                    f"{s.name}.{iid}.prev", BOOL, False, "prev", thread=s.thread
                )
                self.fired[(s.id, iid)] = self.slot(
                    f"{s.name}.{iid}.fired", BOOL, False, "fired", thread=s.thread
                )
        # blocks: one per parallel node per scope instance holding it
        self.blocks = []
        self.block_of = {}
        for t in thr.threads:
            if t.kind != "path":
                continue
            st, sc, node = t.starter  # type: ignore[misc]
            key = (sc, node)
            b = self.block_of.get(key)
            if b is None:
                part = self.res.parts[t.part]
                assert part.flow is not None
                n = part.flow.nodes[node]
                name = f"{thr.scopes[sc].name}:{node}"
                b = BlockDecl(
                    len(self.blocks),
                    name,
                    n.join,
                    [],
                    st,
                    self.slot(f"{name}.status", INT, 0, "block"),
                    self.slot(f"{name}.count", INT, 0, "count"),
                    tuple(
                        self.slot(f"{name}.err.{w}", INT, -1, "error")
                        for w in ("site", "tick", "via")
                    ),  # type: ignore[arg-type]
                    n.ref,
                )
                self.blocks.append(b)
                self.block_of[key] = b
            b.paths.append(t.id)
        # parts: those with paths (terminals in paths end them) or with a chain
        self.parts = []
        self.part_decl = {}
        for path, part in self.res.parts.items():
            if part.flow is None or part.kind == "device":
                continue
            with_paths = any(n.kind == "parallel" for n in part.flow.nodes.values())
            chain = thr.entries.get(path)
            has_chain = chain is not None and bool(chain.chain)
            if not (with_paths or has_chain or part.kind == "program"):
                continue
            threads = self._part_threads(part)
            waiter = self.thr.thread_of_part(path)  # runs its top scope
            pd = PartDecl(
                len(self.parts),
                path,
                self.slot(f"{path}.result", INT, 0, "result"),
                tuple(
                    self.slot(f"{path}.err.{w}", INT, -1, "error") for w in ("site", "tick", "via")
                ),  # type: ignore[arg-type]
                threads,
                waiter,
            )
            self.parts.append(pd)
            self.part_decl[path] = pd

    def _part_threads(self, part: ResPart) -> list[int]:
        """The path threads of a part instance (all depths) and their descendants."""
        out: list[int] = []
        for t in self.thr.threads:
            if t.kind == "path" and t.part == part.path:
                out.append(t.id)
                out += self.thr.descendants(t.id)
        seen: list[int] = []
        for t in out:
            if t not in seen:
                seen.append(t)
        return seen
