"""The C back end (`map2c`): a mapped sequential program → C99 sources.

Reads only the IR (`codegen.ir.seq`, the task table of `codegen.ir.map`): the program's
state becomes typed arrays (no heap), every IR function a C function (no recursion: the
IR's call graph is acyclic), the tables the runtime needs (threads, blocks, parts,
commit entries, HAL bindings, error and event sites, tasks) const arrays. The runtime
(runtime/dualflow_rt.c) does the rest from the tables, as the Python runtime does.

Expressions are evaluated exactly as blocks/_expr.py defines them. A checked operation
(32-bit INTEGER arithmetic, DIV, MOD, REAL division, SQRT, LN, TRUNC, ABS, array index,
subrange store) is computed into a temporary in evaluation order and, when it fails,
sets the error local of the innermost `Attempt` and jumps to its handler, so that the
first failing operation wins, as in Python; everything else is plain C.

No user text reaches the code except inside comments (`comment`: no `*/`, no line
breaks, printable ASCII) and string literals (`c_string`: octal escapes, no trigraphs);
every identifier is generated (`f_react_S9`, `P->r[12]`, `v_Hold_x_0`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from ..._common import NEVER, CodegenError, Scalar, ref_text
from ...ir.seq import (
    CONTROL,
    CONTROL_ROLES,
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
    Function,
    Goto,
    If,
    Leave,
    LLocal,
    Local,
    Log,
    LSlot,
    LValue,
    Now,
    Prim,
    Raise,
    Request,
    Return,
    Select,
    SeqProgram,
    Slot,
    SlotDecl,
    Stay,
    Stmt,
    Table,
    Tick,
    Un,
    stmt_locals,
    walk,
)
from .. import cfun
from ..names import ident, local_names
from ..tables import Row, Tables, directly_assigned, thread_tasks
from ..tables import tables as declaration_tables
from . import _cprims, _prims

# C scalar types of values: d double, i int32_t (INTEGER, enumeration data), l int64_t
# (control: ticks, pcs, sites), b bool, c uint8_t (CHAR), s string
CTYPE = {"d": "double", "i": "int32_t", "l": "int64_t", "b": "bool", "c": "uint8_t"}
ARRAY = {"d": "r", "i": "i", "l": "l", "b": "b", "c": "c", "s": "s"}
KIND_CODE = {"d": 0, "i": 1, "l": 2, "b": 3, "c": 4, "s": 5}
REQUEST_NAMES = {
    "fork": "DF_REQ_FORK",
    "start": "DF_REQ_START",
    "abort": "DF_REQ_ABORT",
    "end": "DF_REQ_END",
    "forward": "DF_REQ_FORWARD",
}
THREAD_KINDS = {"device": 0, "flow": 1, "path": 2}
# threads per release group of a task's scan; a task of fewer than two groups' threads
# scans them one by one (docs/codegen_c.md, "Release groups")
GROUP = 16


def comment(text: str) -> str:
    """User-derived text, safe inside a C block comment: printable ASCII on one line,
    no comment delimiters, no trigraphs, no line splicing."""
    if text.isascii() and text.isprintable():  # printable ASCII: nothing to replace
        clean = text
    else:
        clean = "".join(ch if " " <= ch <= "~" else "?" for ch in text)
    clean = clean.replace("\\", "/")
    while "*/" in clean or "/*" in clean or "??" in clean:
        clean = clean.replace("*/", "* /").replace("/*", "/ *").replace("??", "?-?")
    clean = clean[:160]
    return clean[:-1] + "-" if clean.endswith(("/", "?")) else clean


def c_string(text: str) -> str:
    """A C string literal holding `text` (encoded as UTF-8, every byte outside plain
    printable ASCII, and `"`, `\\`, `?`, as an octal escape)."""
    out = ['"']
    for byte in text.encode("utf-8"):
        ch = chr(byte)
        if " " <= ch <= "~" and ch not in '"\\?':
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    out.append('"')
    return "".join(out)


def c_real(v: float) -> str:
    v = float(v)
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    text = repr(v)  # the shortest decimal that reads back to the same double
    if "e" not in text and "." not in text:
        text += ".0"
    return f"({text})" if text.startswith("-") else text


def c_int(v: int, ty: str = "i") -> str:
    v = int(v)
    if ty == "l" or not -(2**31) <= v < 2**31:
        return f"INT64_C({v})" if v >= 0 else f"(-INT64_C({-v}))"
    if v == -(2**31):
        return "INT32_MIN"
    return str(v) if v >= 0 else f"({v})"


def slot_type(s: SlotDecl) -> str:
    k = s.scalar.kind
    if k == "REAL":
        return "d"
    if k == "BOOLEAN":
        return "b"
    if k == "CHAR":
        return "c"
    if k == "STRING":
        return "s"
    if k == "INTEGER" and s.role in CONTROL_ROLES:
        return "l"
    return "i"  # INTEGER data, enumerations


def scalar_type(sc: Scalar) -> str:
    return {"REAL": "d", "BOOLEAN": "b", "CHAR": "c", "STRING": "s"}.get(sc.kind, "i")


@dataclass
class _Fn:
    """What the emitter knows while it writes one function."""

    name: str
    thread: int
    task: int
    locals: dict[str, str]  # IR local -> C type code
    cnames: dict[str, str]  # IR local -> C identifier
    temps: list[tuple[str, str]] = field(default_factory=list)
    attempts: list[list[Any]] = field(default_factory=list)  # [error C name, label, used]
    dispatch: list[tuple[str, str, str, int]] = field(
        default_factory=list
    )  # (pc var, result, end label, pc slot)
    labels: int = 0
    returns: str = "int64_t"
    ref: str = ""  # the source reference the last provenance comment named

    def temp(self, ty: str) -> str:
        name = f"t{len(self.temps)}"
        self.temps.append((name, ty))
        return name

    def label(self, prefix: str) -> str:
        self.labels += 1
        return f"{prefix}{self.labels}"


class CEmitter:
    def __init__(self, seq: SeqProgram, mapping: Any, provenance: bool = True) -> None:
        self.seq = seq
        self.mapping = mapping
        self.provenance = provenance
        self.thread_task = thread_tasks(mapping)
        # typed arrays: IR slot -> (type code, index in its array)
        self.layout: list[tuple[str, int]] = []
        counts = dict.fromkeys(ARRAY, 0)
        self.str_off: list[int] = [0]
        for s in seq.slots:
            ty = slot_type(s)
            self.layout.append((ty, counts[ty]))
            counts[ty] += 1
            if ty == "s":
                self.str_off.append(self.str_off[-1] + s.scalar.capacity + 1)
        # the release groups of a task's scan (docs/codegen_c.md, "Release groups"): a
        # task of many threads tests a group's earliest wake-up before its threads'; the
        # group minima and the task's flag "a wake-up came from the runtime" are control
        # slots after the program's
        self.groups: dict[int, tuple[int, list[tuple[int, list[int]]]]] = {}
        for task in mapping.tasks:
            ths = list(task.threads)
            if len(ths) < 2 * GROUP:
                continue
            flag = counts["l"]
            counts["l"] += 1
            gs: list[tuple[int, list[int]]] = []
            for j in range(0, len(ths), GROUP):
                gs.append((counts["l"], ths[j : j + GROUP]))
                counts["l"] += 1
            self.groups[task.id] = (flag, gs)
        self.counts = counts
        self.fnames = {name: "f_" + ident(name) for name in seq.functions}
        if len(set(self.fnames.values())) != len(self.fnames):
            raise CodegenError("two IR functions map to one C name")
        self.qcap = self._queue_capacity()

    # ---- helpers -----------------------------------------------------------------------

    def slot(self, index: int) -> str:
        ty, i = self.layout[index]
        return f"P->{ARRAY[ty]}[{i}]"

    def note(self, index: int) -> str:
        return f" /* {comment(self.seq.slots[index].name)} */" if self.provenance else ""

    def _queue_capacity(self) -> int:
        n = sum(
            1
            for f in self.seq.functions.values()
            for s in walk(f.body)
            if isinstance(s, Log | Request | EventMark)
        )
        return 4 * n + 64

    # ---- types of expressions ----------------------------------------------------------

    def ty(self, e: Expr, fn: _Fn) -> str:
        if isinstance(e, Const):
            k = e.scalar.kind
            if k == "INTEGER":
                return "i" if -(2**31) <= int(e.value) < 2**31 else "l"
            return scalar_type(e.scalar)
        if isinstance(e, Slot):
            return self.layout[e.index][0]
        if isinstance(e, Local):
            got = fn.locals.get(e.name)
            if got is None:
                raise CodegenError(f"the local {e.name!r} of {fn.name} is not declared")
            return got
        if isinstance(e, Tick):
            return "l"
        if isinstance(e, Now):
            return "d"
        if isinstance(e, Table):
            return self.layout[self.seq.tables[e.table][0]][0]
        if isinstance(e, CheckIndex):
            return "l"
        if isinstance(e, Select):
            a, b = self.ty(e.a, fn), self.ty(e.b, fn)
            return "l" if "l" in (a, b) else a
        if isinstance(e, Un):
            if e.op == "not":
                return "b"
            if e.kind == "INTEGER":
                return "i" if e.site >= 0 else self.ty(e.arg, fn)
            return "d"
        if isinstance(e, Bin):
            if e.op in ("eq", "ne", "lt", "le", "gt", "ge", "and", "or"):
                return "b"
            if e.op == "rdiv" or e.kind == "REAL":
                return "d"
            if e.site >= 0:
                return "i"
            a, b = self.ty(e.a, fn), self.ty(e.b, fn)
            return "l" if "l" in (a, b) or e.kind == "INTEGER" else a
        if isinstance(e, Call):
            if e.func in ("MIN", "MAX", "LIMIT") and e.kind not in ("REAL", "INTEGER"):
                return self.ty(e.args[0], fn)
            return {"REAL": "d", "INTEGER": "i", "BOOLEAN": "b", "CHAR": "c"}.get(e.kind, "i")
        raise TypeError(e)

    def local_types(self, f: Function) -> dict[str, str]:
        """The C types of a function's params and locals, from the IR's declarations:
        params and CONTROL locals int64_t, data locals their leaf's type."""
        out: dict[str, str] = dict.fromkeys(f.params, "l")
        for name, sc in f.locals.items():
            out[name] = "l" if sc == CONTROL else scalar_type(sc)
        return out

    # ---- expressions -------------------------------------------------------------------

    def fail(self, fn: _Fn, site: int, out: list[str], ind: str) -> None:
        if fn.attempts:
            err, label, _used = fn.attempts[-1]
            fn.attempts[-1][2] = True
            out.append(f"{ind}{{ {err} = {site}; goto {label}; }}")
        else:
            default = "0" if fn.returns != "void" else ""
            out.append(
                f"{ind}{{ df_unchecked(P, {site}); return {default}; }}".replace(
                    "return ;", "return;"
                )
            )

    def cast(self, code: str, src: str, dst: str) -> str:
        if src == dst or dst == "s":
            return code
        if dst == "b":
            return code if src == "b" else f"({code} != 0)"
        if dst == "d":
            return f"(double){code}" if src != "d" else code
        if src == "d":
            raise CodegenError("a REAL value where an integer is expected")
        if (src, dst) in (("i", "l"), ("c", "l"), ("c", "i"), ("b", "l"), ("b", "i")):
            return code  # widening
        return f"({CTYPE[dst]}){code}"

    def pure(self, e: Expr) -> bool:
        """No checked operation inside (it can be written as one C expression)."""
        if isinstance(e, Const | Slot | Local | Tick | Now):
            return True
        if isinstance(e, Table | CheckIndex):
            return False
        if isinstance(e, Select):
            return self.pure(e.cond) and self.pure(e.a) and self.pure(e.b)
        if isinstance(e, Un):
            return e.site < 0 and self.pure(e.arg)
        if isinstance(e, Bin):
            if e.site >= 0 or e.op in ("rdiv", "idiv", "imod"):
                return False
            return self.pure(e.a) and self.pure(e.b)
        if isinstance(e, Call):
            if e.site >= 0 or e.func in ("SQRT", "LN", "TRUNC"):
                return False
            return all(self.pure(a) for a in e.args)
        raise TypeError(e)

    def ex(self, e: Expr, fn: _Fn, out: list[str], ind: str) -> tuple[str, str]:
        """C code of `e` and its type; checked operations are computed into temporaries
        (statements appended to `out`, in evaluation order)."""
        ty = self.ty(e, fn)
        if isinstance(e, Const):
            k = e.scalar.kind
            if k == "REAL":
                return c_real(e.value), "d"
            if k == "BOOLEAN":
                return ("true" if e.value else "false"), "b"
            if k == "STRING":
                return c_string(str(e.value)), "s"
            if k == "CHAR":
                return f"(uint8_t){int(e.value)}", "c"
            return c_int(int(e.value), ty), ty
        if isinstance(e, Slot):
            if ty == "s":
                return f"(P->s + {self.str_off[self.layout[e.index][1]]})", "s"
            return self.slot(e.index), ty
        if isinstance(e, Local):
            return fn.cnames[e.name], ty
        if isinstance(e, Tick):
            return "k", "l"
        if isinstance(e, Now):
            return f"((double)k * {c_real(self.seq.tick)})", "d"
        if isinstance(e, CheckIndex | Table):
            idx, ity = self.ex(e.index, fn, out, ind)
            t = fn.temp("l")
            out.append(f"{ind}{t} = {idx};")
            out.append(f"{ind}if (!(0 <= {t} && {t} < {e.length}))")
            self.fail(fn, e.site, out, ind + "    ")
            del ity
            if isinstance(e, CheckIndex):
                return t, "l"
            slots = self.seq.tables[e.table]
            arr = ARRAY[self.layout[slots[0]][0]]
            if any(ARRAY[self.layout[s][0]] != arr for s in slots):
                raise CodegenError("an array of mixed leaf types")
            if arr == "s":
                raise CodegenError("the C back end cannot index an array of STRING at run time")
            return f"P->{arr}[TB{e.table}[{t}]]", ty
        if isinstance(e, Select):
            if self.pure(e.a) and self.pure(e.b):
                c, _ = self.ex(e.cond, fn, out, ind)
                a, at = self.ex(e.a, fn, out, ind)
                b, bt = self.ex(e.b, fn, out, ind)
                return f"({c} ? {self.cast(a, at, ty)} : {self.cast(b, bt, ty)})", ty
            c, _ = self.ex(e.cond, fn, out, ind)
            t = fn.temp(ty)
            out.append(f"{ind}if ({c}) {{")
            a, at = self.ex(e.a, fn, out, ind + "    ")
            out.append(f"{ind}    {t} = {self.cast(a, at, ty)};")
            out.append(f"{ind}}} else {{")
            b, bt = self.ex(e.b, fn, out, ind + "    ")
            out.append(f"{ind}    {t} = {self.cast(b, bt, ty)};")
            out.append(f"{ind}}}")
            return t, ty
        if isinstance(e, Un):
            a, at = self.ex(e.arg, fn, out, ind)
            if e.op == "not":
                return f"(!{a})", "b"
            if e.kind == "INTEGER" and e.site >= 0:
                t = fn.temp("i")
                out.append(f"{ind}if (!df_neg_i32(&{t}, {self.cast(a, at, 'i')}))")
                self.fail(fn, e.site, out, ind + "    ")
                return t, "i"
            return f"(-{a})", ty
        if isinstance(e, Bin):
            return self.binary(e, ty, fn, out, ind)
        if isinstance(e, Call):
            return self.call(e, ty, fn, out, ind)
        raise TypeError(e)

    def binary(self, e: Bin, ty: str, fn: _Fn, out: list[str], ind: str) -> tuple[str, str]:
        op = e.op
        if op in ("and", "or"):
            a, _ = self.ex(e.a, fn, out, ind)
            if self.pure(e.b):
                b, _ = self.ex(e.b, fn, out, ind)
                return f"({a} {'&&' if op == 'and' else '||'} {b})", "b"
            t = fn.temp("b")
            out.append(f"{ind}{t} = {a};")
            out.append(f"{ind}if ({'' if op == 'and' else '!'}{t}) {{")
            b, _ = self.ex(e.b, fn, out, ind + "    ")
            out.append(f"{ind}    {t} = {b};")
            out.append(f"{ind}}}")
            return t, "b"
        a, at = self.ex(e.a, fn, out, ind)
        b, bt = self.ex(e.b, fn, out, ind)
        rel = {"eq": "==", "ne": "!=", "lt": "<", "le": "<=", "gt": ">", "ge": ">="}
        if op in rel:
            if at == "s" or bt == "s":
                return f"(strcmp({a}, {b}) {rel[op]} 0)", "b"
            return f"({a} {rel[op]} {b})", "b"
        if op == "rdiv":
            t = fn.temp("d")
            out.append(
                f"{ind}if (!df_rdiv(&{t}, {self.cast(a, at, 'd')}, {self.cast(b, bt, 'd')}))"
            )
            self.fail(fn, e.site, out, ind + "    ")
            return t, "d"
        sym = {"add": "+", "sub": "-", "mul": "*", "idiv": "/", "imod": "%"}[op]
        if e.kind == "REAL":
            return f"({a} {sym} {b})", "d"
        if e.site >= 0:
            helper = {"add": "add", "sub": "sub", "mul": "mul", "idiv": "div", "imod": "mod"}[op]
            t = fn.temp("i")
            out.append(
                f"{ind}if (!df_{helper}_i32(&{t}, {self.cast(a, at, 'i')}, "
                f"{self.cast(b, bt, 'i')}))"
            )
            self.fail(fn, e.site, out, ind + "    ")
            return t, "i"
        # unchecked integer arithmetic (control: ticks, table indices) in 64 bits
        return f"({self.cast(a, at, 'l')} {sym} {self.cast(b, bt, 'l')})", "l"

    def call(self, e: Call, ty: str, fn: _Fn, out: list[str], ind: str) -> tuple[str, str]:
        args = [self.ex(x, fn, out, ind) for x in e.args]
        f = e.func
        a0, t0 = args[0]
        if f == "ABS":
            if e.kind == "INTEGER":
                t = fn.temp("i")
                out.append(f"{ind}if (!df_abs_i32(&{t}, {self.cast(a0, t0, 'i')}))")
                self.fail(fn, e.site, out, ind + "    ")
                return t, "i"
            return f"fabs({a0})", "d"
        if f in ("SQRT", "LN"):
            t = fn.temp("d")
            out.append(
                f"{ind}if (!df_{'sqrt' if f == 'SQRT' else 'ln'}(&{t}, {self.cast(a0, t0, 'd')}))"
            )
            self.fail(fn, e.site, out, ind + "    ")
            return t, "d"
        if f in ("SIN", "COS", "TAN", "EXP"):
            return f"{f.lower()}({self.cast(a0, t0, 'd')})", "d"
        if f == "ATAN2":
            return f"atan2({self.cast(a0, t0, 'd')}, {self.cast(args[1][0], args[1][1], 'd')})", "d"
        if f == "FLOAT":
            return f"(double){a0}", "d"
        if f == "TRUNC":
            t = fn.temp("i")
            out.append(f"{ind}if (!df_trunc(&{t}, {self.cast(a0, t0, 'd')}))")
            self.fail(fn, e.site, out, ind + "    ")
            return t, "i"
        if f in ("MIN", "MAX", "LIMIT"):
            # operands are evaluated once each, into temporaries
            vals = []
            for code, vt in args:
                t = fn.temp(ty)
                out.append(f"{ind}{t} = {self.cast(code, vt, ty)};")
                vals.append(t)
            if f == "MIN":
                a, b = vals
                return f"({b} < {a} ? {b} : {a})", ty
            if f == "MAX":
                a, b = vals
                return f"({b} > {a} ? {b} : {a})", ty
            x, lo, hi = vals
            m = fn.temp(ty)
            out.append(f"{ind}{m} = {lo} > {x} ? {lo} : {x};")
            return f"({hi} < {m} ? {hi} : {m})", ty
        raise CodegenError(f"the C back end has no function {f}")

    # ---- statements --------------------------------------------------------------------

    def stmts(self, body: list[Stmt], fn: _Fn, out: list[str], ind: str) -> None:
        for s in body:
            if self.provenance and ref_text(s.ref) != fn.ref:
                # the statement's diagram element, when not the one named last
                # (docs/codegen.md, source locations)
                fn.ref = ref_text(s.ref)
                out.append(f"{ind}/* {comment(fn.ref)} */")
            self.stmt(s, fn, out, ind)

    def store(self, dst: LValue, code: str, ty: str, fn: _Fn, out: list[str], ind: str) -> None:
        if isinstance(dst, LSlot):
            dty, i = self.layout[dst.index]
            if dty == "s":
                off = self.str_off[i]
                cap = self.str_off[i + 1] - off
                out.append(f"{ind}df_str_set(P->s + {off}, {cap}, {code});{self.note(dst.index)}")
                return
            out.append(
                f"{ind}{self.slot(dst.index)} = {self.cast(code, ty, dty)};{self.note(dst.index)}"
            )
        elif isinstance(dst, LLocal):
            lty = fn.locals[dst.name]
            out.append(f"{ind}{fn.cnames[dst.name]} = {self.cast(code, ty, lty)};")
        else:
            idx, _ = self.ex(dst.index, fn, out, ind)
            t = fn.temp("l")
            out.append(f"{ind}{t} = {idx};")
            out.append(f"{ind}if (!(0 <= {t} && {t} < {dst.length}))")
            self.fail(fn, dst.site, out, ind + "    ")
            slots = self.seq.tables[dst.table]
            dty = self.layout[slots[0]][0]
            out.append(f"{ind}P->{ARRAY[dty]}[TB{dst.table}[{t}]] = {self.cast(code, ty, dty)};")

    def stmt(self, s: Stmt, fn: _Fn, out: list[str], ind: str) -> None:
        seq = self.seq
        if isinstance(s, Assign):
            code, ty = self.ex(s.value, fn, out, ind)
            if s.check is not None and s.check.checked:
                t = fn.temp(ty)
                out.append(f"{ind}{t} = {code};")
                lo, hi = _bound(s.check, s.check.low, ty), _bound(s.check, s.check.high, ty)
                out.append(f"{ind}if (!({lo} <= {t} && {t} <= {hi}))")
                self.fail(fn, s.site, out, ind + "    ")
                code = t
            self.store(s.dst, code, ty, fn, out, ind)
        elif isinstance(s, If):
            cond, _ = self.ex(s.cond, fn, out, ind)
            out.append(f"{ind}if ({cond}) {{")
            self.stmts(s.then, fn, out, ind + "    ")
            if s.orelse:
                out.append(f"{ind}}} else {{")
                self.stmts(s.orelse, fn, out, ind + "    ")
            out.append(f"{ind}}}")
        elif isinstance(s, Prim):
            self.prim(s, fn, out, ind)
        elif isinstance(s, Attempt):
            handler = fn.label("H")
            after = fn.label("A")
            err = fn.cnames[s.error]
            fn.attempts.append([err, handler, False])
            body: list[str] = []
            self.stmts(s.body, fn, body, ind + "    ")
            used = fn.attempts.pop()[2]
            if not used:
                out.append(f"{ind}/* attempt (nothing here can fail) */")
                out.append(f"{ind}{{")
                out += body
                out.append(f"{ind}}}")
                return
            out.append(f"{ind}/* attempt: a failing operation goes to {handler} */")
            out.append(f"{ind}{{")
            out += body
            out.append(f"{ind}}}")
            out.append(f"{ind}goto {after};")
            out.append(f"{handler}:")
            out.append(f"{ind}{{")
            self.stmts(s.handler, fn, out, ind + "    ")
            out.append(f"{ind}}}")
            out.append(f"{after}:;")
        elif isinstance(s, Raise):
            self.fail(fn, s.site, out, ind)
        elif isinstance(s, Log):
            task = self.thread_task[seq.commit[s.entry].thread]
            out.append(f"{ind}df_log(P, {task}, {s.entry});")
        elif isinstance(s, Request):
            args = [self.cast(*self.ex(a, fn, out, ind), "l") for a in s.args]
            while len(args) < 2:
                args.append("0")
            out.append(
                f"{ind}df_request(P, {fn.task}, {fn.thread}, {REQUEST_NAMES[s.kind]}, "
                f"{args[0]}, {args[1]});"
            )
        elif isinstance(s, EventMark):
            note = ""
            if self.provenance:
                ev = seq.events[s.event]
                note = f" /* {comment(ev.element + '.' + ev.port)} */"
            out.append(f"{ind}df_event(P, {fn.task}, {s.event});{note}")
        elif isinstance(s, Return):
            code, ty = self.ex(s.value, fn, out, ind)
            out.append(f"{ind}return {self.cast(code, ty, 'l')};")
        elif isinstance(s, CallStmt):
            callee = self.seq.functions.get(s.function)
            if callee is None:
                raise CodegenError(f"call of an unknown function {s.function}")
            args = [self.cast(*self.ex(a, fn, out, ind), "l") for a in s.args]
            call = f"{self.fnames[s.function]}(P{''.join(', ' + a for a in args)})"
            if s.dst:
                out.append(f"{ind}{fn.cnames[s.dst]} = {self.cast(call, 'l', fn.locals[s.dst])};")
            else:
                out.append(f"{ind}(void){call};")
        elif isinstance(s, Dispatch):
            pcv = fn.temp("l")
            end = fn.label("D")
            res = fn.cnames[s.result]
            fn.dispatch.append((pcv, res, end, s.pc))
            out.append(f"{ind}{pcv} = {self.slot(s.pc)};{self.note(s.pc)}")
            out.append(f"{ind}for (;;) {{")
            out.append(f"{ind}    switch ({pcv}) {{")
            for pc, label, body in s.cases:
                note = f" /* {comment(label)} */" if self.provenance else ""
                out.append(f"{ind}    case {pc}:{note}")
                self.stmts(body, fn, out, ind + "        ")
                out.append(
                    f"{ind}        df_unchecked(P, -1); /* internal: pc {pc} fell through */"
                )
                out.append(f"{ind}        {res} = 0;")
                out.append(f"{ind}        goto {end};")
            out.append(f"{ind}    default:")
            out.append(f"{ind}        {res} = 0;")
            out.append(f"{ind}        goto {end};")
            out.append(f"{ind}    }}")
            out.append(f"{ind}}}")
            out.append(f"{end}:;")
            fn.dispatch.pop()
        elif isinstance(s, Goto):
            pcv, _res, _end, _slot = fn.dispatch[-1]
            out.append(f"{ind}{pcv} = {s.pc};")
            out.append(f"{ind}continue;")
        elif isinstance(s, Stay):
            _pcv, res, end, slot = fn.dispatch[-1]
            out.append(f"{ind}{self.slot(slot)} = {s.pc};")
            out.append(f"{ind}{res} = 0;")
            out.append(f"{ind}goto {end};")
        elif isinstance(s, Leave):
            _pcv, res, end, slot = fn.dispatch[-1]
            code, ty = self.ex(s.code, fn, out, ind)
            out.append(f"{ind}{self.slot(slot)} = 0;")
            out.append(f"{ind}{res} = {self.cast(code, ty, 'l')};")
            out.append(f"{ind}goto {end};")
        elif isinstance(s, Comment):
            if self.provenance:
                out.append(f"{ind}/* {comment(s.text)} */")
        else:
            raise TypeError(s)

    def prim(self, p: Prim, fn: _Fn, out: list[str], ind: str) -> None:
        body = _prims.BODIES.get(p.symbol)
        if body is None and cfun.is_c_symbol(p.symbol):  # an imported C function
            if not hasattr(self, "cuses"):
                self.cuses = cfun.used(self.seq)
            use = self.cuses[p.symbol]

            def body(c: _prims.PrimCtx, o: list[str], i: str) -> None:
                _cprims.body(c, o, i, use)

        if body is None:
            raise CodegenError(f"the C back end has no body for primitive {p.symbol}")
        ins: dict[str, list[tuple[str, str]]] = {}
        for port, es in p.inputs.items():
            ins[port] = [self.ex(e, fn, out, ind) for e in es]
        outs = {port: [fn.cnames[n] for n in names] for port, names in p.outputs.items()}
        if self.provenance:
            out.append(f"{ind}/* {comment(p.symbol + ' ' + p.instance)} */")
        ctx = _prims.PrimCtx(
            p,
            ins,
            outs,
            fn.cnames[p.event],
            fn,
            lambda site, o, i: self.fail(fn, site, o, i),
            self.slot,
        )
        body(ctx, out, ind)

    # ---- functions ---------------------------------------------------------------------

    def function(self, f: Function) -> list[str]:
        locs = self.local_types(f)
        for name in (n for s in walk(f.body) for n in stmt_locals(s)):
            if name not in locs:
                raise CodegenError(f"the local {name!r} of {f.name} is not declared", f.ref)
        cnames = local_names(f.params, locs)  # each in its namespace (backends/names.py)
        thread = f.thread
        task = self.thread_task.get(thread, 0)
        fn = _Fn(f.name, thread, task, locs, cnames)
        fn.ref = ref_text(f.ref)  # named in the function's head comment
        body: list[str] = []
        self.stmts(f.body, fn, body, "    ")
        if not (f.body and isinstance(f.body[-1], Return)):
            body.append("    return 0;")
        params = "".join(f", int64_t {cnames[p]}" for p in f.params)
        head: list[str] = []
        if self.provenance:
            head.append(f"/* {comment(f.comment)} ({comment(ref_text(f.ref))}) */")
        head.append(f"static int64_t {self.fnames[f.name]}(df_prog *P{params})")
        head.append("{")
        for name, ty in locs.items():
            if name in f.params or not _uses(body, cnames[name]):
                continue
            init = "-1" if name == "ev" else {"b": "false", "d": "0.0"}.get(ty, "0")
            head.append(f"    {CTYPE[ty]} {cnames[name]} = {init};")
            if not _reads(body, cnames[name]):
                head.append(f"    (void){cnames[name]}; /* set, never read */")
        for name, ty in fn.temps:
            if not _uses(body, name):
                continue
            head.append(f"    {CTYPE[ty]} {name} = {({'b': 'false', 'd': '0.0'}).get(ty, '0')};")
        unused = [p for p in f.params if not _uses(body, cnames[p])]
        for p in unused:
            head.append(f"    (void){cnames[p]};")
        if not _uses(body, "P->") and not _uses(body, "(P"):
            head.append("    (void)P;")
        return [*head, *body, "}", ""]


