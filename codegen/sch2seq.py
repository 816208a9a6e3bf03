"""Pass `lower` (sch2seq): the schedule → the sequential IR (`SeqProgram`).

1. Accesses: which thread reads and writes which leaf (actions run in the thread of their
   scope; copies of composite ports in the caller's thread; conditions in the thread of
   their scope; sensors are written and actuators read by the target, §2.3 steps 1, 5).
2. Slots: every datum leaf has a committed slot. A leaf touched by two threads or more is
   **shared**: each thread writing it has a shadow slot, reads and writes its shadow (its
   own writes at once), and logs the write; other threads read the committed slot (the
   value of the previous tick). The commit publishes the shadows and detects two writers
   in one tick (write conflict). Thread, activity, timer, block and part control state
   get slots too.
3. Code: per scope instance `react_S<n>(k, mode)` (mode 0 react, 1 entering: no sources,
   2 raise an asynchronous error at the deepest frame), `arm_S<n>(k)` (arm its timers,
   reset its activities) and `abort_S<n>(k)`; per thread `react_T<n>(k)` and
   `start_T<n>(k)`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from blocks import SourceRef
from blocks import expr as ex
from blocks import types as ty
from machine import STATUS_NAMES  # the device fault codes of the simulation target's HAL

from ._common import NEVER, CodegenError, Scalar, machine_value, scalar_of
from .ir.res import Const as RConst
from .ir.res import Loc, ResNode, ResPart, Src
from .ir.sch import Activity, SchProgram
from .ir.seq import (
    ENDED,
    ERROR,
    Assign,
    Attempt,
    Bin,
    BlockDecl,
    Call,
    CallStmt,
    CheckIndex,
    Comment,
    CommitEntry,
    Const,
    Dispatch,
    ErrorSite,
    EventMark,
    EventSite,
    Expr,
    Function,
    Goto,
    HalBinding,
    If,
    Leave,
    LLocal,
    Local,
    Log,
    LSlot,
    LValue,
    Now,
    PartDecl,
    Prim,
    Request,
    Return,
    Select,
    SeqProgram,
    Slot,
    SlotDecl,
    Stay,
    Stmt,
    Table,
    ThreadDecl,
    Tick,
    Un,
)
from .ir.thr import Scope, Thread

INT = Scalar("INTEGER")
BOOL = Scalar("BOOLEAN")
REAL = Scalar("REAL")
HAL = -1  # the target's HAL, as an accessor


def C(v: int) -> Const:
    return Const(v, INT)


@dataclass
class _Access:
    readers: set[int] = field(default_factory=set)
    writers: set[int] = field(default_factory=set)


def sch2seq(sch: SchProgram) -> SeqProgram:
    return _Lower(sch).run()


class _Lower:
    def __init__(self, sch: SchProgram) -> None:
        self.sch = sch
        self.thr = sch.thr
        self.res = sch.thr.res
        self.slots: list[SlotDecl] = []
        self.tables: list[list[int]] = []
        self.table_ids: dict[tuple[int, ...], int] = {}
        self.errors: list[ErrorSite] = []
        self.error_ids: dict[tuple[str, str], int] = {}
        self.events: list[EventSite] = []
        self.event_ids: dict[tuple[str, str], int] = {}
        self.functions: dict[str, Function] = {}
        self.commit: list[CommitEntry] = []
        self.access: dict[Loc, _Access] = {}
        self.committed: dict[Loc, int] = {}
        self.shadow: dict[tuple[Loc, int], tuple[int, int]] = {}  # (loc, thread) → (slot, entry)
        self.const_slots: dict[tuple[object, str], int] = {}
        self.states: dict[int, dict[int, str]] = {}

    # ---- helpers ---------------------------------------------------------------------

    def slot(self, name: str, scalar: Scalar, init: object, role: str, **kw: object) -> int:
        i = len(self.slots)
        self.slots.append(SlotDecl(i, name, scalar, init, role, **kw))  # type: ignore[arg-type]
        return i

    def site(self, code: str, element: str, ref: SourceRef | None, message: str = "") -> int:
        key = (code, element)
        got = self.error_ids.get(key)
        if got is None:
            got = len(self.errors)
            self.errors.append(ErrorSite(got, code, element, ref, message))
            self.error_ids[key] = got
        return got

    def event(self, part: ResPart, node: str, port: str, ref: SourceRef) -> int:
        key = (f"{part.path}:{node}", port)
        got = self.event_ids.get(key)
        if got is None:
            got = len(self.events)
            self.events.append(EventSite(got, key[0], port, ref))
            self.event_ids[key] = got
        return got

    def table(self, slots: list[int]) -> int:
        key = tuple(slots)
        got = self.table_ids.get(key)
        if got is None:
            got = len(self.tables)
            self.tables.append(list(slots))
            self.table_ids[key] = got
        return got

    def part_of(self, scope: Scope) -> ResPart:
        return self.res.parts[scope.part]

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
        self.t_status: dict[int, int] = {}
        self.t_wake: dict[int, int] = {}
        self.t_nw: dict[int, int] = {}
        self.t_err: dict[int, tuple[int, int, int]] = {}
        self.t_mail: dict[int, tuple[int, int, int]] = {}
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
        self.a_pc: dict[int, int] = {}
        for a in self.sch.activities:
            s = thr.scopes[a.scope]
            what = "main" if a.kind == "main" else a.source
            self.a_pc[a.id] = self.slot(
                f"{s.name}[{s.scope or 'top'}].{what}.pc", INT, 0, "pc", thread=s.thread
            )
            self.states[self.a_pc[a.id]] = {0: "idle", **{st.pc: st.label for st in a.states}}
        self.due: dict[tuple[int, str], int] = {}
        self.fired: dict[tuple[int, str], int] = {}
        self.prev: dict[tuple[int, str], int] = {}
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
        self.blocks: list[BlockDecl] = []
        self.block_of: dict[tuple[int, str], BlockDecl] = {}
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
        self.parts: list[PartDecl] = []
        self.part_decl: dict[str, PartDecl] = {}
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

    # ---- run -------------------------------------------------------------------------

    def run(self) -> SeqProgram:
        self.collect()
        self.alloc_data()
        self.alloc_control()
        for ss in self.sch.scopes:
            self.gen_scope(ss.scope)
        for t in self.thr.threads:
            self.gen_thread(t)
        threads = [self.thread_decl(t) for t in self.thr.threads]
        hal = self.gen_hal()
        channels: dict[str, int] = {}
        for d in self.res.datums:
            if d.kind in ("wire",):
                continue
            for i in range(len(d.leaves)):
                channels[d.leaf_name(i)] = self.committed[Loc(d.id, i)]
        prog_pd = self.part_decl[self.res.root.path]
        conflicts: dict[int, int] = {}
        for c in self.commit:
            if c.committed not in conflicts:
                name = self.slots[c.committed].name
                conflicts[c.committed] = self.site(
                    "write_conflict", name, self.slots[c.committed].ref
                )
        return SeqProgram(
            name=self.res.name,
            document=self.res.document,
            tick=self.res.tick,
            slots=self.slots,
            tables=self.tables,
            functions=self.functions,
            threads=threads,
            blocks=self.blocks,
            parts=self.parts,
            commit=self.commit,
            hal=hal,
            errors=self.errors,
            events=self.events,
            root=self.thr.root_thread,
            program_part=prog_pd.id,
            states=self.states,
            channels=channels,
            conflicts=conflicts,
        )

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
            f"react_T{t.id}", ["k"], {"r": INT}, body, f"thread {t.path}", t.ref, t.id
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
            {},
            sbody,
            f"start thread {t.path} (at the commit of tick k)",
            t.ref,
            t.id,
        )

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
            arm.append(Assign(LSlot(self.due[(sid, tid)]), self._first_due(n)))
            arm.append(Assign(LSlot(self.fired[(sid, tid)]), Const(False, BOOL)))
            arm.append(
                If(
                    Bin("lt", Slot(self.due[(sid, tid)]), Slot(nw), "INTEGER"),
                    [Assign(LSlot(nw), Slot(self.due[(sid, tid)]))],
                )
            )
        for iid in ss.interrupts:
            n = flow.nodes[iid]
            assert n.interrupt is not None
            cond = self.cond(part, n.interrupt, t, s)
            arm.append(
                Attempt(
                    [Assign(LSlot(self.prev[(sid, iid)]), cond)],
                    "e",
                    [Assign(LSlot(self.prev[(sid, iid)]), Const(False, BOOL))],
                )
            )
            arm.append(Assign(LSlot(self.fired[(sid, iid)]), Const(False, BOOL)))
        for a in acts:
            pc = a.enter[a.entry] if (a.kind == "main" and a.entry is not None) else 0
            arm.append(Assign(LSlot(self.a_pc[a.id]), C(pc)))
        pdecl = self.part_decl.get(part.path) if s.scope is None else None
        if pdecl is not None and s.caller is not None:
            arm.append(Assign(LSlot(pdecl.result), C(0)))
        self.functions[f"arm_S{sid}"] = Function(
            f"arm_S{sid}", ["k"], {"e": INT, "c": BOOL, "ev": INT}, arm, f"arm {s.name}", s.ref, t
        )
        # abort: everything running in the scope
        abort: list[Stmt] = []
        for a in acts:
            pcs = Slot(self.a_pc[a.id])
            for node, rpc in a.resume.items():
                stmts = self.abort_node(s, a, flow.nodes[node])
                if stmts:
                    abort.append(If(Bin("eq", pcs, C(rpc), "INTEGER"), stmts))
            abort.append(Assign(LSlot(self.a_pc[a.id]), C(0)))
        self.functions[f"abort_S{sid}"] = Function(
            f"abort_S{sid}", ["k"], {}, abort, f"abort {s.name}", s.ref, t
        )
        # react
        body: list[Stmt] = []
        pd = self.part_decl.get(part.path) if s.scope is None else None
        if pd is not None and any(
            tt.kind == "path" and tt.part == part.path for tt in self.thr.threads
        ):
            # a terminal reached in one of the part's paths ends it (§1.6)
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
            fire.append(
                If(
                    Bin("ge", Tick(), Slot(due), "INTEGER"),
                    on_fire,
                    [Assign(LSlot(fired), Const(False, BOOL))],
                )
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
            fire.append(
                Attempt(
                    [Assign(LLocal("c"), self.cond(part, n.interrupt, t, s))],
                    "e",
                    [Assign(LLocal("c"), Const(False, BOOL))],
                )
            )
            fire.append(
                Assign(
                    LSlot(fired),
                    Bin("and", Local("c"), Un("not", Slot(prev), "BOOLEAN"), "BOOLEAN"),
                )
            )
            fire.append(Assign(LSlot(prev), Local("c")))
            if on_fire:
                fire.append(If(Slot(fired), on_fire))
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
            body.append(
                If(Bin("lt", Slot(due), Slot(nw), "INTEGER"), [Assign(LSlot(nw), Slot(due))])
            )
        poll_conds: list[Expr] = []
        for a in acts:
            for node in a.polls:
                poll_conds.append(Bin("eq", Slot(self.a_pc[a.id]), C(a.resume[node]), "INTEGER"))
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
            {"r": INT, "e": INT, "ev": INT, "c": BOOL},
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
        pc = Slot(self.a_pc[a.id])
        site = self.site(
            "overrun", f"{part.path}:{a.entry}", part.flow.nodes[a.entry].ref if part.flow else None
        )  # type: ignore[union-attr]
        over: list[Stmt] = self.set_err(s.thread, C(site))
        # the running action ends with error: at its current state
        for node, rpc in a.resume.items():
            n = part.flow.nodes[node]  # type: ignore[union-attr]
            stmts = [*self.abort_node(s, a, n), *self.error_at(s, a, part, n, in_dispatch=False)]
            over.append(If(Bin("eq", pc, C(rpc), "INTEGER"), stmts))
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

    # ---- errors and transitions ------------------------------------------------------

    def take(self, s: Scope, a: Activity, part: ResPart, n: ResNode, port: str) -> list[Stmt]:
        """Leave node n by out-port `port`."""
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
        """An error no node handles: it ends the scope (§2.6), except in an event-driven
        loop of a device, where it goes to the device's user and the loop goes on."""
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
        stmts = (
            self.take(s, a, part, n, "error") if "error" in n.out else self.unhandled(s, a, part)
        )
        if in_dispatch:
            return stmts
        # outside the dispatch loop: set the pc, or return the result
        out: list[Stmt] = []
        for st in stmts:
            if isinstance(st, Goto):
                out.append(Assign(LSlot(self.a_pc[a.id]), C(st.pc)))
            elif isinstance(st, Leave):
                out.append(Assign(LSlot(self.a_pc[a.id]), C(0)))
                if not (isinstance(st.code, Const) and st.code.value == 0):
                    out.append(CallStmt(None, f"abort_S{s.id}", (Tick(),)))
                    out.append(Return(st.code))
            else:
                out.append(st)
        return out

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
            chain = [If(Bin("eq", pc, C(rpc), "INTEGER"), stmts, chain)]
        return chain

    def call_done(
        self, s: Scope, a: Activity, part: ResPart, n: ResNode, *, in_dispatch: bool = True
    ) -> list[Stmt]:
        """An inlined callee (or a chain) ended with result `r`: copy its discrete
        outputs, leave by its event (§2.5)."""
        comp = self.res.parts[n.instances[0]]
        t = s.thread
        err_site = self.site("store", f"{comp.path}", comp.ref)
        copy: list[Stmt] = []
        for cp in comp.copy_out:
            v = self.read(cp.src, t)
            for d in cp.dst:
                copy += self.write(d, t, v, err_site)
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
        return cases

    def _outside(self, s: Scope, a: Activity, stmts: list[Stmt]) -> list[Stmt]:
        out: list[Stmt] = []
        for st in stmts:
            if isinstance(st, Goto):
                out.append(Assign(LSlot(self.a_pc[a.id]), C(st.pc)))
            elif isinstance(st, Leave):
                out.append(Assign(LSlot(self.a_pc[a.id]), C(0)))
                if not (isinstance(st.code, Const) and st.code.value == 0):
                    out.append(CallStmt(None, f"abort_S{s.id}", (Tick(),)))
                    out.append(Return(st.code))
            else:
                out.append(st)
        return out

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
            cases.append((st.pc, st.label, body))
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
                chosen = [If(self.cond(part, cond, t, s), self.take(s, a, part, n, bid), chosen)]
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
                test = self.cond(part, cond, t, s)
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
                test = self.cond(part, e.condition, s.thread, s)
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
            Comment(f"enter {comp.path}: start its devices (§2.4)"),
            *self._copy_in(s, a, part, n, comp),
            Assign(LSlot(pd.result), C(0)),
            Request("start", (C(head),)),
            Stay(a.resume[n.id]),
        ]

    # ---- actions ---------------------------------------------------------------------

    def _action(self, s: Scope, a: Activity, part: ResPart, n: ResNode) -> list[Stmt]:
        """An instantaneous action: one primitive or expression-evaluator instance, or a
        data-triggered set of them, in topological order (§1.5)."""
        t = s.thread
        body: list[Stmt] = []
        insts = [self.res.parts[p] for p in n.instances]
        single = len(insts) == 1
        if not single:
            body.append(Assign(LLocal("q"), C(0)))
        for idx, c in enumerate(insts):
            ev_local = "q" if single else f"q{idx}"
            body.append(Comment(f"{c.path}: {c.decl}"))
            body += self._instance(c, t, ev_local)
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
        prefix = _ident(c.name)
        store_site = self.site("range", c.path, c.ref, "value out of the subrange")
        if c.impl == "generic":
            for pname, io in c.ports.items():
                if io.direction == "input":
                    for i, src in enumerate(io.srcs):
                        out.append(
                            Assign(
                                LLocal(f"{prefix}_{pname}_{i}"), self.read(src, t, io.scalars[i])
                            )
                        )
            env = {
                pname: [Local(f"{prefix}_{pname}_{i}") for i in range(len(io.srcs))]
                for pname, io in c.ports.items()
                if io.direction == "input"
            }
            results: list[tuple[LValue, Expr, Scalar]] = []
            for pname, typed in c.formulas.items():
                io = c.ports[pname]
                vals = _Compiler(self, c, t, env=env, types=c.input_types).leaves(typed)
                for i, v in enumerate(vals):
                    local = f"{prefix}_{pname}_{i}"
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
                        out += self.write(d, t, Local(f"{prefix}_{pname}_{i}"), store_site)
            out.append(Assign(LLocal(ev_local), C(0)))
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
                outputs[pname] = [f"{prefix}_{pname}_{i}" for i in range(len(io.scalars))]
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
                ev_local,
                c.events,
                site,
                sites,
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

    def cond(self, part: ResPart, typed: ex.TypedExpr, thread: int, s: Scope) -> Expr:
        vals = _Compiler(self, part, thread).leaves(typed)
        if len(vals) != 1:
            raise CodegenError("a condition must be one BOOLEAN", part.ref)
        return vals[0]


