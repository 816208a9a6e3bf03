"""The sequential IR (`SeqProgram`): what every back end reads, and nothing else.

It is complete: fixed-size state in numbered slots, one reaction function per thread
(plus its start function), per scope instance its reaction and its asynchronous-error
routine, the tables the runtime's commit needs, the HAL bindings, error sites and
event sites. docs/codegen.md describes every node and the runtime contract; `print_seq`
prints it (`dualflow gen --dump lower`).

Conventions (the same in every back end):
- `S` is the state: one flat array of slots, each with a fixed scalar type.
- `k` is the current tick (an integer); `NOW()` is `k * tick` in REAL.
- A function returns an int *result code*: 0 running, -1 ended (`end`), -2 error (the
  error is in the thread's error slots), e + 1 a termination event e of the part.
- Checked operations name an error site; when one fails, control leaves the innermost
  `Attempt` with that site in its error local. Outside an Attempt nothing can fail.
- AND and OR short-circuit; operands are evaluated left to right.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

from blocks import SourceRef

from .._common import CodegenError, Scalar, format_value, ref_text

RUNNING, ENDED, ERROR = 0, -1, -2

# The type of a function's control locals (result codes, error sites, event indices): an
# INTEGER that a back end may hold as wide as the INTEGER slots of CONTROL_ROLES (the C
# back end: int64_t). A data local (a leaf of an instance's port) has its leaf's Scalar.
# Its name is no language type's name, so it never equals a data leaf's Scalar.
CONTROL = Scalar("INTEGER", "(control)")

# ---------------------------------------------------------------------------- expressions


@dataclass(frozen=True)
class Const:
    value: Any
    scalar: Scalar
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Slot:
    """Read S[index]."""

    index: int
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Local:
    name: str
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Tick:
    """The current tick k (an integer)."""

    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Now:
    """NOW() = k * tick, REAL."""

    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Table:
    """S[TABLES[table][index]]: a leaf chosen at run time (an array index). The index is
    range-checked against `length` first (error `site`, code `range`)."""

    table: int
    index: Expr
    length: int
    site: int
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


UnOp = Literal["neg", "not"]
BinOp = Literal[
    "add", "sub", "mul", "rdiv", "idiv", "imod", "eq", "ne", "lt", "le", "gt", "ge", "and", "or"
]


@dataclass(frozen=True)
class Un:
    """`neg` of an INTEGER is checked for overflow (error site); `not` of a BOOLEAN."""

    op: UnOp
    arg: Expr
    kind: str  # the operand's scalar kind (REAL, INTEGER, BOOLEAN)
    site: int = -1
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Bin:
    """`kind` is the operands' scalar kind. INTEGER add/sub/mul/idiv are checked for
    32-bit overflow; idiv/imod are C99 (truncation toward zero, the remainder has the
    dividend's sign) and fail with div_by_zero on 0; rdiv fails with div_by_zero when
    the divisor is 0.0 or -0.0; REAL otherwise follows IEEE 754. Comparisons of ENUM and
    CHAR compare the machine values (position, code); STRING compares by character
    code. and/or short-circuit."""

    op: BinOp
    a: Expr
    b: Expr
    kind: str
    site: int = -1
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Call:
    """A built-in function of the expression language (ABS SQRT SIN COS TAN EXP LN ATAN2
    MIN MAX FLOAT TRUNC LIMIT) with the semantics of blocks._expr.evaluate: SQRT of a
    negative and LN of a non-positive number fail with `domain`, TRUNC of a non-finite or
    out-of-range value and ABS of INT_MIN with `overflow`; EXP overflows to +inf; SIN,
    COS, TAN of ±inf give NaN; MIN(a, b) = b if b < a else a; LIMIT(x, lo, hi) =
    MIN(MAX(x, lo), hi)."""

    func: str
    args: tuple[Expr, ...]
    kind: str  # the result's scalar kind
    site: int = -1
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class Select:
    """cond ? a : b: only the chosen operand is evaluated."""

    cond: Expr
    a: Expr
    b: Expr
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


@dataclass(frozen=True)
class CheckIndex:
    """The value of `index` after checking 0 <= index < length (error `site`, code
    range)."""

    index: Expr
    length: int
    site: int
    ref: SourceRef | None = field(default=None, compare=False, hash=False)


Expr = Const | Slot | Local | Tick | Now | Table | Un | Bin | Call | Select | CheckIndex

# ---------------------------------------------------------------------------- statements


@dataclass(frozen=True)
class LSlot:
    index: int


@dataclass(frozen=True)
class LLocal:
    name: str


@dataclass(frozen=True)
class LTable:
    table: int
    index: Expr
    length: int
    site: int


LValue = LSlot | LLocal | LTable


@dataclass
class Assign:
    """dst := value. `check`: a subrange to check the value against first (error `site`,
    code `range`)."""

    dst: LValue
    value: Expr
    check: Scalar | None = None
    site: int = -1
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class If:
    cond: Expr
    then: list[Stmt]
    orelse: list[Stmt] = field(default_factory=list)
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Prim:
    """The body of a primitive function (`symbol`, e.g. std.PI), specialised for one
    instance: `length` fixes its open arrays, `attrs` are its folded attributes (machine
    values). `inputs`: per port, one expression per leaf (read when the execution starts,
    bidirectional outputs included under their port name); `outputs`: per port, one
    local per leaf that the body sets; `event`: a local set to the index of the event
    it ends with (into the function's `events`). A failure inside raises `site` (with
    the code the body chooses: see docs/codegen.md, primitive bodies)."""

    symbol: str
    instance: str
    length: int | None
    attrs: dict[str, tuple[Any, Scalar | None]]
    inputs: dict[str, list[Expr]]
    outputs: dict[str, list[str]]
    scalars: dict[str, list[Scalar]]
    event: str
    events: list[str]
    site: int
    sites: dict[str, int] = field(default_factory=dict)  # code → site, for the body's errors
    ref: SourceRef | None = field(default=None, compare=False)
    # tunable lowering (the FMU's, docs/fmu.md "Parameters"): attribute → the "param"
    # slot the body reads it from instead of its folded value (the same value at start)
    params: dict[str, int] = field(default_factory=dict)


@dataclass
class Attempt:
    """Run `body`; if a checked operation (or a Raise) in it fails, stop there, set the
    local `error` to the failing site and run `handler`."""

    body: list[Stmt]
    error: str
    handler: list[Stmt]
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Raise:
    """Fail with error site `site` (inside an Attempt)."""

    site: int
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Log:
    """This thread wrote the shared slot of commit entry `entry` (its shadow): the
    commit publishes it (and detects write conflicts)."""

    entry: int
    ref: SourceRef | None = field(default=None, compare=False)


RequestKind = Literal["fork", "start", "abort", "end", "forward"]
# Their codes in the generated tables and queues of every back end (and its runtime).
REQUEST_CODES: dict[str, int] = {"fork": 0, "start": 1, "abort": 2, "end": 3, "forward": 4}


@dataclass
class Request:
    """A control request to the commit (docs/language.md §9.3 step 4), in the order issued:
    - fork(block): start the paths of a parallel block instance;
    - start(thread): start a thread (a body's link, or the head of a part's chain);
    - abort(thread): abort a thread and its descendants;
    - end(thread, code): the thread ended with a result code (errors in its error slots);
    - forward(thread, user): an error (in `thread`'s error slots) goes to the thread
      `user` (a device's user), delivered at its next reaction."""

    kind: RequestKind
    args: tuple[Expr, ...]
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class EventMark:
    """A control-flow transition was taken (event site `event`): logged in the trace."""

    event: int
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Return:
    value: Expr
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class CallStmt:
    """dst := fn(args) for an internal function (dst may be None)."""

    dst: str | None
    function: str
    args: tuple[Expr, ...] = ()
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Dispatch:
    """An activity's state machine: `pc` is read from slot `pc`; then, in a loop, the
    case for the current pc runs. Each case ends with Goto (go on at another pc in the
    same tick), Stay (store the pc and leave: still running) or Leave (store pc 0 and
    leave with a result code into `result`). pc 0 (idle) runs nothing: result 0."""

    pc: int
    cases: list[tuple[int, str, list[Stmt]]]  # (pc, label, body)
    result: str
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Goto:
    pc: int
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Stay:
    pc: int
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Leave:
    code: Expr
    ref: SourceRef | None = field(default=None, compare=False)


@dataclass
class Comment:
    text: str
    ref: SourceRef | None = field(default=None, compare=False)


Stmt = (
    Assign
    | If
    | Prim
    | Attempt
    | Raise
    | Log
    | Request
    | EventMark
    | Return
    | CallStmt
    | Dispatch
    | Goto
    | Stay
    | Leave
    | Comment
)

# ---------------------------------------------------------------------------- declarations

SlotRole = Literal[
    "data",
    "shadow",
    "const",
    "param",
    "pc",
    "due",
    "fired",
    "prev",
    "wake",
    "nextwake",
    "status",
    "error",
    "mail",
    "block",
    "result",
    "count",
]
# The roles of control state (ticks, pcs, sites, counts): a back end may hold their
# INTEGER slots wider than INTEGER data (the C back end: int64_t).
CONTROL_ROLES: frozenset[str] = frozenset(get_args(SlotRole)) - {
    "data",
    "shadow",
    "const",
    "param",
    "fired",
    "prev",
}


@dataclass
class SlotDecl:
    index: int
    name: str  # readable: PickAndPlace/xAxis.pos, T3.wake, S9.A12.pc
    scalar: Scalar
    init: Any
    role: SlotRole
    ref: SourceRef | None = None
    thread: int = -1  # shadows and thread control: the owning thread
    committed: int = -1  # shadows: the committed slot they shadow


@dataclass
class Function:
    """`locals` declares every local the body reads or writes (params aside), in the
    order the lowering created them, each with its type: CONTROL, or a data leaf's
    Scalar. `check_locals` checks it; the back ends declare their locals from it."""

    name: str
    params: list[str]  # all INTEGER (held as CONTROL): the tick `k`, flags
    locals: dict[str, Scalar]
    body: list[Stmt]
    comment: str = ""
    ref: SourceRef | None = None
    thread: int = -1  # the thread it runs in (requests, logs and events go to its queues)


@dataclass
class ErrorSite:
    id: int
    code: str  # div_by_zero, overflow, range, domain, overrun, write_conflict, terminal, ...
    element: str  # path of the element: PickAndPlace/xAxis/sensor, PickAndPlace:t37
    ref: SourceRef | None
    message: str = ""


@dataclass
class EventSite:
    id: int
    element: str  # PickAndPlace:a20
    port: str  # missed
    ref: SourceRef | None


@dataclass
class CommitEntry:
    """A shared slot written by one thread: its shadow, the committed slot, and the
    other writers' shadows to refresh after publishing."""

    id: int
    thread: int
    shadow: int
    committed: int
    others: list[int]


@dataclass
class HalBinding:
    """A primitive device field bound to a channel of the target.

    A device is *polled* at step 1 of the ticks where one of the threads using it
    (`readers`: the threads reading or writing its fields) reacts; a status other than 0
    then raises the error `sites[status]` (once per change of status) in thread `user`.
    - std.PositionSensor x: polling writes read_position(channel) into `slot`;
      the status is position_status(channel).
    - std.LRSensor left/right: polling writes read_touch(channel).
    - std.Actuator u: step 5 writes the committed `slot` with write_actuator(channel, u)
      whenever it changed; the status is actuator_status(channel).
    Recording a trace publishes the sensors every tick (statuses are still polled only
    as above, so the program behaves the same with and without a trace).
    - `status` (std.PositionSensor; -1 for the others): a slot the runtime writes with
      the status at each poll. An action reading the field checks it before it computes
      anything and fails with the status's error site when it is a fault (no command from
      a faulted value, docs/language.md §9.5)."""

    symbol: str
    channel: int
    field: str
    slot: int
    device: str
    site: int  # error site of a status without a name
    user: int  # the thread whose control flow the fault is raised in
    readers: list[int] = field(default_factory=list)  # threads reading the field
    sites: dict[int, int] = field(default_factory=dict)  # status → its error site
    status: int = -1  # the slot holding the last polled status (std.PositionSensor)


@dataclass
class ThreadDecl:
    id: int
    path: str
    kind: str  # device, flow, path
    ref: SourceRef | None
    rate: tuple[int, int]  # (period, phase) in ticks; (1, 0) = every tick
    react: str  # function names
    start: str
    status: int  # slots (written by the runtime)
    wake: int
    nextwake: int
    err: tuple[int, int, int]  # error site, tick, event (via)
    mail: tuple[int, int, int]  # a pending asynchronous error: site, tick, event
    block: int = -1  # path threads: the block instance they belong to
    part: int = -1  # path threads: the part instance a terminal in them ends
    starter: int = -1  # the thread that starts it (woken when it ends)
    user: int = -1  # device threads: where their errors go
    flow_part: int = -1  # flow threads: the part instance whose own flow this is
    descendants: list[int] = field(default_factory=list)
    pcs: list[int] = field(default_factory=list)  # its activities' pc slots (for traces)


@dataclass
class BlockDecl:
    """A parallel block instance: its paths (threads), join, and its slots."""

    id: int
    name: str
    join: str
    paths: list[int]
    owner: int  # the thread that waits for it
    status: int  # slot: 0 running, 1 done, 2 error
    count: int  # slot: paths ended
    err: tuple[int, int, int]
    ref: SourceRef | None


@dataclass
class PartDecl:
    """A part instance whose result the runtime sets: a terminal reached in one of its
    paths ends it (its paths are aborted), or its own flow thread ended."""

    id: int
    path: str
    result: int  # slot: 0 running, else a result code
    err: tuple[int, int, int]
    threads: list[int]  # threads to abort when it ends from a path
    waiter: int  # the thread running its top scope / waiting for its chain


@dataclass
class SeqProgram:
    name: str
    document: str
    tick: float
    slots: list[SlotDecl]
    tables: list[list[int]]
    functions: dict[str, Function]
    threads: list[ThreadDecl]
    blocks: list[BlockDecl]
    parts: list[PartDecl]
    commit: list[CommitEntry]
    hal: list[HalBinding]
    errors: list[ErrorSite]
    events: list[EventSite]
    root: int  # the first thread
    program_part: int  # PartDecl of the program's own flow
    states: dict[int, dict[int, str]]  # pc slot → pc → label
    channels: dict[str, int]  # trace channel name → slot (program data, by path)
    conflicts: dict[int, int] = field(default_factory=dict)  # shared slot → write-conflict site
    notes: list[str] = field(default_factory=list)
    # tunable lowering: program parameter (`xAxis.Kp`) → its "param" slot, which holds
    # the compiled value from the start and is written only from outside (the FMU)
    params: dict[str, int] = field(default_factory=dict)


def expr_locals(e: Expr) -> Iterator[str]:
    """The locals an expression reads, in evaluation order."""
    if isinstance(e, Local):
        yield e.name
    elif isinstance(e, Table | CheckIndex):
        yield from expr_locals(e.index)
    elif isinstance(e, Un):
        yield from expr_locals(e.arg)
    elif isinstance(e, Bin):
        yield from expr_locals(e.a)
        yield from expr_locals(e.b)
    elif isinstance(e, Call):
        for a in e.args:
            yield from expr_locals(a)
    elif isinstance(e, Select):
        yield from expr_locals(e.cond)
        yield from expr_locals(e.a)
        yield from expr_locals(e.b)


def stmt_locals(s: Stmt) -> Iterator[str]:
    """The locals one statement reads or writes itself (not those of the bodies it holds)."""
    exprs: list[Expr] = []
    if isinstance(s, Assign):
        if isinstance(s.dst, LLocal):
            yield s.dst.name
        elif isinstance(s.dst, LTable):
            exprs.append(s.dst.index)
        exprs.append(s.value)
    elif isinstance(s, If):
        exprs.append(s.cond)
    elif isinstance(s, Prim):
        exprs += [e for es in s.inputs.values() for e in es]
        yield from (n for names in s.outputs.values() for n in names)
        yield s.event
    elif isinstance(s, Attempt):
        yield s.error
    elif isinstance(s, Request | CallStmt):
        exprs += s.args
        if isinstance(s, CallStmt) and s.dst:
            yield s.dst
    elif isinstance(s, Return | Leave):
        exprs.append(s.value if isinstance(s, Return) else s.code)
    elif isinstance(s, Dispatch):
        yield s.result
    for e in exprs:
        yield from expr_locals(e)


def check_locals(prog: SeqProgram) -> SeqProgram:
    """The IR is complete: every local a function reads or writes is one of its params or
    declared in its `locals` (raises CodegenError naming the function and the local).
    Returns the program (the pass driver runs it after the lowering)."""
    for f in prog.functions.values():
        known = set(f.params) | set(f.locals)
        for s in walk(f.body):
            for name in stmt_locals(s):
                if name not in known:
                    raise CodegenError(
                        f"the local {name!r} of {f.name} is neither a param nor declared", f.ref
                    )
    return prog


def walk(body: list[Stmt]) -> Iterator[Stmt]:
    """Every statement of a body, nested ones included, in order: a statement before the
    bodies it holds (an If's then and else, an Attempt's body and handler, a Dispatch's
    cases). The one walk over the statement tree; a back end that needs more than the
    statements (the branch a statement is on) writes its own recursion."""
    for s in body:
        yield s
        if isinstance(s, If):
            yield from walk(s.then)
            yield from walk(s.orelse)
        elif isinstance(s, Attempt):
            yield from walk(s.body)
            yield from walk(s.handler)
        elif isinstance(s, Dispatch):
            for _pc, _label, case in s.cases:
                yield from walk(case)


def sub_exprs(e: Expr) -> tuple[Expr, ...]:
    """The operands of an expression (its direct subexpressions), in evaluation order."""
    if isinstance(e, Table | CheckIndex):
        return (e.index,)
    if isinstance(e, Un):
        return (e.arg,)
    if isinstance(e, Bin):
        return (e.a, e.b)
    if isinstance(e, Call):
        return e.args
    if isinstance(e, Select):
        return (e.cond, e.a, e.b)
    return ()


def stmt_exprs(s: Stmt) -> list[Expr]:
    """The expressions a statement holds itself (not those of the statements nested in
    it): an Assign's value and table index, an If's condition, a Prim's inputs, ..."""
    if isinstance(s, Assign):
        return [s.value, s.dst.index] if isinstance(s.dst, LTable) else [s.value]
    if isinstance(s, If):
        return [s.cond]
    if isinstance(s, Prim):
        return [e for es in s.inputs.values() for e in es]
    if isinstance(s, Request | CallStmt):
        return list(s.args)
    if isinstance(s, Return):
        return [s.value]
    if isinstance(s, Leave):
        return [s.code]
    return []


def walk_expr(e: Expr) -> Iterator[Expr]:
    """An expression and every subexpression of it, an operator before its operands."""
    yield e
    for x in sub_exprs(e):
        yield from walk_expr(x)


def stamp_expr(e: Expr, ref: SourceRef | None) -> Expr:
    """`e` with `ref` on every node of it that has none (a copy where something changes:
    expressions are immutable and may be shared, so a stamp never alters another use)."""
    changes: dict[str, Any] = {}
    if e.ref is None and ref is not None:
        changes["ref"] = ref
    if isinstance(e, Table | CheckIndex):
        x = stamp_expr(e.index, ref)
        if x is not e.index:
            changes["index"] = x
    elif isinstance(e, Un):
        x = stamp_expr(e.arg, ref)
        if x is not e.arg:
            changes["arg"] = x
    elif isinstance(e, Bin | Select):
        names = ("a", "b") if isinstance(e, Bin) else ("cond", "a", "b")
        for name in names:
            old = getattr(e, name)
            x = stamp_expr(old, ref)
            if x is not old:
                changes[name] = x
    elif isinstance(e, Call):
        args = tuple(stamp_expr(x, ref) for x in e.args)
        if any(x is not y for x, y in zip(args, e.args, strict=True)):
            changes["args"] = args
    return replace(e, **changes) if changes else e


def stamp(body: list[Stmt], ref: SourceRef | None) -> list[Stmt]:
    """Give every statement of `body` that has no source reference yet the reference
    `ref`, and every expression and nested statement without one the reference of the
    statement holding it; returns `body`. The lowering stamps what it makes for a diagram
    element with that element's reference, innermost element first, so what an inner
    element stamped stays (docs/codegen.md, source locations). Statements are changed in
    place, expressions replaced by stamped copies (they are immutable and may be shared)."""
    for s in body:
        if s.ref is None:
            s.ref = ref
        r = s.ref
        if isinstance(s, Assign):
            s.value = stamp_expr(s.value, r)
            if isinstance(s.dst, LTable):
                s.dst = replace(s.dst, index=stamp_expr(s.dst.index, r))
        elif isinstance(s, If):
            s.cond = stamp_expr(s.cond, r)
            stamp(s.then, r)
            stamp(s.orelse, r)
        elif isinstance(s, Prim):
            s.inputs = {p: [stamp_expr(e, r) for e in es] for p, es in s.inputs.items()}
        elif isinstance(s, Request | CallStmt):
            s.args = tuple(stamp_expr(e, r) for e in s.args)
        elif isinstance(s, Return):
            s.value = stamp_expr(s.value, r)
        elif isinstance(s, Leave):
            s.code = stamp_expr(s.code, r)
        elif isinstance(s, Attempt):
            stamp(s.body, r)
            stamp(s.handler, r)
        elif isinstance(s, Dispatch):
            for _pc, _label, case in s.cases:
                stamp(case, r)
    return body


# ---------------------------------------------------------------------------- printer


def expr_text(e: Expr) -> str:
    if isinstance(e, Const):
        return format_value(e.scalar, e.value)
    if isinstance(e, Slot):
        return f"S[{e.index}]"
    if isinstance(e, Local):
        return e.name
    if isinstance(e, Tick):
        return "k"
    if isinstance(e, Now):
        return "NOW"
    if isinstance(e, Table):
        return f"S[T{e.table}[{expr_text(e.index)} <{e.length} !{e.site}]]"
    if isinstance(e, Un):
        return f"{e.op}({expr_text(e.arg)})"
    if isinstance(e, Bin):
        site = f" !{e.site}" if e.site >= 0 else ""
        return f"({expr_text(e.a)} {e.op}.{e.kind[0].lower()} {expr_text(e.b)}{site})"
    if isinstance(e, Call):
        site = f" !{e.site}" if e.site >= 0 else ""
        return f"{e.func}({', '.join(expr_text(a) for a in e.args)}{site})"
    if isinstance(e, Select):
        return f"({expr_text(e.cond)} ? {expr_text(e.a)} : {expr_text(e.b)})"
    if isinstance(e, CheckIndex):
        return f"check({expr_text(e.index)} <{e.length} !{e.site})"
    raise TypeError(e)


def lvalue_text(lv: LValue) -> str:
    if isinstance(lv, LSlot):
        return f"S[{lv.index}]"
    if isinstance(lv, LLocal):
        return lv.name
    return f"S[T{lv.table}[{expr_text(lv.index)} <{lv.length} !{lv.site}]]"


def stmt_lines(s: Stmt, ind: str, prog: SeqProgram | None = None) -> list[str]:
    def slot(i: int) -> str:
        return f"  # {prog.slots[i].name}" if prog is not None else ""

    if isinstance(s, Assign):
        chk = f" check {s.check.describe()} !{s.site}" if s.check is not None else ""
        note = slot(s.dst.index) if isinstance(s.dst, LSlot) else ""
        return [f"{ind}{lvalue_text(s.dst)} := {expr_text(s.value)}{chk}{note}"]
    if isinstance(s, If):
        out = [f"{ind}if {expr_text(s.cond)}:"]
        for x in s.then:
            out += stmt_lines(x, ind + "  ", prog)
        if s.orelse:
            out.append(f"{ind}else:")
            for x in s.orelse:
                out += stmt_lines(x, ind + "  ", prog)
        return out
    if isinstance(s, Prim):
        ins = "; ".join(
            f"{p}=[{', '.join(expr_text(e) for e in es)}]" for p, es in s.inputs.items()
        )
        outs = "; ".join(f"{p}=[{', '.join(ls)}]" for p, ls in s.outputs.items())
        attrs = ", ".join(
            f"{k}=S[{s.params[k]}]" if k in s.params else f"{k}={format_value(sc, v) if sc else v}"
            for k, (v, sc) in sorted(s.attrs.items())
        )
        n = f" n={s.length}" if s.length is not None else ""
        return [
            f"{ind}prim {s.symbol}{n} [{attrs}] ({s.instance}) !{s.site}",
            f"{ind}  in  {ins}",
            f"{ind}  out {outs}; event -> {s.event} of {s.events}",
        ]
    if isinstance(s, Attempt):
        out = [f"{ind}attempt:"]
        for x in s.body:
            out += stmt_lines(x, ind + "  ", prog)
        out.append(f"{ind}on error {s.error}:")
        for x in s.handler:
            out += stmt_lines(x, ind + "  ", prog)
        return out
    if isinstance(s, Raise):
        return [f"{ind}raise !{s.site}"]
    if isinstance(s, Log):
        return [f"{ind}log C{s.entry}"]
    if isinstance(s, Request):
        return [f"{ind}request {s.kind}({', '.join(expr_text(a) for a in s.args)})"]
    if isinstance(s, EventMark):
        return [f"{ind}event E{s.event}"]
    if isinstance(s, Return):
        return [f"{ind}return {expr_text(s.value)}"]
    if isinstance(s, CallStmt):
        call = f"{s.function}({', '.join(expr_text(a) for a in s.args)})"
        return [f"{ind}{s.dst} := {call}" if s.dst else f"{ind}{call}"]
    if isinstance(s, Dispatch):
        out = [f"{ind}dispatch pc S[{s.pc}] -> {s.result}:"]
        for pc, label, body in s.cases:
            out.append(f"{ind}  pc {pc}: # {label}")
            for x in body:
                out += stmt_lines(x, ind + "    ", prog)
        return out
    if isinstance(s, Goto):
        return [f"{ind}goto {s.pc}"]
    if isinstance(s, Stay):
        return [f"{ind}stay {s.pc}"]
    if isinstance(s, Leave):
        return [f"{ind}leave {expr_text(s.code)}"]
    if isinstance(s, Comment):
        return [f"{ind}-- {s.text}"]
    raise TypeError(s)


def print_seq(prog: SeqProgram, refs: bool = True) -> str:
    """The program as text (`dualflow gen --dump lower`). `refs`: each function's
    reference under its head, and `  @ref` after a statement whose source reference
    differs from the one in force before it (docs/codegen.md, source locations)."""
    out = [f"sequential program {prog.name}  tick {prog.tick:g} s  root T{prog.root}", ""]
    out.append(f"slots ({len(prog.slots)}):")
    for s in prog.slots:
        extra = ""
        if s.role == "shadow":
            extra = f"  shadow of S[{s.committed}] for T{s.thread}"
        out.append(
            f"  S[{s.index}] {s.role:8} {s.scalar.describe():8} = "
            f"{format_value(s.scalar, s.init):8} {s.name}{extra}"
        )
    if prog.tables:
        out.append("tables:")
        for i, t in enumerate(prog.tables):
            out.append(f"  T{i} = {t}")
    out.append("threads:")
    for t in prog.threads:
        rate = "every tick" if t.rate[0] == 1 else f"every {t.rate[0]} from {t.rate[1]}"
        out.append(
            f"  T{t.id} {t.kind:6} {t.path} [{rate}] react={t.react} start={t.start} "
            f"status=S[{t.status}] wake=S[{t.wake}] err=S{list(t.err)} mail=S{list(t.mail)} "
            f"block={t.block} part={t.part} starter={t.starter} user={t.user} "
            f"flow_part={t.flow_part} descendants={t.descendants}  # {ref_text(t.ref)}"
        )
    out.append("blocks:")
    for b in prog.blocks:
        out.append(
            f"  B{b.id} {b.name} join {b.join} paths={b.paths} owner=T{b.owner} "
            f"status=S[{b.status}] count=S[{b.count}] err=S{list(b.err)}"
        )
    out.append("parts:")
    for p in prog.parts:
        out.append(
            f"  P{p.id} {p.path} result=S[{p.result}] err=S{list(p.err)} abort={p.threads} "
            f"waiter=T{p.waiter}"
        )
    out.append("commit:")
    for c in prog.commit:
        out.append(f"  C{c.id} T{c.thread}: S[{c.committed}] := S[{c.shadow}]; refresh {c.others}")
    out.append("hal:")
    for h in prog.hal:
        out.append(
            f"  {h.symbol}[{h.channel}].{h.field} <-> S[{h.slot}] ({h.device}) faults "
            f"{ {st: f'!{x}' for st, x in h.sites.items()} } -> T{h.user} readers={h.readers}"
        )
    if prog.conflicts:
        out.append(
            "write conflicts: " + ", ".join(f"S[{c}] !{x}" for c, x in prog.conflicts.items())
        )
    out.append("error sites:")
    for e in prog.errors:
        out.append(f"  !{e.id} {e.code} {e.element}  # {ref_text(e.ref)}")
    out.append("event sites:")
    for ev in prog.events:
        out.append(f"  E{ev.id} {ev.element}.{ev.port}")
    for f in prog.functions.values():
        out.append("")
        head = f"function {f.name}({', '.join(f.params)})"
        if f.locals:
            head += "  locals " + ", ".join(f"{n}:{s.kind}" for n, s in f.locals.items())
        out.append(head + (f"  # {f.comment}" if f.comment else ""))
        if refs:
            out.append(f"  @{ref_text(f.ref)}")
        lines: list[str] = []
        for s in f.body:
            lines += stmt_lines(s, "  ", prog)
        out += _with_refs(lines, f.body, ref_text(f.ref)) if refs else lines
    return "\n".join(out) + "\n"


def _with_refs(lines: list[str], body: list[Stmt], current: str) -> list[str]:
    """The printed lines of `body` with `  @ref` after the first line of each statement
    whose reference differs from the one in force before it (in reading order)."""
    firsts: dict[int, str] = {}
    row = 0

    def visit(stmts: list[Stmt], ind: str) -> None:
        nonlocal row, current
        for s in stmts:
            text = ref_text(s.ref)
            if text != current:
                firsts[row] = text
                current = text
            row += 1  # the statement's own first line
            if isinstance(s, If):
                visit(s.then, ind + "  ")
                if s.orelse:
                    row += 1  # else:
                    visit(s.orelse, ind + "  ")
            elif isinstance(s, Attempt):
                visit(s.body, ind + "  ")
                row += 1  # on error
                visit(s.handler, ind + "  ")
            elif isinstance(s, Dispatch):
                for _pc, _label, case in s.cases:
                    row += 1  # pc N:
                    visit(case, ind + "    ")
            elif isinstance(s, Prim):
                row += 2  # in, out
            else:
                row += len(stmt_lines(s, ind)) - 1

    visit(body, "  ")
    assert row == len(lines)
    return [f"{line}  @{firsts[i]}" if i in firsts else line for i, line in enumerate(lines)]