# -------------------------------------------------------------------------- helpers

# A comment or a string literal, whichever starts first: `c_string` escapes every `"`
# inside a literal, so none holds one (a comment may).
_NOT_CODE_RE = re.compile(r'/\*.*?\*/|"[^"]*"')


def _without_comments(line: str) -> str:
    """A generated line without its comments and string literals (provenance comments
    and STRING values hold user text, which must not make a name look used)."""
    if "/*" not in line and '"' not in line:
        return line
    return _NOT_CODE_RE.sub(lambda m: '""' if m.group().startswith('"') else " ", line)


def _uses(lines: list[str], token: str) -> bool:
    if token.isidentifier():
        pat = re.compile(rf"\b{re.escape(token)}\b")
        return any(pat.search(_without_comments(line)) for line in lines)
    return any(token in _without_comments(line) for line in lines)


def _terminates(body: list[Stmt]) -> bool:
    """Control never falls out of the end of `body` (a dispatch case)."""
    if not body:
        return False
    last = body[-1]
    if isinstance(last, Goto | Stay | Leave | Return):
        return True
    if isinstance(last, If):
        return _terminates(last.then) and _terminates(last.orelse)
    return False


def _reads(lines: list[str], name: str) -> bool:
    pat = re.compile(rf"\b{re.escape(name)}\b(?!\s*=[^=])")
    return any(pat.search(_without_comments(line)) for line in lines)


