"""The document model: one JSON document per program or library (docs/language.md, docs/editor.md).

Every element has a stable id (never reused within a document's lineage) and, where the
language gives it one, a name. Layout lives in `Document.layout`, keyed by view id and
element id, apart from the logical content, so two revisions can be diffed logically.

References between elements are by id (`Endpoint.node`, `Action.instances`, …); names
are for people. Type expressions are strings in the small grammar of `_types`
(`REAL`, `ARRAY 3 OF REAL`, `ARRAY OF REAL`); expressions are strings in the grammar of
`_expr`. Both are checked by the checker, not here: a document with a bad expression is
still a document (it is what the user drew), it just carries diagnostics.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

FORMAT = "dualflow"
FORMAT_VERSION = 1

Id = Annotated[str, StringConstraints(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")]
Name = Annotated[str, StringConstraints(min_length=1, max_length=64)]
TypeText = Annotated[str, StringConstraints(min_length=1, max_length=200)]
ExprText = Annotated[str, StringConstraints(max_length=2000)]
# Every size and count of a document has a bound (docs/api.md "Bounds"), said in the
# JSON Schema: generous for what people draw, small enough that no single field makes the
# server do unbounded work.
MAX_ITEMS = 1_000  # ports, fields, attributes, events, enum values, branches, conditions
MAX_DECLS = 10_000  # declarations of one kind in a document; instances of one action
MAX_ELEMENTS = 1_000_000  # nodes and connections of a view (the JSON body bound is the same)
MAX_PATH = 64  # steps of a port path; `uses` entries are bounded by MAX_ELEMENTS
MAX_INDEX = 1_000_000  # an array index (array lengths are at most that)
DocText = Annotated[str, StringConstraints(max_length=10_000)]
VersionText = Annotated[str, StringConstraints(max_length=64)]
# Layout coordinates and sizes, in the editor's pixels.
Coordinate = Annotated[float, Field(ge=-1e9, le=1e9)]
# A JSON literal: the value of a constant, a type default, a variable's initial value.
Value = Any


class _Element(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=True)


# --------------------------------------------------------------------------------------
# Types (docs/language.md §2)


class EnumTypeDecl(_Element):
    id: Id
    kind: Literal["enum"] = "enum"
    name: Name
    values: Annotated[list[Name], Field(max_length=MAX_ITEMS)]
    default: Name | None = None


class SubrangeTypeDecl(_Element):
    id: Id
    kind: Literal["subrange"] = "subrange"
    name: Name
    base: TypeText
    low: Value
    high: Value
    default: Value | None = None


class RecordField(_Element):
    name: Name
    type: TypeText
    default: Value | None = None


class RecordTypeDecl(_Element):
    id: Id
    kind: Literal["record"] = "record"
    name: Name
    fields: Annotated[list[RecordField], Field(max_length=MAX_ITEMS)]


class ArrayTypeDecl(_Element):
    id: Id
    kind: Literal["array"] = "array"
    name: Name
    length: Annotated[int, Field(ge=1, le=1_000_000)]
    element: TypeText
    default: Value | None = None


class AliasTypeDecl(_Element):
    """Re-definition of an existing type that only changes its default."""

    id: Id
    kind: Literal["alias"] = "alias"
    name: Name
    base: TypeText
    default: Value


TypeDecl = Annotated[
    EnumTypeDecl | SubrangeTypeDecl | RecordTypeDecl | ArrayTypeDecl | AliasTypeDecl,
    Field(discriminator="kind"),
]


# --------------------------------------------------------------------------------------
# Attributes (docs/language.md §3)


class AttributeDecl(_Element):
    """A named, typed value fixed for a run. `value` is a constant expression (it may name
    other attributes); None means the attribute must be set where the part is used."""

    id: Id
    name: Name
    type: TypeText
    mode: Literal["local", "global"] = "global"
    value: ExprText | None = None
    doc: DocText = ""


# --------------------------------------------------------------------------------------
# Interfaces (docs/language.md §5, docs/language.md §6)


class PortDecl(_Element):
    id: Id
    name: Name
    type: TypeText
    flow: Literal["discrete", "continuous"] = "discrete"
    # Outputs only: read when an execution starts (an IN-OUT parameter).
    bidirectional: bool = False
    doc: DocText = ""


class FieldDecl(_Element):
    """A data field of a device type. `direction` is seen from the device: `in` is
    written by users and consumed by the device (a Servo's set point), `out` is published
    by the device (a sensor reading), `inout` both."""

    id: Id
    name: Name
    type: TypeText
    direction: Literal["in", "out", "inout"] = "inout"
    flow: Literal["discrete", "continuous"] = "continuous"
    doc: DocText = ""


class PrimitiveImpl(_Element):
    """Provided by a library: the Python and C bodies live with the code generators,
    under `symbol`; primitives are code and never travel through the web API."""

    kind: Literal["primitive"] = "primitive"
    symbol: Name


class CompositeImpl(_Element):
    kind: Literal["composite"] = "composite"
    dataflow: DataFlowView
    controlflow: ControlFlowView


Implementation = Annotated[PrimitiveImpl | CompositeImpl, Field(discriminator="kind")]


class FunctionDecl(_Element):
    id: Id
    name: Name
    doc: DocText = ""
    inputs: Annotated[list[PortDecl], Field(max_length=MAX_ITEMS)] = []
    outputs: Annotated[list[PortDecl], Field(max_length=MAX_ITEMS)] = []
    # Termination events; the first is the normal one. `error` is implicit (docs/language.md §9.5).
    events: Annotated[list[Name], Field(max_length=MAX_ITEMS)] = ["done"]
    attributes: Annotated[list[AttributeDecl], Field(max_length=MAX_ITEMS)] = []
    # A generic function (the expression evaluator) takes its ports and formulas from
    # each instance (`Instance.generic`).
    generic: bool = False
    implementation: Implementation | None = None


class DeviceTypeDecl(_Element):
    id: Id
    name: Name
    doc: DocText = ""
    fields: Annotated[list[FieldDecl], Field(max_length=MAX_ITEMS)] = []
    attributes: Annotated[list[AttributeDecl], Field(max_length=MAX_ITEMS)] = []
    implementation: Implementation | None = None


# --------------------------------------------------------------------------------------
# Data-flow view (docs/language.md §7)


class GenericOutput(_Element):
    port: PortDecl
    formula: ExprText


class GenericSpec(_Element):
    """Ports and formulas of one expression-evaluator instance."""

    inputs: Annotated[list[PortDecl], Field(max_length=MAX_ITEMS)] = []
    outputs: Annotated[list[GenericOutput], Field(max_length=MAX_ITEMS)] = []


class InstanceNode(_Element):
    id: Id
    kind: Literal["instance"] = "instance"
    name: Name
    # A declaration reference: `Name` (this document) or `lib.Name` (an import).
    function: Name
    # Attribute settings: constant expressions over the attributes visible here.
    attributes: Annotated[dict[Name, ExprText], Field(max_length=MAX_ITEMS)] = {}
    # The length of the interface's open arrays (`ARRAY OF T`: one length per instance,
    # e.g. the number of axes of a Move); None = inferred from the connections.
    array_length: Annotated[int, Field(ge=1, le=100_000)] | None = None
    generic: GenericSpec | None = None


class DeviceNode(_Element):
    id: Id
    kind: Literal["device"] = "device"
    name: Name
    device_type: Name
    attributes: Annotated[dict[Name, ExprText], Field(max_length=MAX_ITEMS)] = {}


class VariableNode(_Element):
    id: Id
    kind: Literal["variable"] = "variable"
    name: Name | None = None
    type: TypeText
    initial: Value | None = None


class ConstantNode(_Element):
    id: Id
    kind: Literal["constant"] = "constant"
    type: TypeText
    value: Value


class PortNode(_Element):
    """An interface port of the part being implemented (a function's input or output, a
    device type's field), drawn in its data-flow view."""

    id: Id
    kind: Literal["port"] = "port"
    port: Name


DataFlowNode = Annotated[
    InstanceNode | DeviceNode | VariableNode | ConstantNode | PortNode,
    Field(discriminator="kind"),
]

PathStep = Name | Annotated[int, Field(ge=0, le=MAX_INDEX)]


class Endpoint(_Element):
    """A port path: a node and a path into it (`inst.pos.x` is node `inst`, path
    `["pos", "x"]`; a variable itself has the empty path)."""

    node: Id
    path: Annotated[list[PathStep], Field(max_length=MAX_PATH)] = []


class Connection(_Element):
    id: Id
    source: Endpoint
    sinks: Annotated[list[Endpoint], Field(min_length=1, max_length=MAX_DECLS)]


class DataFlowView(_Element):
    id: Id
    nodes: Annotated[list[DataFlowNode], Field(max_length=MAX_ELEMENTS)] = []
    connections: Annotated[list[Connection], Field(max_length=MAX_ELEMENTS)] = []


# --------------------------------------------------------------------------------------
# Control-flow view (docs/language.md §8)


class _ScopedNode(_Element):
    id: Id
    # The parallel path this node belongs to; None is the view's top scope.
    scope: Id | None = None


class StartNode(_ScopedNode):
    kind: Literal["start"] = "start"


class ExternalEvent(_Element):
    """A condition the action cannot influence that aborts it: a boolean expression or
    an event of an event source (`source` names a source node)."""

    id: Id
    name: Name
    condition: ExprText | None = None
    source: Id | None = None


class ActionNode(_ScopedNode):
    kind: Literal["action"] = "action"
    # One function instance, or one whole data-triggered set (data-flow node ids).
    instances: Annotated[list[Id], Field(max_length=MAX_DECLS)]
    external: Annotated[list[ExternalEvent], Field(max_length=MAX_ITEMS)] = []


class CaseBranch(_Element):
    id: Id
    condition: ExprText


class CaseNode(_ScopedNode):
    kind: Literal["case"] = "case"
    branches: Annotated[list[CaseBranch], Field(max_length=MAX_ITEMS)] = []


class WaitCondition(_Element):
    id: Id
    condition: ExprText | None = None
    source: Id | None = None


class WaitNode(_ScopedNode):
    kind: Literal["wait"] = "wait"
    conditions: Annotated[list[WaitCondition], Field(max_length=MAX_ITEMS)] = []


class ParallelPath(_Element):
    id: Id
    name: Name | None = None


class ParallelNode(_ScopedNode):
    kind: Literal["parallel"] = "parallel"
    join: Literal["all", "first"] = "all"
    paths: Annotated[list[ParallelPath], Field(max_length=64)] = []


class TimerTrigger(_Element):
    kind: Literal["timer"] = "timer"
    period: ExprText
    phase: ExprText = "0.0"


class InterruptTrigger(_Element):
    kind: Literal["interrupt"] = "interrupt"
    condition: ExprText


Trigger = Annotated[TimerTrigger | InterruptTrigger, Field(discriminator="kind")]


class SourceNode(_ScopedNode):
    kind: Literal["source"] = "source"
    trigger: Trigger


class TerminalNode(_ScopedNode):
    kind: Literal["terminal"] = "terminal"
    event: Name


class EndNode(_ScopedNode):
    kind: Literal["end"] = "end"


class BodyNode(_ScopedNode):
    kind: Literal["body"] = "body"


ControlFlowNode = Annotated[
    StartNode
    | ActionNode
    | CaseNode
    | WaitNode
    | ParallelNode
    | SourceNode
    | TerminalNode
    | EndNode
    | BodyNode,
    Field(discriminator="kind"),
]


class FlowPort(_Element):
    """An out-port: `node` and the event (`port`) that leaves it. Port names: `out` for a
    start; an event name or external-event name for an action; a branch id or `else` for a
    case; a condition id for a wait; `done` for a parallel block; `event` for a source."""

    node: Id
    port: Name


class FlowConnection(_Element):
    id: Id
    source: FlowPort
    target: Id


class ControlFlowView(_Element):
    id: Id
    nodes: Annotated[list[ControlFlowNode], Field(max_length=MAX_ELEMENTS)] = []
    connections: Annotated[list[FlowConnection], Field(max_length=MAX_ELEMENTS)] = []
    # Device nodes of the part's data-flow view, initialised in this order (docs/language.md §8.2).
    uses: Annotated[list[Id], Field(max_length=MAX_ELEMENTS)] = []


# --------------------------------------------------------------------------------------
# Documents (docs/language.md §1.1)


class Import(_Element):
    library: Name
    version: VersionText = ""


class Box(_Element):
    x: Coordinate
    y: Coordinate
    w: Coordinate | None = None
    h: Coordinate | None = None


class Body(_Element):
    """The program's own two views."""

    dataflow: DataFlowView
    controlflow: ControlFlowView


class Document(_Element):
    format: Literal["dualflow"] = FORMAT
    format_version: Annotated[int, Field(ge=1, le=1_000)] = FORMAT_VERSION
    kind: Literal["program", "library"]
    id: Id = "doc"
    name: Name
    version: VersionText = ""
    doc: DocText = ""
    # The next free element number; ids are never handed out twice by the operations.
    next_id: Annotated[int, Field(ge=1, le=2**53)] = 1
    imports: Annotated[list[Import], Field(max_length=MAX_ITEMS)] = []
    types: Annotated[list[TypeDecl], Field(max_length=MAX_DECLS)] = []
    attributes: Annotated[list[AttributeDecl], Field(max_length=MAX_DECLS)] = []
    functions: Annotated[list[FunctionDecl], Field(max_length=MAX_DECLS)] = []
    device_types: Annotated[list[DeviceTypeDecl], Field(max_length=MAX_DECLS)] = []
    # Programs only; a library holds declarations alone.
    body: Body | None = None
    # view id → element id → box. Not logical content.
    layout: Annotated[
        dict[Id, Annotated[dict[Id, Box], Field(max_length=MAX_ELEMENTS)]],
        Field(max_length=MAX_DECLS),
    ] = {}


CompositeImpl.model_rebuild()
FunctionDecl.model_rebuild()
DeviceTypeDecl.model_rebuild()
Document.model_rebuild()


def new_program(name: str, doc: str = "") -> Document:
    """An empty program: its two views and the control flow's `start` (ids 1 to 3)."""
    return Document(
        kind="program",
        name=name,
        doc=doc,
        next_id=4,
        body=Body(
            dataflow=DataFlowView(id="df1"),
            controlflow=ControlFlowView(id="cf2", nodes=[StartNode(id="s3")]),
        ),
    )


def new_library(name: str, version: str = "", doc: str = "") -> Document:
    return Document(kind="library", name=name, version=version, doc=doc)
