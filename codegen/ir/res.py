"""The resolved program (`ResProgram`), what pass `resolve` (codegen/doc2res/)
makes of a checked document: part instances by path, datums and their scalar leaves
(`Loc`), every connection resolved to leaves; and its printer (`print_res`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from blocks import SourceRef
from blocks import expr as ex
from blocks import types as ty

from .._common import Scalar, format_value


@dataclass(frozen=True)
class Loc:
    """One scalar leaf of a datum."""

    datum: int
    leaf: int


@dataclass(frozen=True)
class Const:
    """A constant scalar (machine value)."""

    value: Any
    scalar: Scalar


Src = Loc | Const

DatumKind = Literal["variable", "field", "port", "wire", "private"]


@dataclass(frozen=True)
class HalField:
    """A field of a primitive device bound to a hardware channel by the target."""

    symbol: str  # std.PositionSensor, std.Actuator, std.LRSensor
    channel: int
    field: str
    direction: Literal["in", "out"]  # seen from the device: `in` = written by users


@dataclass
class Datum:
    id: int
    path: str  # PickAndPlace/xAxis.pos, PickAndPlace/MoveP1.origin
    kind: DatumKind
    type: ty.Type
    leaves: list[tuple[tuple[str | int, ...], Scalar]]
    init: list[Any]  # machine values, one per leaf
    ref: SourceRef
    hal: HalField | None = None
    owner: str = ""  # path of the part instance holding it

    def leaf_name(self, i: int) -> str:
        path = self.leaves[i][0]
        return self.path + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


@dataclass
class PortIO:
    """A port of a function instance as the caller sees it."""

    name: str
    type: ty.Type
    flow: str
    direction: Literal["input", "output"]
    bidirectional: bool
    scalars: list[Scalar]
    srcs: list[Src | None] = field(default_factory=list)  # inputs: one source per leaf
    dsts: list[list[Loc]] = field(default_factory=list)  # outputs: the sinks of each leaf


@dataclass
class Copy:
    """A copy between leaves at the start or end of a composite execution."""

    dst: list[Loc]
    src: Src


@dataclass
class Name:
    """What a name in an expression of a part denotes: a value made of leaves."""

    type: ty.Type
    srcs: list[Src]  # in leaf order (for outputs: the first sink of each leaf)


@dataclass
class External:
    name: str
    condition: ex.TypedExpr | None
    source: str | None
    text: str = ""


@dataclass
class ResNode:
    id: str
    kind: str
    scope: str | None
    ref: SourceRef
    out: dict[str, str | None]  # every out-port → target node id (None: unconnected)
    roles: dict[str, str]  # out-port → role (event, error, external, branch, ...)
    # action
    instances: list[str] = field(default_factory=list)  # part paths, in execution order
    external: list[External] = field(default_factory=list)
    # case: (branch id, condition); wait: (condition id, condition | None, source | None)
    branches: list[tuple[str, ex.TypedExpr, str]] = field(default_factory=list)
    conditions: list[tuple[str, ex.TypedExpr | None, str | None, str]] = field(default_factory=list)
    # parallel
    join: str = "all"
    paths: list[tuple[str, str]] = field(default_factory=list)  # (path id, name)
    # source
    period: int = 0  # ticks
    phase: int = 0
    interrupt: ex.TypedExpr | None = None
    trigger_text: str = ""
    # terminal
    event: str = ""


@dataclass
class ResFlow:
    view: str
    nodes: dict[str, ResNode]
    starts: dict[str | None, str]  # scope → its start node
    scopes: list[str | None]  # None (the view) and every path id
    path_names: dict[str, str]  # path id → name
    path_block: dict[str, str]  # path id → the parallel node holding it

    def scope_nodes(self, scope: str | None) -> list[ResNode]:
        return [n for n in self.nodes.values() if n.scope == scope]


PartKind = Literal["program", "function", "device"]
ImplKind = Literal["composite", "primitive", "generic"]


@dataclass
class ResPart:
    path: str
    name: str
    kind: PartKind
    impl: ImplKind
    decl: str  # qualified declaration (std.Servo) or the program's name
    symbol: str  # primitive symbol (std.PI) or ""
    document: str  # the document holding the declaration
    ref: SourceRef  # the instance (or device) node in the parent's view
    parent: str | None
    attrs: dict[str, tuple[Any, Scalar | None]]  # folded: name → (machine value, scalar)
    length: int | None = None
    events: list[str] = field(default_factory=list)  # with `error`
    children: list[str] = field(default_factory=list)
    # a function instance's ports (what its caller connects)
    ports: dict[str, PortIO] = field(default_factory=dict)
    # composite function instance: discrete ports copied at start / end (docs/language.md §9.3)
    copy_in: list[Copy] = field(default_factory=list)
    copy_out: list[Copy] = field(default_factory=list)
    # device: its fields (name → datum id)
    fields: dict[str, int] = field(default_factory=dict)
    # composite: names for expressions, and the control flow
    names: dict[str, Name] = field(default_factory=dict)
    flow: ResFlow | None = None
    dataflow_view: str = ""
    uses: list[str] = field(default_factory=list)  # device paths, in uses-list order
    # generic expression evaluator: output port → formula (typed, over the inputs)
    formulas: dict[str, ex.TypedExpr] = field(default_factory=dict)
    formula_text: dict[str, str] = field(default_factory=dict)
    input_types: dict[str, ty.Type] = field(default_factory=dict)
    # tunable elaboration (docs/fmu.md, "Parameters"): attribute → the program parameter
    # whose value it is, unchanged (a primitive reads it from the instance's state)
    params: dict[str, str] = field(default_factory=dict)

    @property
    def primitive_device(self) -> bool:
        return self.kind == "device" and self.impl == "primitive"


@dataclass
class ResProgram:
    name: str
    document: str
    tick: float
    parts: dict[str, ResPart]  # by path, in elaboration order (pre-order)
    datums: list[Datum]
    overrides: dict[str, str]
    # tunable elaboration: the parameters a primitive reads unchanged and nothing folds
    # (ResPart.params), by name (`xAxis.Kp`); empty otherwise
    tunable: set[str] = field(default_factory=set)

    @property
    def root(self) -> ResPart:
        return next(iter(self.parts.values()))

    def loc_name(self, src: Src | None) -> str:
        if src is None:
            return "(unconnected)"
        if isinstance(src, Const):
            return format_value(src.scalar, src.value)
        return self.datums[src.datum].leaf_name(src.leaf)


def path_text(path: list[Any]) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


# ---------------------------------------------------------------------------- printer


def print_res(prog: ResProgram) -> str:
    """The resolved program as text: datums, then every part instance with its folded
    attributes, ports, copies and control flow."""
    out = [f"resolved program {prog.name}  tick {prog.tick:g} s"]
    if prog.overrides:
        out.append("overrides: " + ", ".join(f"{k}={v}" for k, v in sorted(prog.overrides.items())))
    out.append("")
    out.append("datums:")
    for d in prog.datums:
        hal = f"  hal {d.hal.symbol}[{d.hal.channel}].{d.hal.field}" if d.hal else ""
        init = ", ".join(format_value(s, v) for (_p, s), v in zip(d.leaves, d.init, strict=True))
        out.append(
            f"  d{d.id} {d.kind:8} {d.path}: {ty.format_type(d.type)} = [{init}]{hal}  # {d.ref}"
        )
    for part in prog.parts.values():
        out.append("")
        head = f"part {part.path}: {part.kind} {part.impl} {part.decl}"
        if part.symbol:
            head += f" ({part.symbol})"
        if part.length is not None:
            head += f" length {part.length}"
        out.append(head + f"  # {part.ref}")
        if part.attrs:
            attrs = ", ".join(
                f"{k}={format_value(s, v) if s else v}"
                for k, (v, s) in sorted(part.attrs.items())
                if k != "tick"
            )
            if attrs:
                out.append(f"  attributes: {attrs}")
        for p in part.ports.values():
            desc = f"  {p.direction} {p.name}: {ty.format_type(p.type)} {p.flow}"
            if p.bidirectional:
                desc += " bidirectional"
            if p.direction == "input":
                desc += " <- " + ", ".join(prog.loc_name(s) for s in p.srcs)
            else:
                desc += " -> " + ", ".join(
                    "{" + ", ".join(prog.loc_name(d) for d in ds) + "}" for ds in p.dsts
                )
            out.append(desc)
        for c in part.copy_in:
            out.append(
                f"  copy in  {', '.join(prog.loc_name(d) for d in c.dst)} := {prog.loc_name(c.src)}"
            )
        for c in part.copy_out:
            out.append(
                f"  copy out {', '.join(prog.loc_name(d) for d in c.dst)} := {prog.loc_name(c.src)}"
            )
        for name, f in part.formula_text.items():
            out.append(f"  formula {name} = {f}")
        if part.uses:
            out.append(f"  uses: {', '.join(part.uses)}")
        if part.flow is not None:
            for n in part.flow.nodes.values():
                out.append("  " + _node_text(n))
    return "\n".join(out) + "\n"


def _node_text(n: ResNode) -> str:
    scope = f"[{n.scope}] " if n.scope else ""
    detail = ""
    if n.kind == "action":
        detail = " " + ", ".join(n.instances)
        for e in n.external:
            detail += f" | external {e.name}: {e.text or e.source}"
    elif n.kind == "case":
        detail = " " + "; ".join(f"{b}: {t}" for b, _c, t in n.branches)
    elif n.kind == "wait":
        detail = " " + "; ".join(f"{i}: {t or s}" for i, _c, s, t in n.conditions)
    elif n.kind == "parallel":
        detail = f" join {n.join}: " + ", ".join(name for _i, name in n.paths)
    elif n.kind == "source":
        detail = f" {n.trigger_text}"
        if n.interrupt is None:
            detail += f" = every {n.period} ticks from {n.phase}"
    elif n.kind == "terminal":
        detail = f" {n.event}"
    outs = ", ".join(f"{p}->{t}" for p, t in n.out.items() if t is not None)
    return f"{scope}{n.id} {n.kind}{detail}" + (f"  ({outs})" if outs else "")