def _bound(sc: Scalar, v: Any, ty: str) -> str:
    if ty == "d":
        return c_real(float(v))
    return c_int(int(v), "l" if ty == "l" else "i")


NEVER_C = f"INT64_C({NEVER})"


# ------------------------------------------------------------------------ the module


def _init_value(s: SlotDecl, ty: str) -> str:
    v = s.init
    if ty == "d":
        return c_real(float(v))
    if ty == "b":
        return "true" if v else "false"
    if ty == "c":
        return str(int(v))
    return c_int(int(v), ty)


def _array(ctype: str, name: str, values: list[str], per_line: int = 8) -> list[str]:
    if not values:
        values = ["0"]
    out = [f"static const {ctype} {name}[{len(values)}] = {{"]
    for i in range(0, len(values), per_line):
        out.append("    " + ", ".join(values[i : i + per_line]) + ",")
    out.append("};")
    return out


@dataclass(frozen=True)
class _Sizes:
    """What the header and the tables of one module both need."""

    n: dict[str, int]  # per typed array, its length (at least 1)
    sbytes: int  # bytes of the STRING slots
    ntasks: int
    nthreads: int
    targets: dict[int, int]  # committed slot → its index among the commit targets
    tables: Tables  # the declaration tables' rows


def emit_module(em: CEmitter) -> tuple[str, str]:
    """program.h and program.c of a mapped program."""
    seq, mapping = em.seq, em.mapping
    tb = declaration_tables(seq, mapping)
    z = _Sizes(
        n={ty: max(1, em.counts[ty]) for ty in ARRAY},
        sbytes=max(1, em.str_off[-1]),
        ntasks=len(mapping.tasks),
        nthreads=len(seq.threads),
        targets=tb.targets,
        tables=tb,
    )
    c, strings = _state(em, z)
    c += _code(em)
    tables, ntrace = _declarations(em, z)
    c += tables
    c += hal_functions(em)
    c += _init_and_bind(em, z, strings, ntrace)
    return "\n".join(_header(em, z)), "\n".join(c)


