"""The Python back end: a mapped sequential program → one Python module (plus the
runtime package `dualflow_rt`, copied beside it).

The module holds the program's tables (slots, threads, blocks, parts, commit entries,
HAL bindings, error and event sites, the task table) as Python literals, `build(S, Q)`
which returns the reaction functions bound to the state list `S` and the per-task
queues `Q`, and `simulate(prog, m, ticks, rec)`, the tick loop of the mapping against a
machine `m` with the simulator's HAL (read_position, position_status, read_touch,
write_actuator, actuator_status, step).

No user text reaches the code except as escaped comments and `repr` literals: every
identifier is generated (react_S9, S[42]), the params and locals of a function each in a
namespace of its own (codegen/backends/names.py: `k`, `a_mode`, `v_r`, `v_Hold_x_0`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from ..._common import NEVER, ref_text
from ...ir.seq import (
    REQUEST_CODES,
    Assign,
    Attempt,
    Bin,
    Call,
    CallStmt,
    CheckIndex,
    Comment,
    Const,
    Dispatch,
    EventMark,
    Expr,
    Goto,
    If,
    Leave,
    LLocal,
    Local,
    Log,
    LSlot,
    LTable,
    LValue,
    Now,
    Prim,
    Raise,
    Request,
    Return,
    Select,
    SeqProgram,
    Slot,
    Stay,
    Stmt,
    Table,
    Tick,
    Un,
    walk,
)
from .. import cfun
from ..names import local_names
from ..tables import Row, directly_assigned, tables, thread_tasks
from . import cprims
from .prims import BODIES


def comment(text: str) -> str:
    """One line of user-derived text, safe inside a Python comment."""
    if text.isascii() and text.isprintable():  # the common case: nothing to replace
        return text[:160]
    clean = "".join(ch if ch.isprintable() else " " for ch in text)
    clean = clean.encode("ascii", "backslashreplace").decode("ascii")
    return clean[:160]


def literal(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "math.nan"
        if math.isinf(v):
            return "math.inf" if v > 0 else "-math.inf"
        return repr(v)
    if isinstance(v, bool | int | str):
        return repr(v)
    raise TypeError(f"no literal for {v!r}")


@dataclass
class _Ctx:
    prog: SeqProgram
    provenance: bool
    thread_task: dict[int, int]
    thread: int = -1
    pc_slot: int = -1
    result: str = ""  # the identifier of the innermost Dispatch's result local
    tmp: int = 0
    lines: list[str] = field(default_factory=list)
    ref: str = ""  # the source reference the last provenance comment named


class PythonEmitter:
    def __init__(self, prog: SeqProgram, mapping: Any, provenance: bool = True) -> None:
        self.prog = prog
        self.mapping = mapping
        self.provenance = provenance
        self.thread_task = thread_tasks(mapping)
        self.function_thread: dict[str, int] = {}
        self.names: dict[str, str] = {}  # IR local → identifier, of the function being written
        for f in prog.functions.values():
            self.function_thread[f.name] = self._thread_of_function(f.name)

    def _thread_of_function(self, name: str) -> int:
        return self.prog.functions[name].thread

    # ---- expressions -------------------------------------------------------------------

    def expr(self, e: Expr) -> str:
        if isinstance(e, Const):
            if e.scalar.kind == "REAL":
                return literal(float(e.value))
            return literal(e.value)
        if isinstance(e, Slot):
            return f"S[{e.index}]"
        if isinstance(e, Local):
            return self.names[e.name]
        if isinstance(e, Tick):
            return "k"
        if isinstance(e, Now):
            return "(k * TICK)"
        if isinstance(e, Table):
            return f"S[TB{e.table}[_ck({self.expr(e.index)}, {e.length}, {e.site})]]"
        if isinstance(e, CheckIndex):
            return f"_ck({self.expr(e.index)}, {e.length}, {e.site})"
        if isinstance(e, Select):
            return f"({self.expr(e.a)} if {self.expr(e.cond)} else {self.expr(e.b)})"
        if isinstance(e, Un):
            a = self.expr(e.arg)
            if e.op == "not":
                return f"(not {a})"
            if e.kind == "INTEGER":
                return f"_i32(-{a}, {e.site})"
            return f"(-{a})"
        if isinstance(e, Bin):
            a, b = self.expr(e.a), self.expr(e.b)
            op = e.op
            if op in ("and", "or"):
                return f"({a} {op} {b})"
            rel = {"eq": "==", "ne": "!=", "lt": "<", "le": "<=", "gt": ">", "ge": ">="}
            if op in rel:
                return f"({a} {rel[op]} {b})"
            if op == "rdiv":
                return f"_rdiv({a}, {b}, {e.site})"
            if op == "idiv":
                return f"_idiv({a}, {b}, {e.site})"
            if op == "imod":
                return f"_imod({a}, {b}, {e.site})"
            sym = {"add": "+", "sub": "-", "mul": "*"}[op]
            if e.kind == "INTEGER" and e.site >= 0:
                return f"_i32({a} {sym} {b}, {e.site})"
            return f"({a} {sym} {b})"
        if isinstance(e, Call):
            args = [self.expr(x) for x in e.args]
            f = e.func
            if f == "ABS":
                return (
                    f"_i32(abs({args[0]}), {e.site})" if e.kind == "INTEGER" else f"abs({args[0]})"
                )
            if f == "SQRT":
                return f"_sqrt({args[0]}, {e.site})"
            if f == "LN":
                return f"_ln({args[0]}, {e.site})"
            if f == "EXP":
                return f"_exp({args[0]})"
            if f in ("SIN", "COS", "TAN"):
                return f"_{f.lower()}({args[0]})"
            if f == "ATAN2":
                return f"math.atan2({args[0]}, {args[1]})"
            if f == "MIN":
                return f"_min({args[0]}, {args[1]})"
            if f == "MAX":
                return f"_max({args[0]}, {args[1]})"
            if f == "LIMIT":
                return f"_limit({args[0]}, {args[1]}, {args[2]})"
            if f == "FLOAT":
                return f"float({args[0]})"
            if f == "TRUNC":
                return f"_trunc({args[0]}, {e.site})"
            raise ValueError(f"unknown function {f}")
        raise TypeError(e)

    def lvalue(self, lv: LValue) -> str:
        if isinstance(lv, LSlot):
            return f"S[{lv.index}]"
        if isinstance(lv, LLocal):
            return self.names[lv.name]
        assert isinstance(lv, LTable)
        return f"S[TB{lv.table}[_ck({self.expr(lv.index)}, {lv.length}, {lv.site})]]"

    # ---- statements --------------------------------------------------------------------

    def stmts(self, body: list[Stmt], ind: str, out: list[str], ctx: _Ctx) -> None:
        for s in body:
            self.provenance_note(s, ind, out, ctx)
            self.stmt(s, ind, out, ctx)

    def provenance_note(self, s: Stmt, ind: str, out: list[str], ctx: _Ctx) -> None:
        """A comment naming the statement's diagram element when it is not the one named
        last (docs/codegen.md, source locations)."""
        if self.provenance:
            text = ref_text(s.ref)
            if text != ctx.ref:
                out.append(f"{ind}# {comment(text)}")
                ctx.ref = text

    def stmt(self, s: Stmt, ind: str, out: list[str], ctx: _Ctx) -> None:
        prog = self.prog
        if isinstance(s, Assign):
            v = self.expr(s.value)
            if s.check is not None:
                v = f"_range({v}, {literal(s.check.low)}, {literal(s.check.high)}, {s.site})"
            note = ""
            if self.provenance and isinstance(s.dst, LSlot):
                note = f"  # {comment(prog.slots[s.dst.index].name)}"
            out.append(f"{ind}{self.lvalue(s.dst)} = {v}{note}")
        elif isinstance(s, If):
            out.append(f"{ind}if {self.expr(s.cond)}:")
            self.stmts(s.then, ind + "    ", out, ctx) if s.then else out.append(f"{ind}    pass")
            orelse = s.orelse
            while len(orelse) == 1 and isinstance(orelse[0], If):
                nested = orelse[0]
                self.provenance_note(nested, ind, out, ctx)
                out.append(f"{ind}elif {self.expr(nested.cond)}:")
                self.stmts(nested.then, ind + "    ", out, ctx) if nested.then else out.append(
                    f"{ind}    pass"
                )
                orelse = nested.orelse
            if orelse:
                out.append(f"{ind}else:")
                self.stmts(orelse, ind + "    ", out, ctx)
        elif isinstance(s, Prim):
            self.prim(s, ind, out, ctx)
        elif isinstance(s, Attempt):
            out.append(f"{ind}try:")
            self.stmts(s.body, ind + "    ", out, ctx) if s.body else out.append(f"{ind}    pass")
            out.append(f"{ind}except DFError as _x:")
            out.append(f"{ind}    {self.names[s.error]} = _x.site")
            self.stmts(s.handler, ind + "    ", out, ctx)
        elif isinstance(s, Raise):
            out.append(f"{ind}raise DFError({s.site})")
        elif isinstance(s, Log):
            task = self.thread_task[prog.commit[s.entry].thread]
            out.append(f"{ind}L{task}.append({s.entry})")
        elif isinstance(s, Request):
            args = ", ".join(self.expr(a) for a in s.args)
            task = ctx.thread_task.get(-1, 0)
            out.append(f"{ind}R{task}.append(({ctx.thread}, {REQUEST_CODES[s.kind]}, {args}))")
        elif isinstance(s, EventMark):
            task = ctx.thread_task.get(-1, 0)
            note = ""
            if self.provenance:
                ev = prog.events[s.event]
                note = f"  # {comment(ev.element + '.' + ev.port)}"
            out.append(f"{ind}E{task}.append({s.event}){note}")
        elif isinstance(s, Return):
            out.append(f"{ind}return {self.expr(s.value)}")
        elif isinstance(s, CallStmt):
            call = f"{s.function}({', '.join(self.expr(a) for a in s.args)})"
            out.append(f"{ind}{self.names[s.dst]} = {call}" if s.dst else f"{ind}{call}")
        elif isinstance(s, Dispatch):
            saved = ctx.pc_slot, ctx.result
            ctx.pc_slot, ctx.result = s.pc, self.names[s.result]
            out.append(f"{ind}pc = S[{s.pc}]")
            out.append(f"{ind}while True:")
            first = True
            for pc, label, body in s.cases:
                kw = "if" if first else "elif"
                first = False
                note = f"  # {comment(label)}" if self.provenance else ""
                out.append(f"{ind}    {kw} pc == {pc}:{note}")
                self.stmts(body, ind + "        ", out, ctx)
                out.append(f"{ind}        raise RuntimeError('internal: pc {pc} fell through')")
            kw = "else" if not first else "if True"
            out.append(f"{ind}    {kw}:")
            out.append(f"{ind}        {ctx.result} = 0")
            out.append(f"{ind}        break")
            ctx.pc_slot, ctx.result = saved
        elif isinstance(s, Goto):
            out.append(f"{ind}pc = {s.pc}")
            out.append(f"{ind}continue")
        elif isinstance(s, Stay):
            out.append(f"{ind}S[{ctx.pc_slot}] = {s.pc}")
            out.append(f"{ind}{ctx.result} = 0")
            out.append(f"{ind}break")
        elif isinstance(s, Leave):
            out.append(f"{ind}S[{ctx.pc_slot}] = 0")
            out.append(f"{ind}{ctx.result} = {self.expr(s.code)}")
            out.append(f"{ind}break")
        elif isinstance(s, Comment):
            if self.provenance:
                out.append(f"{ind}# {comment(s.text)}")
        else:
            raise TypeError(s)

    def prim(self, p: Prim, ind: str, out: list[str], ctx: _Ctx) -> None:
        body = BODIES.get(p.symbol)
        if body is None and cfun.is_c_symbol(p.symbol):  # an imported C function
            if not hasattr(self, "cuses"):
                self.cuses = cfun.used(self.prog)
            uses = self.cuses

            def body(named: Prim, ins: dict[str, list[str]], tmp: Any) -> list[str]:
                return cprims.body(named, ins, tmp, uses[p.symbol])

        if body is None:
            raise ValueError(f"the Python back end has no body for primitive {p.symbol}")
        ctx.tmp += 1
        n = ctx.tmp

        def tmp(x: str) -> str:
            return f"_p{n}_{x}"

        ins = {port: [self.expr(e) for e in es] for port, es in p.inputs.items()}
        if self.provenance:
            out.append(f"{ind}# {comment(p.symbol + ' ' + p.instance)}")
        # the body sets the identifiers of its output and event locals
        outs = {port: [self.names[n] for n in ns] for port, ns in p.outputs.items()}
        named = replace(p, outputs=outs, event=self.names[p.event])
        for line in body(named, ins, tmp):
            out.append(ind + line)

    # ---- the module --------------------------------------------------------------------

    def module(self) -> str:
        prog, mapping = self.prog, self.mapping
        out: list[str] = []
        out.append('"""A program generated by Dualflow (see README.md beside it to run it)."""')
        out.append("")
        out.append(f"# Generated by Dualflow from {comment(prog.name)}")
        out.append(f"# (document {comment(prog.document)}).")
        out.append(
            f"# Target: python; mapping: {comment(mapping.name)}; {len(prog.threads)} threads, "
            f"{len(prog.slots)} slots."
        )
        out.append("# Regenerate with `dualflow gen`; do not edit.")
        out.append("")
        out.append("# ruff: noqa")
        out.append("import math")
        out.append("")
        out.append("from dualflow_rt import core")
        if any(cfun.is_c_symbol(s.symbol) for f in prog.functions.values() for s in walk(f.body)
               if isinstance(s, Prim)):
            out.append("from dualflow_rt.cfun import ffi as _cffi, lib as _CFL")
        out.append("from dualflow_rt.ops import (")
        out.append(
            "    DFError, _ck, _cos, _exp, _i32, _idiv, _imod, _limit, _ln, _max, _min, _range,"
        )
        out.append("    _rdiv, _sin, _sqrt, _tan, _trunc, heappop, heappush,")
        out.append(")")
        out.append("")
        out.append(f"NAME = {prog.name!r}")
        out.append(f"TICK = {literal(prog.tick)}")
        out.append(f"NEVER = {NEVER}")
        out.append(f"ROOT = {prog.root}")
        out.append(f"PROGRAM_PART = {prog.program_part}")
        out += self.tables()
        out.append("")
        out.append("")
        out += self.build()
        out.append("")
        out.append("")
        out += self.simulate()
        out.append("")
        return "\n".join(out)

    def tables(self) -> list[str]:
        prog, mapping = self.prog, self.mapping
        out = ["", "# ---- tables (the sequential IR's declarations) ----", ""]
        out.append("SLOTS = [  # (name, kind, role)")
        for s in prog.slots:
            out.append(f"    ({s.name!r}, {s.scalar.kind!r}, {s.role!r}),")
        out.append("]")
        out.append("INIT = [")
        for s in prog.slots:
            v = s.init
            if s.scalar.kind == "REAL":
                v = float(v)
            out.append(f"    {literal(v)},")
        out.append("]")
        out.append(f"TABLES = {[list(t) for t in prog.tables]!r}")
        tb = tables(prog, mapping)
        notes = [f"  # {comment(r.about)}" if self.provenance else "" for r in tb.threads]
        out += _records("THREADS", tb.threads, notes)
        out += _records("BLOCKS", tb.blocks)
        out += _records("PARTS", tb.parts)
        out.append("COMMIT = [  # (thread, shadow, committed, other shadows)")
        for c in tb.commit:
            others = tuple(c["others"])
            out.append(f"    ({c['thread']}, {c['shadow']}, {c['committed']}, {others!r}),")
        out.append("]")
        out += _records("HAL", tb.hal)
        out.append("ERRORS = [  # (code, element, source reference)")
        for e in tb.errors:
            out.append(f"    ({e['code']!r}, {e['element']!r}, {e['ref']!r}),")
        out.append("]")
        out.append("EVENTS = [  # (element, port, thread)")
        for ev in tb.events:
            out.append(f"    ({ev['element']!r}, {ev['port']!r}, {ev['thread']}),")
        out.append("]")
        out.append(f"CONFLICTS = {prog.conflicts!r}")
        out.append(f"STATES = {{{', '.join(f'{k}: {v!r}' for k, v in prog.states.items())}}}")
        out.append("CHANNELS = {")
        for name, slot in prog.channels.items():
            out.append(f"    {name!r}: {slot},")
        out.append("}")
        out += _records("TASKS", tb.tasks)
        out.append(f"MAPPING = {mapping.name!r}")
        out.append(f"PROCESSORS = {mapping.processors}")
        return out

    def build(self) -> list[str]:
        prog = self.prog
        out = [
            "def build(S, Q, H, D):",
            '    """The reaction functions over the state S; Q[task] = (R, L, E): the',
            "    task's control requests, shared-write log and event log for the commit;",
            "    H[task]: its release heap of (wake-up tick, thread), D[task]: its threads",
            '    released and not yet run (docs/codegen.md, "Release heaps")."""',
        ]
        for task in self.mapping.tasks:
            out.append(f"    R{task.id}, L{task.id}, E{task.id} = Q[{task.id}]")
            out.append(f"    H{task.id} = H[{task.id}]")
            out.append(f"    D{task.id} = D[{task.id}]")
        for i in range(len(prog.tables)):
            out.append(f"    TB{i} = TABLES[{i}]")
        # group scope functions by thread: requests and events go to the thread's task
        for name, f in prog.functions.items():
            thread = self.function_owner[name]
            ctx = _Ctx(prog, self.provenance, {-1: self.thread_task[thread]}, thread)
            out.append("")
            self.names = local_names(f.params, f.locals)  # namespaces: backends/names.py
            params = ", ".join(self.names[p] for p in f.params)
            out.append(f"    def {name}({params}):")
            doc = comment(f.comment)
            if doc and self.provenance:
                out.append(f"        # {doc}")
            if self.provenance and f.ref is not None:
                out.append(f"        # {comment(ref_text(f.ref))}")
                ctx.ref = ref_text(f.ref)
            if "r" in f.locals:
                out.append(f"        {self.names['r']} = 0")
            if "ev" in f.locals:
                out.append(f"        {self.names['ev']} = -1")
            body: list[str] = []
            self.stmts(f.body, "        ", body, ctx)
            if not body:
                body = ["        pass"]
            out += body
        # tasks: run the threads that are due, and only those: each task's release heap
        # holds (wake-up tick, thread) for every wake-up tick set (here after a reaction,
        # by the runtime at a start or a wake-up); an entry whose tick is no longer the
        # thread's is stale and dropped when it comes up
        out.append("")
        out.append("    WAKE = (" + "".join(f"{t.wake}, " for t in prog.threads) + ")")
        out.append("    REACT = (" + "".join(f"react_T{t.id}, " for t in prog.threads) + ")")
        for task in self.mapping.tasks:
            i = task.id
            out.append("")
            out.append(f"    def release{i}(k):")
            if self.provenance:
                out.append(
                    f"        # task {i}: {comment(task.name)}: the threads released at k join D{i}"
                )
            out.append(f"        while H{i} and H{i}[0][0] <= k:")
            out.append(f"            w, t = heappop(H{i})")
            out.append("            if S[WAKE[t]] == w:")
            out.append(f"                D{i}.add(t)")
            out.append("")
            out.append(f"    def task{i}(k):")
            if self.provenance:
                out.append(
                    f"        # task {i}: {comment(task.name)}: its released threads react, "
                    "in thread order"
                )
            out.append(f"        release{i}(k)")
            out.append(f"        if D{i}:")
            out.append(f"            for t in sorted(D{i}):")
            out.append("                wk = WAKE[t]")
            out.append("                if k >= S[wk]:")
            out.append("                    REACT[t](k)")
            out.append("                    w = S[wk]")
            out.append(f"                    if w < {NEVER}:")
            out.append(f"                        heappush(H{i}, (w, t))")
            out.append(f"            D{i}.clear()")
            out.append(f"        while H{i} and S[WAKE[H{i}[0][1]]] != H{i}[0][0]:")
            out.append(f"            heappop(H{i})")
            out.append(f"        S[{self.task_wake[i]}] = H{i}[0][0] if H{i} else {NEVER}")
        out.append("")
        out.append("    return {")
        out.append("        'react': [" + ", ".join(f"react_T{t.id}" for t in prog.threads) + "],")
        out.append("        'start': [" + ", ".join(f"start_T{t.id}" for t in prog.threads) + "],")
        out.append(
            "        'tasks': [" + ", ".join(f"task{t.id}" for t in self.mapping.tasks) + "],"
        )
        out.append(
            "        'release': [" + ", ".join(f"release{t.id}" for t in self.mapping.tasks) + "],"
        )
        out.append("    }")
        return out

    def simulate(self) -> list[str]:
        """The tick loop (docs/language.md §9.3) against the simulator's HAL, for this mapping. An
        idle tick (no thread due) costs a comparison and the plant step."""
        prog = self.prog
        tasks = self.mapping.tasks
        parallel = self.mapping.kind in ("multi", "explicit") and self.mapping.processors > 1
        out = [
            "def simulate(prog, m, ticks, rec=None):",
            '    """Run up to `ticks` ticks against machine m; stop when the program has',
            '    finished (its first thread ended). Returns the number of ticks run."""',
            "    S = prog.S",
            "    commit = prog.commit",
            "    fault = prog.fault",
            "    rp = m.read_position",
            "    ps = m.position_status",
            "    rt = m.read_touch",
            "    wa = m.write_actuator",
            "    ast = m.actuator_status",
            "    step = m.step",
            "    recording = rec is not None",
        ]
        for task in tasks:
            out.append(f"    R{task.id}, L{task.id}, E{task.id} = prog.Q[{task.id}]")
            out.append(f"    task{task.id} = prog.tasks[{task.id}]")
            out.append(f"    release{task.id} = prog.release[{task.id}]")
            out.append(f"    D{task.id} = prog.D[{task.id}]")
        # devices: their bindings and the threads using them
        devices: dict[str, list[Any]] = {}
        for h in prog.hal:
            devices.setdefault(h.device, []).append(h)
        hal_index = {id(h): i for i, h in enumerate(prog.hal)}
        acts = [h for h in prog.hal if h.symbol == "std.Actuator"]
        for i, h in enumerate(acts):
            out.append(f"    u{i} = S[{h.slot}]")
            out.append(f"    wa({h.channel}, u{i})")
        dev_names = list(devices)
        out.append(f"    ST = [0] * {max(1, len(dev_names))}  # the last status of each device")

        def publish(h: Any, ind: str) -> list[str]:
            note = f"  # {comment(h.device + '.' + h.field)}" if self.provenance else ""
            if h.symbol == "std.PositionSensor":
                return [f"{ind}S[{h.slot}] = rp({h.channel}){note}"]
            return []

        def publish_device(hs: list[Any], ind: str) -> list[str]:
            lines: list[str] = []
            for h in hs:
                lines += publish(h, ind)
            touch = [h for h in hs if h.symbol == "std.LRSensor"]
            if touch:
                left = next((h for h in touch if h.field == "left"), None)
                right = next((h for h in touch if h.field == "right"), None)
                lhs = f"S[{left.slot}]" if left else "_"
                rhs = f"S[{right.slot}]" if right else "_"
                note = f"  # {comment(touch[0].device)}" if self.provenance else ""
                lines.append(f"{ind}{lhs}, {rhs} = rt({touch[0].channel}){note}")
            return lines

        def status(j: int, hs: list[Any], ind: str) -> list[str]:
            h = hs[0]
            call = {"std.PositionSensor": "ps", "std.Actuator": "ast"}.get(h.symbol)
            if call is None:
                return []
            keep = [f"{ind}    S[{h.status}] = st  # for the actions reading it"]
            if h.status < 0:
                keep = []
            return [
                f"{ind}st = {call}({h.channel})",
                f"{ind}if st != ST[{j}]:",
                f"{ind}    ST[{j}] = st",
                *keep,
                f"{ind}    if st:",
                f"{ind}        fault(k, {hal_index[id(h)]}, st)",
            ]

        pubs: list[int] = []
        uses: dict[int, list[int]] = {t.id: [] for t in prog.threads}
        for j, d in enumerate(dev_names):
            hs = devices[d]
            body = publish_device(hs, "        ") + status(j, hs, "        ")
            if not body:
                continue
            pubs.append(j)
            for t in hs[0].readers:
                uses[t].append(j)
            out.append("")
            out.append(f"    def publish{j}(k):")
            if self.provenance:
                out.append(f"        # {comment(d)}")
            out += body
        if pubs:
            out.append("")
            out.append("    PUBLISH = {" + ", ".join(f"{j}: publish{j}" for j in pubs) + "}")
            out.append(
                "    USES = ("
                + "".join("(" + "".join(f"{j}, " for j in uses[t.id]) + "), " for t in prog.threads)
                + ")  # the devices each thread reads"
            )
            out.append("    WAKE = (" + "".join(f"{t.wake}, " for t in prog.threads) + ")")
            out.append("    PUB = set()  # the devices to publish at this tick")
        out.append("    halt = prog.halt  # the safe stop: commands 0 from step 5 of this tick")
        out.append("    last = prog.halt + prog.hold")
        if parallel:
            out.append("    barrier = prog.barrier_for(m)")
        out.append("    k = -1")
        out.append("    try:")
        out.append("        for k in range(ticks):")
        b = "            "

        any_due = " or ".join(f"k >= S[{t.wake}]" for t in tasks)
        out.append(f"{b}if recording:  # a trace sees the sensors at every tick")
        rec_lines: list[str] = []
        for hs in devices.values():
            rec_lines += publish_device(hs, b + "    ")
        out += rec_lines or [f"{b}    pass"]
        out.append(f"{b}if {any_due}:")
        c = b + "    "
        out.append(f"{c}# 1. the threads released at k, and the devices they use publish")
        out.append(f"{c}#    (sensors at t_k), in device order")
        for task in tasks:
            out.append(f"{c}if k >= S[{task.wake}]:")
            out.append(f"{c}    release{task.id}(k)")
        if pubs:
            for task in tasks:
                out.append(f"{c}for t in D{task.id}:")
                out.append(f"{c}    if USES[t] and k >= S[WAKE[t]]:")
                out.append(f"{c}        PUB.update(USES[t])")
            out.append(f"{c}if PUB:")
            out.append(f"{c}    for j in sorted(PUB):")
            out.append(f"{c}        PUBLISH[j](k)")
            out.append(f"{c}    PUB.clear()")
        out.append(f"{c}# 2.-3. event sources fire, the threads that are due react")
        if parallel:
            grids = sorted({(t.period, t.phase % t.period) for t in tasks if t.processor > 0})
            if any(p == 1 for p, _ph in grids) or not grids:
                sync = "True"
            else:
                sync = " or ".join(f"k % {p} == {ph}" for p, ph in grids)
            own = [t for t in tasks if t.processor == 0]
            out.append(f"{c}if {sync}:  # a task of another processor is released at k")
            out.append(f"{c}    prog.k = k")
            out.append(f"{c}    barrier.wait()  # release the other processors for tick k")
            for task in own:
                out.append(f"{c}    if k >= S[{task.wake}]:")
                out.append(f"{c}        task{task.id}(k)")
            out.append(f"{c}    barrier.wait()  # every processor has reacted")
            if sync != "True":
                out.append(f"{c}else:")
                for task in own:
                    out.append(f"{c}    if k >= S[{task.wake}]:")
                    out.append(f"{c}        task{task.id}(k)")
                if not own:
                    out.append(f"{c}    pass")
        else:
            for task in tasks:
                cond = f"k >= S[{task.wake}]"
                if task.period > 1:
                    cond += f" and k % {task.period} == {task.phase % task.period}"
                out.append(f"{c}if {cond}:")
                out.append(f"{c}    task{task.id}(k)")
        out.append(f"{c}# 4. commit: the values written become visible to every thread")
        queues = " or ".join(f"R{t.id} or L{t.id} or E{t.id}" for t in tasks)
        # an actuator whose slot no statement assigns (its writers write shadows) changes
        # only in a commit: it is compared only after one
        direct = directly_assigned(prog)
        at_commit = [(i, h) for i, h in enumerate(acts) if h.slot not in direct]
        every = [(i, h) for i, h in enumerate(acts) if h.slot in direct]
        if at_commit:
            out.append(f"{c}committed = False")
        out.append(f"{c}if {queues}:")
        out.append(f"{c}    commit(k)")
        if at_commit:
            out.append(f"{c}    committed = True")
        out.append(f"{c}    if prog.halt != halt:  # the program's flow ended with an error")
        out.append(f"{c}        halt = prog.halt")
        out.append(f"{c}        last = halt + prog.hold")
        out.append(f"{c}# 5. the plant reads the committed actuator values (held)")
        if acts:
            out.append(f"{c}if k < halt:")

        def compare(i: int, h: Any, ind: str) -> None:
            note = f"  # {comment(h.device + '.' + h.field)}" if self.provenance else ""
            out.append(f"{ind}if S[{h.slot}] != u{i}:{note}")
            out.append(f"{ind}    u{i} = S[{h.slot}]")
            out.append(f"{ind}    wa({h.channel}, u{i})")

        for i, h in every:
            compare(i, h, c + "    ")
        if at_commit:
            out.append(f"{c}    if committed:  # the actuators written through shadows")
            for i, h in at_commit:
                compare(i, h, c + "        ")
        out.append(f"{c}if S[{prog.threads[prog.root].status}] >= 2 and halt == {NEVER}:")
        out.append(f"{c}    if recording:")
        out.append(f"{c}        rec(k)")
        out.append(f"{c}    step()")
        out.append(f"{c}    break")
        out.append(f"{b}if k >= halt:  # the safe stop: every actuator at zero, for the hold")
        out.append(f"{b}    if k == halt:")
        for i, h in enumerate(acts):
            out.append(f"{b}        u{i} = 0.0")
            out.append(f"{b}        wa({h.channel}, 0.0)")
        if not acts:
            out.append(f"{b}        pass")
        out.append(f"{b}    if k >= last:")
        out.append(f"{b}        if recording:")
        out.append(f"{b}            rec(k)")
        out.append(f"{b}        step()")
        out.append(f"{b}        break")
        out.append(f"{b}if recording:")
        out.append(f"{b}    rec(k)")
        out.append(f"{b}# the plant advances from t_k to t_k+1 (zero-order hold)")
        out.append(f"{b}step()")
        out.append("    finally:")
        out.append("        prog.finish()")
        out.append("    return k + 1")
        return out


def emit_python(prog: SeqProgram, mapping: Any, provenance: bool = True) -> str:
    em = PythonEmitter(prog, mapping, provenance)
    em.prepare()
    return em.module()


def _prepare(self: PythonEmitter) -> None:
    """Which thread each function belongs to (requests, logs and events go to the
    queues of its task), and a wake slot per task (appended after the IR's slots)."""
    prog = self.prog
    owner: dict[str, int] = {}
    for t in prog.threads:
        owner[f"react_T{t.id}"] = t.id
        owner[f"start_T{t.id}"] = t.id
    # scope functions: the thread is recorded in the scope's pc slots
    for name in prog.functions:
        if name in owner:
            continue
        owner[name] = prog.functions[name].thread
    self.function_owner = owner
    self.task_wake = {task.id: task.wake for task in self.mapping.tasks}


def _records(name: str, rows: list[Row], notes: list[str] | None = None) -> list[str]:
    """A table as the runtime reads it: each record a dict of the row's fields."""
    out = [f"{name} = ["]
    for k, d in enumerate(rows):
        out.append(f"    {d.fields!r},{notes[k] if notes else ''}")
    out.append("]")
    return out


PythonEmitter.prepare = _prepare  # type: ignore[attr-defined]