# -------------------------------------------------------------------------- helpers


def _ident(name: str) -> str:
    out = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in name)
    if not out or out[0].isdigit() or not out.isascii():
        out = "i_" + "".join(
            ch if ch.isascii() and (ch.isalnum() or ch == "_") else "_" for ch in out
        )
    return out


def _lang_type(s: Scalar) -> ty.Type:
    if s.kind == "ENUM":
        return ty.EnumType(name=s.name or "E", values=s.values)
    if s.kind == "STRING":
        return ty.ScalarType("STRING", s.capacity or None)
    return ty.PREDEFINED[s.kind]


class _Compiler:
    """Typed expressions (blocks._expr.TypedExpr) → IR expressions over slots."""

    def __init__(
        self,
        low: _Lower,
        part: ResPart,
        thread: int,
        env: dict[str, list[Expr]] | None = None,
        types: dict[str, ty.Type] | None = None,
    ) -> None:
        self.low = low
        self.part = part
        self.thread = thread
        self.env = env  # generic formulas: input name → leaf locals
        self.types = types or {}

    def site(self, code: str, typed: ex.TypedExpr) -> int:
        span = typed.expr.span
        return self.low.site(code, f"{self.part.path}@{span[0]}-{span[1]}", self.part.ref, "")

    def leaves(self, typed: ex.TypedExpr) -> list[Expr]:
        """The value of an expression as leaf expressions (one for a scalar)."""
        if typed.value is not None:
            t = typed.type
            from ._common import leaf_values, leaves

            vals = leaf_values(t, typed.value)
            return [Const(v, s) for v, (_p, s) in zip(vals, leaves(t), strict=True)]
        e = typed.expr
        if isinstance(e, ex.Name | ex.Field | ex.Index):
            return self.select(typed)
        return [self.scalar(typed)]

    def select(self, typed: ex.TypedExpr) -> list[Expr]:
        """A name with selectors: static leaves, or table lookups for a run-time index."""
        # Walk down to the root name, collecting the steps.
        steps: list[tuple[str, object]] = []
        node = typed
        while isinstance(node.expr, ex.Field | ex.Index):
            if isinstance(node.expr, ex.Field):
                steps.append(("field", node.expr.field))
            else:
                steps.append(("index", node.args[1]))
            node = node.args[0]
        steps.reverse()
        assert isinstance(node.expr, ex.Name)
        name = node.expr.ident
        if self.env is not None and name in self.env:
            base_leaves: list[Expr] = list(self.env[name])
            base_type = self.types[name]
            srcs: list[Src] | None = None
        else:
            b = self.part.names.get(name)
            if b is None:
                raise CodegenError(f"name {name!r} has no storage here", self.part.ref)
            base_type = b.type
            srcs = b.srcs
            base_leaves = [
                self.low.read(sv, self.thread, None if not isinstance(sv, RConst) else sv.scalar)
                for sv in srcs
            ]
        # static offset and dynamic index terms
        t = base_type
        offset = 0
        dyn: list[tuple[Expr, int, int, ex.TypedExpr]] = []  # (index, stride, length, typed)
        for kind, arg in steps:
            bt = ty.base_of(t)
            if kind == "field":
                assert isinstance(bt, ty.RecordType)
                start = 0
                for f in bt.fields:
                    if f.name == arg:
                        break
                    start += len(ty.leaf_paths(f.type))
                offset += start
                ft = ty.field_type(bt, str(arg))
                assert ft is not None
                t = ft
            else:
                assert isinstance(bt, ty.ArrayType) and bt.length is not None
                idx_typed = arg
                assert isinstance(idx_typed, ex.TypedExpr)
                stride = len(ty.leaf_paths(bt.element))
                if idx_typed.value is not None:
                    i = int(idx_typed.value)
                    if not 0 <= i < bt.length:
                        raise CodegenError(f"index {i} outside 0..{bt.length - 1}", self.part.ref)
                    offset += i * stride
                else:
                    dyn.append((self.scalar(idx_typed), stride, bt.length, idx_typed))
                t = bt.element
        width = len(ty.leaf_paths(t))
        if not dyn:
            return base_leaves[offset : offset + width]
        if srcs is None:
            raise CodegenError(
                "a run-time index into an input of an expression evaluator is not supported",
                self.part.ref,
            )
        slots = [self.low.read_slot(sv, self.thread) for sv in srcs]
        tab = self.low.table(slots)
        out: list[Expr] = []
        # index = offset + sum(i_j * stride_j) + leaf; each i_j range-checked
        for leaf in range(width):
            idx: Expr = Const(offset + leaf, INT)
            checked: list[tuple[Expr, int, int]] = []
            for iexpr, stride, length, ityped in dyn:
                site = self.site("range", ityped)
                checked.append((iexpr, length, site))
                term = Bin("mul", CheckIndex(iexpr, length, site), Const(stride, INT), "INTEGER")
                idx = Bin("add", idx, term, "INTEGER")
            out.append(Table(tab, idx, len(slots), self.site("range", typed)))
        return out

    def scalar(self, typed: ex.TypedExpr) -> Expr:
        if typed.value is not None:
            vals = self.leaves(typed)
            return vals[0]
        e = typed.expr
        kind = (
            scalar_of(typed.type).kind
            if not isinstance(ty.base_of(typed.type), ty.RecordType | ty.ArrayType)
            else "RECORD"
        )
        if isinstance(e, ex.Now):
            return Now()
        if isinstance(e, ex.Name | ex.Field | ex.Index):
            vals = self.select(typed)
            if len(vals) != 1:
                raise CodegenError("a structured value where a scalar is expected", self.part.ref)
            return vals[0]
        if isinstance(e, ex.Unary):
            a = self.scalar(typed.args[0])
            if e.op == "+":
                return a
            if e.op == "NOT":
                return Un("not", a, "BOOLEAN")
            return Un("neg", a, kind, self.site("overflow", typed) if kind == "INTEGER" else -1)
        if isinstance(e, ex.Binary):
            a = self.scalar(typed.args[0])
            b = self.scalar(typed.args[1])
            op = e.op
            okind = _operand_kind(typed.args[0].type)
            if op == "AND":
                return Bin("and", a, b, "BOOLEAN")
            if op == "OR":
                return Bin("or", a, b, "BOOLEAN")
            rel = {"=": "eq", "#": "ne", "<": "lt", "<=": "le", ">": "gt", ">=": "ge"}
            if op in rel:
                return Bin(rel[op], a, b, okind)  # type: ignore[arg-type]
            if op == "/":
                return Bin("rdiv", a, b, "REAL", self.site("div_by_zero", typed))
            if op == "DIV":
                return Bin("idiv", a, b, "INTEGER", self.site("div_by_zero", typed))
            if op == "MOD":
                return Bin("imod", a, b, "INTEGER", self.site("div_by_zero", typed))
            arith = {"+": "add", "-": "sub", "*": "mul"}[op]
            site = self.site("overflow", typed) if kind == "INTEGER" else -1
            return Bin(arith, a, b, kind, site)  # type: ignore[arg-type]
        if isinstance(e, ex.Call):
            args = tuple(self.scalar(x) for x in typed.args)
            f = e.func
            site = -1
            if f in ("SQRT", "LN"):
                site = self.site("domain", typed)
            elif f in ("TRUNC",) or (f == "ABS" and kind == "INTEGER"):
                site = self.site("overflow", typed)
            return Call(f, args, kind, site)
        raise CodegenError(f"cannot compile {ex.format_expr(e)}", self.part.ref)


def _operand_kind(t: ty.Type) -> str:
    b = ty.base_of(t)
    if isinstance(b, ty.EnumType):
        return "ENUM"
    if isinstance(b, ty.ScalarType):
        return b.kind
    return "RECORD"