def _header(em: CEmitter, z: _Sizes) -> list[str]:
    """program.h: the sizes, the storage struct, the program's tables and bind."""
    seq, mapping = em.seq, em.mapping
    name = comment(seq.name)
    h: list[str] = []
    name = comment(seq.name)
    h += [
        f"/* program.h - generated by Dualflow from {name} (document {comment(seq.document)}),",
        f" * target c, mapping {comment(mapping.name)}.",
        " * Regenerate with `dualflow gen`; do not edit. */",
        "#ifndef DF_PROGRAM_H",
        "#define DF_PROGRAM_H",
        "",
        '#include "dualflow_rt.h"',
        "",
        f"#define DF_NR {z.n['d']}  /* REAL slots */",
        f"#define DF_NI {z.n['i']}  /* INTEGER and enumeration slots */",
        f"#define DF_NL {z.n['l']}  /* control slots */",
        f"#define DF_NB {z.n['b']}  /* BOOLEAN slots */",
        f"#define DF_NC {z.n['c']}  /* CHAR slots */",
        f"#define DF_NS {z.sbytes}  /* bytes of STRING slots */",
        f"#define DF_NSTR {len(em.str_off)}",
        f"#define DF_NTASKS {z.ntasks}",
        f"#define DF_NTHREADS {z.nthreads}",
        f"#define DF_QCAP {em.qcap}",
        f"#define DF_NTARGETS {max(1, len(z.targets))}",
        f"#define DF_PROCESSORS {mapping.processors}",
        f"#define DF_NHAL {max(1, len(seq.hal))}  /* HAL bindings */",
        f"#define DF_NTRACE {len(trace_channels(em)[0])}  /* traced channels of the program */",
        "",
        "/* the whole state of the program: every size from the program, no heap */",
        "typedef struct {",
        "    double r[DF_NR];",
        "    int32_t i[DF_NI];",
        "    int64_t l[DF_NL];",
        "    bool b[DF_NB];",
        "    uint8_t c[DF_NC];",
        "    char s[DF_NS];",
        "    df_queue q[DF_NTASKS];",
        "    df_req req[DF_NTASKS][DF_QCAP];",
        "    int32_t log[DF_NTASKS][DF_QCAP];",
        "    int32_t ev[DF_NTASKS][DF_QCAP];",
        "    df_req scratch_req[DF_NTASKS * DF_QCAP];",
        "    int32_t scratch_log[DF_NTASKS * DF_QCAP];",
        "    int32_t count[DF_NTHREADS + 1];",
        "    int64_t target_tick[DF_NTARGETS];",
        "    int32_t target_writer[DF_NTARGETS];",
        "    int hal_status[DF_NHAL];",
        "    double hal_u[DF_NHAL];",
        "    int64_t task_max_ns[DF_NTASKS], task_sum_ns[DF_NTASKS], task_n[DF_NTASKS];",
        "    long task_tid[DF_NTASKS];",
        "    long native_id[DF_PROCESSORS];",
        "    df_worker worker[DF_PROCESSORS];  /* processors 1..N-1 use the first N-1 */",
        "} df_storage;",
        "",
        "extern const df_tables DF_PROGRAM;",
        "/* point P at the storage st and the program's tables */",
        "void df_program_bind(df_prog *P, df_storage *st);",
        "",
        "#endif",
        "",
    ]
    return h


