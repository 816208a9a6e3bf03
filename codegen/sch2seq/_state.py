"""Pass `lower`: the state every part of the lowering shares (`LowerState`: the
program read, the slots, tables, sites and functions written) and its helpers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from blocks import SourceRef
from blocks import types as ty

from .._common import CodegenError, Scalar
from ..ir.res import Loc, ResPart, ResProgram
from ..ir.sch import SchProgram
from ..ir.seq import (
    CONTROL,
    BlockDecl,
    CommitEntry,
    Const,
    ErrorSite,
    EventSite,
    Function,
    PartDecl,
    Raise,
    SlotDecl,
    Stmt,
    stamp,
)
from ..ir.thr import Scope, ThrProgram

INT = Scalar("INTEGER")
CTL = CONTROL  # the type of control locals (result codes, error sites, event indices)
BOOL = Scalar("BOOLEAN")
REAL = Scalar("REAL")
HAL = -1  # the target's HAL, as an accessor


def C(v: int) -> Const:
    return Const(v, INT)


@dataclass
class _Access:
    readers: set[int] = field(default_factory=set)
    writers: set[int] = field(default_factory=set)


class LowerState:
    """The state of one lowering, shared by its parts (the mixins of `_Lower` in
    codegen/sch2seq/__init__.py): each part reads and writes these attributes and calls
    the others' methods through `self`. `__init__` sets what the program read and the
    outputs collected so far; `Slots.alloc_control` sets the control slots."""

    # what is lowered
    sch: SchProgram
    thr: ThrProgram
    res: ResProgram
    # what the program gets (SeqProgram's fields)
    slots: list[SlotDecl]
    tables: list[list[int]]
    table_ids: dict[tuple[int, ...], int]
    errors: list[ErrorSite]
    error_ids: dict[tuple[str, str], int]
    events: list[EventSite]
    event_ids: dict[tuple[str, str], int]
    functions: dict[str, Function]
    fn_locals: dict[str, Scalar]  # the locals created for the function being built
    commit: list[CommitEntry]
    states: dict[int, dict[int, str]]
    # data: accesses (_access.py) and slots (_slots.py)
    access: dict[Loc, _Access]
    committed: dict[Loc, int]
    shadow: dict[tuple[Loc, int], tuple[int, int]]  # (loc, thread) → (slot, entry)
    const_slots: dict[tuple[object, str], int]
    param_slots: dict[str, int]  # tunable lowering: parameter → its slot
    # control slots, per thread, activity, scope timer and interrupt (Slots.alloc_control)
    t_status: dict[int, int]
    t_wake: dict[int, int]
    t_nw: dict[int, int]
    t_err: dict[int, tuple[int, int, int]]
    t_mail: dict[int, tuple[int, int, int]]
    a_pc: dict[int, int]
    due: dict[tuple[int, str], int]
    fired: dict[tuple[int, str], int]
    prev: dict[tuple[int, str], int]
    blocks: list[BlockDecl]
    block_of: dict[tuple[int, str], BlockDecl]
    parts: list[PartDecl]
    part_decl: dict[str, PartDecl]
    # std.PositionSensor datums: the slot of their polled status (Threads.alloc_hal_status),
    # and the Raise statements of the guards reading it, with (code, device)
    hal_status: dict[int, int]
    guard_raises: list[tuple[Raise, str, str]]

    def __init__(self, sch: SchProgram) -> None:
        self.sch = sch
        self.thr = sch.thr
        self.res = sch.thr.res
        self.slots = []
        self.tables = []
        self.table_ids = {}
        self.errors = []
        self.error_ids = {}
        self.events = []
        self.event_ids = {}
        self.functions = {}
        self.fn_locals = {}
        self.commit = []
        self.access = {}
        self.committed = {}
        self.shadow = {}
        self.const_slots = {}
        self.param_slots = {}
        self.hal_status = {}
        self.guard_raises = []
        self.states = {}

    # ---- helpers ---------------------------------------------------------------------

    def slot(self, name: str, scalar: Scalar, init: object, role: str, **kw: object) -> int:
        i = len(self.slots)
        self.slots.append(SlotDecl(i, name, scalar, init, role, **kw))  # type: ignore[arg-type]
        return i

    def site(self, code: str, element: str, ref: SourceRef, message: str = "") -> int:
        """The error site of `code` at `element` (one per pair): `ref` is the diagram
        element a run-time error there names (docs/codegen.md, source locations)."""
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

    def local(self, name: str, scalar: Scalar) -> str:
        """Declare a local of the function being built (its body is built before the
        next function's): `take_locals` hands it to the Function."""
        got = self.fn_locals.setdefault(name, scalar)
        if got != scalar:
            raise CodegenError(f"the local {name!r} declared as {got.kind} and {scalar.kind}")
        return name

    def take_locals(self, fixed: dict[str, Scalar]) -> dict[str, Scalar]:
        """The locals of the function just built: `fixed` and those declared by `local`
        since the previous function."""
        out = {**fixed, **self.fn_locals}
        self.fn_locals = {}
        return out

    def control_local(self, name: str) -> str:
        """Declare a control local (an event index, a result code): CONTROL."""
        return self.local(name, CONTROL)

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

    # ---- source locations (docs/codegen.md, source locations) --------------------------

    def at(self, ref: SourceRef | None, stmts: list[Stmt]) -> list[Stmt]:
        """`stmts`, made for the diagram element at `ref`: every statement and expression
        in them that no inner element has claimed gets `ref`. Each part of the lowering
        calls it where it lowers one element (an instance, a node, a transition, a timer,
        an interrupt); `_Lower.run` stamps what is left with its function's reference."""
        return stamp(stmts, ref)


def port_ref(ref: SourceRef, port: str) -> SourceRef:
    """The reference of one out-port of an element (a transition leaves by it)."""
    return ref.model_copy(update={"port": port})


def data_local(instance: str, port: str, leaf: int) -> str:
    """The local of one leaf of an instance's port: `<instance>.<port>.<leaf>`. Instance
    and port names are identifiers (the checker's N011), so no two leaves share a name and
    none equals a control local (`r`, `e`, `q`, ...); the back ends give each local an
    identifier of its own (codegen/backends/names.py)."""
    return f"{instance}.{port}.{leaf}"


def _lang_type(s: Scalar) -> ty.Type:
    if s.kind == "ENUM":
        return ty.EnumType(name=s.name or "E", values=s.values)
    if s.kind == "STRING":
        return ty.ScalarType("STRING", s.capacity or None)
    return ty.PREDEFINED[s.kind]