def _state(em: CEmitter, z: _Sizes) -> tuple[list[str], list[tuple[int, str]]]:
    """program.c's opening, the run-time index tables and the slots' initial values; the
    STRING slots' initial texts (set by init_state)."""
    seq, mapping = em.seq, em.mapping
    name = comment(seq.name)
    c: list[str] = []
    c += [
        f"/* program.c - generated by Dualflow from {name} (document {comment(seq.document)}),",
        f" * target c, mapping {comment(mapping.name)}: {z.nthreads} threads, "
        f"{len(seq.slots)} slots,",
        f" * {z.ntasks} tasks on {mapping.processors} processor(s). "
        "Regenerate with `dualflow gen`;",
        " * do not edit. See README.md to build and run it. */",
        '#include "program.h"',
        "",
        "#include <math.h>",
        "#include <stdbool.h>",
        "#include <stdint.h>",
        "#include <string.h>",
        "",
    ]
    # tables of run-time indices (arrays indexed at run time), as typed-array indices
    for i, t in enumerate(seq.tables):
        c += _array("int32_t", f"TB{i}", [str(em.layout[s][1]) for s in t])
    # slot initial values
    init: dict[str, list[str]] = {ty: [] for ty in ARRAY}
    strings: list[tuple[int, str]] = []
    for s in seq.slots:
        ty, i = em.layout[s.index]
        if ty == "s":
            strings.append((em.str_off[i], str(s.init)))
        else:
            init[ty].append(_init_value(s, ty))
    c += _array("double", "INIT_R", init["d"], 4)
    c += _array("int32_t", "INIT_I", init["i"])
    c += _array("int64_t", "INIT_L", init["l"], 4)
    c += _array("bool", "INIT_B", init["b"])
    c += _array("uint8_t", "INIT_C", init["c"])
    c += _array("int32_t", "STR_OFF", [str(x) for x in em.str_off])
    if em.provenance:
        c.append("")
        c.append("/* slots:")
        for s in seq.slots:
            ty, i = em.layout[s.index]
            c.append(
                f" *   S[{s.index}] = {ARRAY[ty]}[{i}] {s.role} "
                f"{comment(s.scalar.describe())} {comment(s.name)}"
            )
        c.append(" */")
    c.append("")
    return c, strings


def _scan(em: CEmitter, threads: list[int], ind: str, w: str) -> list[str]:
    """The due threads react, in order; then `w` := the earliest wake-up of them."""
    seq = em.seq
    c: list[str] = []
    for t in threads:
        th = seq.threads[t]
        note = f" /* {comment(th.path)} */" if em.provenance else ""
        c.append(f"{ind}if (k >= {em.slot(th.wake)}) {{{note}")
        c.append(f"{ind}    (void){em.fnames[th.react]}(P, k);")
        c.append(f"{ind}}}")
    for t in threads:
        th = seq.threads[t]
        c.append(f"{ind}if ({em.slot(th.wake)} < {w}) {{")
        c.append(f"{ind}    {w} = {em.slot(th.wake)};")
        c.append(f"{ind}}}")
    return c


def _grouped_scan(em: CEmitter, flag: int, groups: list[tuple[int, list[int]]]) -> list[str]:
    """A task's scan by release groups (docs/codegen_c.md, "Release groups"): l[g] is no
    later than the earliest wake-up of group g's threads. A reaction writes only its own
    thread's wake-up, inside its group's scan, which recomputes l[g]; every other wake-up
    comes from the runtime (a commit, a fault), which sets the task's flag l[flag]: then
    every group is scanned and every minimum recomputed. The threads react in the same
    order as without groups."""
    seq = em.seq
    c = [
        "    int64_t g;",
        f"    const int64_t dirty = P->l[{flag}]; /* a wake-up came from the runtime */",
    ]
    for gslot, threads in groups:
        first, last = seq.threads[threads[0]], seq.threads[threads[-1]]
        note = f" /* T{first.id}..T{last.id} */" if em.provenance else ""
        c.append(f"    if (dirty != 0 || k >= P->l[{gslot}]) {{{note}")
        c.append("        g = DF_NEVER;")
        c += _scan(em, threads, "        ", "g")
        c.append(f"        P->l[{gslot}] = g;")
        c.append("    }")
        c.append(f"    if (P->l[{gslot}] < w) {{")
        c.append(f"        w = P->l[{gslot}];")
        c.append("    }")
    c.append(f"    P->l[{flag}] = 0;")
    return c


def _code(em: CEmitter) -> list[str]:
    """The functions of the program, one per task and the start of each thread."""
    seq, mapping = em.seq, em.mapping
    c: list[str] = []
    # prototypes and functions
    for fname in seq.functions:
        ps = seq.functions[fname].params
        params = "".join(f", int64_t {n}" for n in local_names(ps, ()).values())
        c.append(f"static int64_t {em.fnames[fname]}(df_prog *P{params});")
    c.append("")
    for f in seq.functions.values():
        c += em.function(f)
    # tasks
    for task in mapping.tasks:
        c.append(
            f"/* task {task.id}: {comment(task.name)}, every {task.period} tick(s) "
            f"from {task.phase}, "
            f"priority {task.priority}, processor {task.processor} */"
        )
        c.append(f"static void task_{task.id}(df_prog *P, int64_t k)")
        c.append("{")
        c.append("    int64_t w = DF_NEVER;")
        if task.id in em.groups:
            c += _grouped_scan(em, *em.groups[task.id])
        else:
            c += _scan(em, task.threads, "    ", "w")
        c.append(f"    {em.slot(task.wake)} = w;")
        c.append("}")
        c.append("")
    for t in seq.threads:
        c.append(f"static void start_{t.id}(df_prog *P, int64_t k)")
        c.append("{")
        c.append(f"    (void){em.fnames[t.start]}(P, k);")
        c.append("}")
    c.append("")
    c += _array("df_fn", "START", [f"start_{t.id}" for t in seq.threads], 6)
    c += _array("df_fn", "TASK_FN", [f"task_{t.id}" for t in mapping.tasks], 6)
    return c


def _declarations(em: CEmitter, z: _Sizes) -> tuple[list[str], int]:
    """The declaration tables the runtime reads (threads, blocks, parts, commit, HAL,
    errors, events, tasks: codegen/backends/tables.py gives their rows), as C structs
    with slots as typed-array indices; the traced channels and their number."""
    tb = z.tables
    c: list[str] = []

    def idx(slot: int) -> str:
        return str(em.layout[slot][1])

    def ref(slot: int) -> str:
        ty, i = em.layout[slot]
        return f"{{{KIND_CODE[ty]}, {i}}}"

    def note(text: str) -> str:
        return f" /* {comment(text)} */" if em.provenance else ""

    def table(ctype: str, name: str, rows: list[str], empty: str) -> None:
        c.append(f"static const {ctype} {name}[{max(1, len(rows))}] = {{")
        c.extend(rows or ([f"    {empty},"] if empty else []))
        c.append("};")

    def lists(prefix: str, rows: list[Row], column: str) -> None:
        for r in rows:
            c.extend(_array("int", f"{prefix}{r['id']}", [str(x) for x in r[column]], 16))

    # thread table
    lists("DESC", tb.threads, "descendants")
    rows = [
        f"    {{{c_string(t['path'])}, {THREAD_KINDS[t['kind']]}, {t['rate'][0]}, "
        f"{t['rate'][1]}, {idx(t['status'])}, {idx(t['wake'])}, {idx(t['nextwake'])}, "
        f"{{{', '.join(map(idx, t['err']))}}}, {{{', '.join(map(idx, t['mail']))}}}, "
        f"{t['block']}, {t['part']}, {t['starter']}, {t['user']}, {t['flow_part']}, "
        f"{t['task']}, {len(t['descendants'])}, DESC{t['id']}}}," + note(f"T{t['id']} {t.about}")
        for t in tb.threads
    ]
    table("df_thread_decl", "THREADS", rows, "")
    # blocks, parts
    lists("BPATHS", tb.blocks, "paths")
    rows = [
        f"    {{{1 if b['join'] == 'first' else 0}, {len(b['paths'])}, BPATHS{b['id']}, "
        f"{b['owner']}, {idx(b['status'])}, {idx(b['count'])}, "
        f"{{{', '.join(map(idx, b['err']))}}}}}," + note(b.about)
        for b in tb.blocks
    ]
    table("df_block_decl", "BLOCKS", rows, "{0, 0, 0, 0, 0, 0, {0, 0, 0}}")
    lists("PTHREADS", tb.parts, "threads")
    rows = [
        f"    {{{idx(p['result'])}, {{{', '.join(map(idx, p['err']))}}}, {len(p['threads'])}, "
        f"PTHREADS{p['id']}, {p['waiter']}}}," + note(p.about)
        for p in tb.parts
    ]
    table("df_part_decl", "PARTS", rows, "{0, {0, 0, 0}, 0, 0, 0}")
    # commit entries
    for e in tb.commit:
        others = ", ".join(map(ref, e["others"])) if e["others"] else "{0, 0}"
        c.append(f"static const df_ref OTHERS{e['id']}[{max(1, len(e['others']))}] = {{{others}}};")
    rows = [
        f"    {{{e['thread']}, {ref(e['shadow'])}, {ref(e['committed'])}, {len(e['others'])}, "
        f"OTHERS{e['id']}, {e['target']}, {e['conflict']}}}," + note(e.about)
        for e in tb.commit
    ]
    table("df_commit_decl", "COMMIT", rows, "{0, {0, 0}, {0, 0}, 0, 0, 0, -1}")
    # HAL bindings
    kinds = {"std.PositionSensor": 0, "std.LRSensor": 1, "std.Actuator": 2}
    for i, hb in enumerate(tb.hal):
        sts = sorted(hb["sites"].items())
        c += _array("int", f"HSTATUS{i}", [str(s) for s, _x in sts] or ["0"])
        c += _array("int", f"HSITE{i}", [str(x) for _s, x in sts] or ["0"])
    for hb in tb.hal:
        if hb["symbol"] not in kinds:
            raise CodegenError(f"the C back end has no HAL channel for {hb['symbol']}")
    rows = [
        f"    {{{kinds[hb['symbol']]}, {hb['channel']}, {1 if hb['field'] == 'right' else 0}, "
        f"{ref(hb['slot'])}, {hb['site']}, {hb['user']}, {len(hb['sites'])}, HSTATUS{i}, "
        f"HSITE{i}}}," + note(hb.about)
        for i, hb in enumerate(tb.hal)
    ]
    table("df_hal_decl", "HAL", rows, "{0, 0, 0, {0, 0}, 0, 0, 0, 0, 0}")
    # error and event sites
    rows = [
        f"    {{{c_string(e['code'])}, {c_string(e['element'])}, {c_string(e['ref'])}}},"
        for e in tb.errors
    ]
    table("df_error_decl", "ERRORS", rows, '{"", "", ""}')
    rows = [
        f"    {{{c_string(ev['element'])}, {c_string(ev['port'])}, {ev['thread']}}},"
        for ev in tb.events
    ]
    table("df_event_decl", "EVENTS", rows, '{"", "", -1}')
    rows = [
        f"    {{{c_string(t['name'])}, {t['period']}, {t['phase']}, {t['priority']}, "
        f"{t['processor']}, {idx(t['wake'])}, "
        f"{em.groups[t['id']][0] if t['id'] in em.groups else -1}}},"
        for t in tb.tasks
    ]
    table("df_task_decl", "TASKS", rows, "")
    # traced channels
    names, refs, kinds_t = trace_channels(em)
    c.append(f"static const df_ref TRACE[{max(1, len(refs))}] = {{")
    c += [f"    {r}," for r in refs] or ["    {0, 0},"]
    c.append("};")
    c.append(f"static const char *const TRACE_NAMES[{max(1, len(names))}] = {{")
    c += [f"    {c_string(nm)}," for nm in names] or ['    "",']
    c.append("};")
    c += _array("uint8_t", "TRACE_KINDS", [str(x) for x in kinds_t], 16)
    return c, len(names)


def _init_and_bind(
    em: CEmitter, z: _Sizes, strings: list[tuple[int, str]], ntrace: int
) -> list[str]:
    """init_state, the program's table DF_PROGRAM and df_program_bind."""
    seq, mapping = em.seq, em.mapping
    c: list[str] = []
    # init
    c.append("")
    c.append("static void init_state(df_prog *P)")
    c.append("{")
    c.append("    memcpy(P->r, INIT_R, sizeof INIT_R);")
    c.append("    memcpy(P->i, INIT_I, sizeof INIT_I);")
    c.append("    memcpy(P->l, INIT_L, sizeof INIT_L);")
    c.append("    memcpy(P->b, INIT_B, sizeof INIT_B);")
    c.append("    memcpy(P->c, INIT_C, sizeof INIT_C);")
    c.append("    memset(P->s, 0, DF_NS);")
    for off, text in strings:
        cap = next(
            em.str_off[j + 1] - em.str_off[j]
            for j in range(len(em.str_off) - 1)
            if em.str_off[j] == off
        )
        c.append(f"    df_str_set(P->s + {off}, {cap}, {c_string(text)});")
    c.append("}")
    c.append("")
    program_flow = next(
        (t.id for t in seq.threads if t.kind == "flow" and t.flow_part == seq.program_part),
        seq.root,
    )
    c += [
        "const df_tables DF_PROGRAM = {",
        f"    {c_string(seq.name)}, {c_string(mapping.name)},",
        f"    {c_real(seq.tick)},",
        f"    {seq.root}, {seq.program_part}, {program_flow},",
        f"    {em.counts['d']}, {em.counts['i']}, {em.counts['l']}, {em.counts['b']}, "
        f"{em.counts['c']}, "
        f"{em.counts['s']},",
        f"    {z.nthreads}, {len(seq.blocks)}, {len(seq.parts)}, {len(seq.commit)}, "
        f"{len(seq.hal)}, "
        f"{len(seq.errors)}, {len(seq.events)}, {z.ntasks}, {mapping.processors},",
        f"    {len(z.targets)},",
        "    THREADS, BLOCKS, PARTS, COMMIT, HAL, ERRORS, EVENTS, TASKS, START, TASK_FN,",
        "    init_state, tick_fn, hal_out, hal_zero,",
        f"    {ntrace}, TRACE, TRACE_NAMES, TRACE_KINDS,",
        "    DF_QCAP,",
        "};",
        "",
        "void df_program_bind(df_prog *P, df_storage *st)",
        "{",
        "    int t;",
        "    memset(P, 0, sizeof *P);",
        "    P->T = &DF_PROGRAM;",
        "    P->r = st->r;",
        "    P->i = st->i;",
        "    P->l = st->l;",
        "    P->b = st->b;",
        "    P->c = st->c;",
        "    P->s = st->s;",
        "    P->s_off = STR_OFF;",
        "    P->q = st->q;",
        "    for (t = 0; t < DF_NTASKS; t++) {",
        "        st->q[t].req = st->req[t];",
        "        st->q[t].log = st->log[t];",
        "        st->q[t].ev = st->ev[t];",
        "    }",
        "    P->scratch_req = st->scratch_req;",
        "    P->scratch_log = st->scratch_log;",
        "    P->count = st->count;",
        "    P->target_tick = st->target_tick;",
        "    P->target_writer = st->target_writer;",
        "    P->hal_status = st->hal_status;",
        "    P->hal_u = st->hal_u;",
        "    P->task_max_ns = st->task_max_ns;",
        "    P->task_sum_ns = st->task_sum_ns;",
        "    P->task_n = st->task_n;",
        "    P->task_tid = st->task_tid;",
        "    P->native_id = st->native_id;",
        "    P->worker = st->worker;",
        "}",
        "",
    ]
    return c


def hal_functions(em: CEmitter) -> list[str]:
    """One tick but the plant step (docs/language.md §9.3), straight-line, exactly as the Python
    back end's `simulate` does it: with a trace, every device publishes at every tick; when a
    task is due, each device whose threads are due publishes (position sensors, touch
    pairs) and reports its status (a change to a fault raises it); the tasks run (on the
    worker threads of a multi-processor mapping), the commit, and the actuators whose
    committed command changed are written. Returns 1 once the program has finished."""
    seq, mapping = em.seq, em.mapping
    devices: dict[str, list[tuple[int, Any]]] = {}
    for i, h in enumerate(seq.hal):
        devices.setdefault(h.device, []).append((i, h))
    acts = [(i, h) for i, h in enumerate(seq.hal) if h.symbol == "std.Actuator"]
    touch_used = any(h.symbol == "std.LRSensor" for h in seq.hal)

    def note(h: Any) -> str:
        return f" /* {comment(h.device + '.' + h.field)} */" if em.provenance else ""

    def publish(hs: list[tuple[int, Any]], ind: str) -> list[str]:
        out: list[str] = []
        for _i, h in hs:
            if h.symbol == "std.PositionSensor":
                out.append(
                    f"{ind}{em.slot(h.slot)} = df_hal_read_position(hal, {h.channel});{note(h)}"
                )
        touch = [h for _i, h in hs if h.symbol == "std.LRSensor"]
        if touch:
            out += [
                f"{ind}if (df_hal_read_touch(hal, {touch[0].channel}, &left, &right) < 0) "
                f"{{{note(touch[0])}",
                f"{ind}    P->internal = DF_INT_HAL;",
                f"{ind}    return -1;",
                f"{ind}}}",
            ]
            left_h = next((h for h in touch if h.field == "left"), None)
            right_h = next((h for h in touch if h.field == "right"), None)
            if left_h is not None:
                out.append(f"{ind}{em.slot(left_h.slot)} = left;")
            if right_h is not None:
                out.append(f"{ind}{em.slot(right_h.slot)} = right;")
        return out

    def status(j: int, hs: list[tuple[int, Any]], ind: str) -> list[str]:
        i, h = hs[0]
        call = {
            "std.PositionSensor": "df_hal_position_status",
            "std.Actuator": "df_hal_actuator_status",
        }
        if h.symbol not in call:
            return []
        return [
            f"{ind}st = {call[h.symbol]}(hal, {h.channel});",
            f"{ind}if (st != P->hal_status[{j}]) {{",
            f"{ind}    P->hal_status[{j}] = st;",
            *([f"{ind}    {em.slot(h.status)} = st; /* read by the actions reading it */"]
              if h.status >= 0 else []),
            f"{ind}    if (st) {{",
            f"{ind}        df_rt_fault(P, k, {i}, st);",
            f"{ind}    }}",
            f"{ind}}}",
        ]

    def due(threads: list[int]) -> str:
        return " || ".join(f"k >= {em.slot(seq.threads[t].wake)}" for t in threads) or "false"

    c = [
        "/* one tick but the plant step: steps 1-5 of DESIGN section 2.3 */",
        "static int tick_fn(df_prog *P, df_hal *hal, int64_t k, int recording)",
        "{",
    ]
    if touch_used:
        c.append("    bool left = false, right = false;")
    if any(h.slot not in directly_assigned(seq) for _i, h in acts):
        c.append("    int committed = 0;")
    if any(status(0, hs, "") for hs in devices.values()):
        c.append("    int st = 0;")
    body: list[str] = ["    if (recording) { /* a trace sees the sensors at every tick */"]
    for hs in devices.values():
        body += publish(hs, "        ")
    body.append("    }")
    any_due = " || ".join(f"k >= {em.slot(t.wake)}" for t in mapping.tasks) or "false"
    body.append(f"    if ({any_due}) {{")
    body.append("        /* 1. the devices used by the threads due now publish (sensors at t_k) */")
    # a run of devices whose readers are all in one release group is looked at only when
    # that group can be due (docs/codegen_c.md, "Release groups")
    group_of = {
        t: (flag, gslot)
        for flag, gs in em.groups.values()
        for gslot, threads in gs
        for t in threads
    }
    open_group: tuple[int, int] | None = None
    for j, hs in enumerate(devices.values()):
        keys = {group_of.get(t) for t in hs[0][1].readers}
        key = keys.pop() if len(keys) == 1 else None
        if key != open_group and open_group is not None:
            body.append("        }")
            open_group = None
        ind = "            " if key is not None else "        "
        inner = publish(hs, ind + "    ") + status(j, hs, ind + "    ")
        if not inner:
            continue
        if key is not None and open_group is None:
            body.append(f"        if (P->l[{key[0]}] != 0 || k >= P->l[{key[1]}]) {{")
            open_group = key
        body.append(f"{ind}if ({due(hs[0][1].readers)}) {{")
        body += inner
        body.append(f"{ind}}}")
    if open_group is not None:
        body.append("        }")
    body.append("        /* 2.-3. event sources fire, the threads that are due react */")
    if mapping.processors > 1:
        body.append("        if (P->workers != NULL) {")
        body.append("            df_rt_parallel(P, k); /* every processor runs its due tasks */")
        body.append("        } else {")
        ind = "            "
    else:
        ind = "        "
    for task in mapping.tasks:
        cond = f"k >= {em.slot(task.wake)}"
        if task.period > 1:
            cond += f" && k % {task.period} == {task.phase % task.period}"
        body.append(f"{ind}if ({cond}) {{")
        body.append(f"{ind}    df_rt_run_task(P, {task.id}, k);")
        body.append(f"{ind}}}")
    if mapping.processors > 1:
        body.append("        }")
    # an actuator whose slot no statement assigns (its writers write shadows) changes only
    # in a commit: it is compared only after one
    direct = directly_assigned(seq)
    at_commit = [(i, h) for i, h in acts if h.slot not in direct]
    every = [(i, h) for i, h in acts if h.slot in direct]
    body.append("        /* 4. commit: the values written become visible to every thread */")
    if at_commit:
        body.append("        committed = df_rt_pending(P);")
        body.append("        if (committed) {")
    else:
        body.append("        if (df_rt_pending(P)) {")
    body.append("            df_rt_commit(P, k);")
    body.append("        }")
    body.append("        /* 5. the plant reads the committed actuator values (held) */")

    def compare(i: int, h: Any, ind: str) -> list[str]:
        return [
            f"{ind}if ({em.slot(h.slot)} != P->hal_u[{i}]) {{{note(h)}",
            f"{ind}    P->hal_u[{i}] = {em.slot(h.slot)};",
            f"{ind}    if (df_hal_write_actuator(hal, {h.channel}, P->hal_u[{i}]) < 0) {{",
            f"{ind}        P->internal = DF_INT_HAL;",
            f"{ind}        return -1;",
            f"{ind}    }}",
            f"{ind}}}",
        ]

    if acts:
        body.append("        if (k < P->halt) { /* after an unhandled error: df_rt_tick */")
    for i, h in every:
        body += compare(i, h, "            ")
    if at_commit:
        body.append("            if (committed) { /* the actuators written through shadows */")
        for i, h in at_commit:
            body += compare(i, h, "                ")
        body.append("            }")
    if acts:
        body.append("        }")
    body.append(
        f"        if ({em.slot(seq.threads[seq.root].status)} >= 2 && P->halt == DF_NEVER) {{"
    )
    body.append("            return P->internal ? -1 : 1;")
    body.append("        }")
    body.append("    }")
    body.append("    return P->internal ? -1 : 0;")
    if not _uses(body, "hal"):
        c.append("    (void)hal;")
    c += body
    c += ["}", ""]
    c += [
        "/* the commands the program starts with */",
        "static int hal_out(df_prog *P, df_hal *hal)",
        "{",
    ]
    if not acts:
        c += ["    (void)P;", "    (void)hal;"]
    for i, h in acts:
        c += [
            f"    P->hal_u[{i}] = {em.slot(h.slot)};{note(h)}",
            f"    if (df_hal_write_actuator(hal, {h.channel}, P->hal_u[{i}]) < 0) {{",
            "        P->internal = DF_INT_HAL;",
            "        return -1;",
            "    }",
        ]
    c += ["    return 0;", "}", ""]
    c += [
        "/* the safe stop (docs/runtime.md): every actuator at zero */",
        "static int hal_zero(df_prog *P, df_hal *hal)",
        "{",
    ]
    if not acts:
        c += ["    (void)P;", "    (void)hal;"]
    for i, h in acts:
        c += [
            f"    P->hal_u[{i}] = 0.0;{note(h)}",
            f"    if (df_hal_write_actuator(hal, {h.channel}, 0.0) < 0) {{",
            "        P->internal = DF_INT_HAL;",
            "        return -1;",
            "    }",
        ]
    c += ["    return 0;", "}", ""]
    return c


def trace_channels(em: CEmitter) -> tuple[list[str], list[str], list[int]]:
    """The program's trace channels, as the Python runtime's Recorder names them: data
    by path (no STRING), `thread:<path>` statuses, `pc:<slot name>` activity states."""
    seq = em.seq
    names: list[str] = []
    refs: list[str] = []
    kinds: list[int] = []

    def add(name: str, index: int, kind: int) -> None:
        ty, i = em.layout[index]
        names.append(name)
        refs.append(f"{{{KIND_CODE[ty]}, {i}}}")
        kinds.append(kind)

    lang = {"REAL": 0, "INTEGER": 1, "BOOLEAN": 3, "CHAR": 4, "ENUM": 1}
    for name, slot in seq.channels.items():
        k = seq.slots[slot].scalar.kind
        if k == "STRING":
            continue
        add(name, slot, lang[k])
    for t in seq.threads:
        add(f"thread:{t.path}", t.status, 1)
    for pc in sorted({p for t in seq.threads for p in t.pcs}):
        add(f"pc:{seq.slots[pc].name}", pc, 1)
    return names, refs, kinds
