"""The operations' wire form (docs/operations.md): one pydantic model per operation kind,
the `Operation` union discriminated by `op`, parsing and the JSON Schema."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, TypeAdapter, ValidationError

from .._diff import Diff
from .._model import (
    MAX_DECLS,
    MAX_ELEMENTS,
    MAX_ITEMS,
    AliasTypeDecl,
    ArrayTypeDecl,
    Box,
    DocText,
    Endpoint,
    EnumTypeDecl,
    ExprText,
    FlowPort,
    GenericSpec,
    Id,
    Name,
    RecordTypeDecl,
    SubrangeTypeDecl,
    Trigger,
    TypeText,
    Value,
    VersionText,
)
from .errors import OperationError


class _Op(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --------------------------------------------------------------------------------------
# Specifications of new elements: the model's records with an optional id (a new one is
# allocated; in updates an id names the existing record to keep).


class PortSpec(_Op):
    id: Id | None = None
    name: Name
    type: TypeText
    flow: Literal["discrete", "continuous"] = "discrete"
    bidirectional: StrictBool = False
    doc: DocText = ""


class FieldSpec(_Op):
    id: Id | None = None
    name: Name
    type: TypeText
    direction: Literal["in", "out", "inout"] = "inout"
    flow: Literal["discrete", "continuous"] = "continuous"
    doc: DocText = ""


class AttributeSpec(_Op):
    id: Id | None = None
    name: Name
    type: TypeText
    mode: Literal["local", "global"] = "global"
    value: ExprText | None = None
    doc: DocText = ""


class EnumTypeSpec(EnumTypeDecl):
    id: Id | None = None


class SubrangeTypeSpec(SubrangeTypeDecl):
    id: Id | None = None


class RecordTypeSpec(RecordTypeDecl):
    id: Id | None = None


class ArrayTypeSpec(ArrayTypeDecl):
    id: Id | None = None


class AliasTypeSpec(AliasTypeDecl):
    id: Id | None = None


TypeSpec = Annotated[
    EnumTypeSpec | SubrangeTypeSpec | RecordTypeSpec | ArrayTypeSpec | AliasTypeSpec,
    Field(discriminator="kind"),
]

TYPE_DECLS: dict[str, type[BaseModel]] = {
    "enum": EnumTypeDecl,
    "subrange": SubrangeTypeDecl,
    "record": RecordTypeDecl,
    "array": ArrayTypeDecl,
    "alias": AliasTypeDecl,
}


class PrimitiveSpec(_Op):
    kind: Literal["primitive"] = "primitive"
    symbol: Name


class CompositeSpec(_Op):
    """An empty composite: a data-flow view and a control-flow view with its `start`."""

    kind: Literal["composite"] = "composite"


ImplementationSpec = Annotated[PrimitiveSpec | CompositeSpec, Field(discriminator="kind")]


class BranchSpec(_Op):
    id: Id | None = None
    condition: ExprText


class ConditionSpec(_Op):
    """A wait condition: a boolean expression or an event source (`source` node id)."""

    id: Id | None = None
    condition: ExprText | None = None
    source: Id | None = None


class NewStart(_Op):
    kind: Literal["start"] = "start"


class NewCase(_Op):
    kind: Literal["case"] = "case"
    branches: Annotated[list[ExprText], Field(max_length=MAX_ITEMS)] = []


class NewWait(_Op):
    kind: Literal["wait"] = "wait"
    conditions: Annotated[list[ConditionSpec], Field(max_length=MAX_ITEMS)] = []


class NewParallel(_Op):
    kind: Literal["parallel"] = "parallel"
    join: Literal["all", "first"] = "all"
    # One entry per path (its optional name); each path gets its own start node.
    paths: Annotated[list[Name | None], Field(min_length=1, max_length=64)] = [None]


class NewSource(_Op):
    kind: Literal["source"] = "source"
    trigger: Trigger


class NewTerminal(_Op):
    kind: Literal["terminal"] = "terminal"
    event: Name


class NewEnd(_Op):
    kind: Literal["end"] = "end"


class NewBody(_Op):
    kind: Literal["body"] = "body"


NewFlowNode = Annotated[
    NewStart | NewCase | NewWait | NewParallel | NewSource | NewTerminal | NewEnd | NewBody,
    Field(discriminator="kind"),
]


# --------------------------------------------------------------------------------------
# Operations: declarations


class AddImport(_Op):
    op: Literal["add_import"] = "add_import"
    library: Name
    version: VersionText = ""


class RemoveImport(_Op):
    op: Literal["remove_import"] = "remove_import"
    library: Name


class AddType(_Op):
    op: Literal["add_type"] = "add_type"
    decl: TypeSpec


class UpdateType(_Op):
    """Replace a type declaration's content (its kind may change); its id stays."""

    op: Literal["update_type"] = "update_type"
    type: Id
    decl: TypeSpec


class RemoveType(_Op):
    op: Literal["remove_type"] = "remove_type"
    type: Id


class AddFunction(_Op):
    op: Literal["add_function"] = "add_function"
    name: Name
    doc: DocText = ""
    inputs: Annotated[list[PortSpec], Field(max_length=MAX_ITEMS)] = []
    outputs: Annotated[list[PortSpec], Field(max_length=MAX_ITEMS)] = []
    events: Annotated[list[Name], Field(max_length=MAX_ITEMS)] = ["done"]
    attributes: Annotated[list[AttributeSpec], Field(max_length=MAX_ITEMS)] = []
    generic: StrictBool = False


class UpdateFunction(_Op):
    """Change a function's interface; fields left out stay. A port given with the id of
    an existing port keeps that id (a rename is carried into the connections of every
    instance); a port without id is new; ports not listed are removed. `events_renamed`
    maps old event names to new ones, so connected out-ports follow; the connections of
    events that no longer exist are removed."""

    op: Literal["update_function"] = "update_function"
    function: Id
    name: Name | None = None
    doc: DocText | None = None
    inputs: Annotated[list[PortSpec], Field(max_length=MAX_ITEMS)] | None = None
    outputs: Annotated[list[PortSpec], Field(max_length=MAX_ITEMS)] | None = None
    events: Annotated[list[Name], Field(max_length=MAX_ITEMS)] | None = None
    events_renamed: Annotated[dict[Name, Name], Field(max_length=MAX_ITEMS)] = {}
    generic: StrictBool | None = None


class RemoveFunction(_Op):
    op: Literal["remove_function"] = "remove_function"
    function: Id


class AddDeviceType(_Op):
    op: Literal["add_device_type"] = "add_device_type"
    name: Name
    doc: DocText = ""
    fields: Annotated[list[FieldSpec], Field(max_length=MAX_ITEMS)] = []
    attributes: Annotated[list[AttributeSpec], Field(max_length=MAX_ITEMS)] = []


class UpdateDeviceType(_Op):
    """Like `update_function`, for a device type's fields."""

    op: Literal["update_device_type"] = "update_device_type"
    device_type: Id
    name: Name | None = None
    doc: DocText | None = None
    fields: Annotated[list[FieldSpec], Field(max_length=MAX_ITEMS)] | None = None


class RemoveDeviceType(_Op):
    op: Literal["remove_device_type"] = "remove_device_type"
    device_type: Id


class SetImplementation(_Op):
    """Give a function or device type a primitive implementation, an empty composite one,
    or none (`null`)."""

    op: Literal["set_implementation"] = "set_implementation"
    declaration: Id
    implementation: ImplementationSpec | None


class AddAttribute(_Op):
    """Declare an attribute on the document (`owner` null) or on a function or device
    type (`owner` its id)."""

    op: Literal["add_attribute"] = "add_attribute"
    owner: Id | None = None
    decl: AttributeSpec


class UpdateAttribute(_Op):
    op: Literal["update_attribute"] = "update_attribute"
    attribute: Id
    decl: AttributeSpec


class RemoveAttribute(_Op):
    op: Literal["remove_attribute"] = "remove_attribute"
    attribute: Id


# --------------------------------------------------------------------------------------
# Operations: data flow (`view` is a data-flow view id)


class AddInstance(_Op):
    """A function instance, and its action in the part's control flow (top scope, or the
    parallel path `scope`)."""

    op: Literal["add_instance"] = "add_instance"
    view: Id
    function: Name
    name: Name | None = None
    attributes: Annotated[dict[Name, ExprText], Field(max_length=MAX_ITEMS)] = {}
    array_length: Annotated[int, Field(ge=1, le=100_000)] | None = None
    generic: GenericSpec | None = None
    scope: Id | None = None


class AddDevice(_Op):
    """A device, appended to the part's uses-list."""

    op: Literal["add_device"] = "add_device"
    view: Id
    device_type: Name
    name: Name | None = None
    attributes: Annotated[dict[Name, ExprText], Field(max_length=MAX_ITEMS)] = {}


class AddVariable(_Op):
    op: Literal["add_variable"] = "add_variable"
    view: Id
    type: TypeText
    name: Name | None = None
    initial: Value | None = None


class AddConstant(_Op):
    op: Literal["add_constant"] = "add_constant"
    view: Id
    type: TypeText
    value: Value


class AddPortNode(_Op):
    """An interface port of the part (a function's input or output, a device type's
    field), drawn in its data-flow view."""

    op: Literal["add_port_node"] = "add_port_node"
    view: Id
    port: Name


class UpdateVariable(_Op):
    op: Literal["update_variable"] = "update_variable"
    view: Id
    node: Id
    type: TypeText | None = None
    initial: Value | None = None  # given (even null) = set


class UpdateConstant(_Op):
    op: Literal["update_constant"] = "update_constant"
    view: Id
    node: Id
    type: TypeText | None = None
    value: Value | None = None  # given (even null) = set


class RemoveNode(_Op):
    """Remove a node of either view, with everything that hangs on it (see the docs)."""

    op: Literal["remove_node"] = "remove_node"
    view: Id
    node: Id


class Rename(_Op):
    """Rename an element: a data-flow node (`view` its view), an external event or a
    parallel path (`view` the control-flow view), or a declaration (`view` null: type,
    function, device type, attribute, port, field)."""

    op: Literal["rename"] = "rename"
    view: Id | None = None
    element: Id
    name: Name


class SetAttribute(_Op):
    """Set (or, with `value` null, clear) an attribute of an instance or device."""

    op: Literal["set_attribute"] = "set_attribute"
    view: Id
    node: Id
    name: Name
    value: ExprText | None


class SetArrayLength(_Op):
    op: Literal["set_array_length"] = "set_array_length"
    view: Id
    node: Id
    length: Annotated[int, Field(ge=1, le=100_000)] | None


class SetGeneric(_Op):
    op: Literal["set_generic"] = "set_generic"
    view: Id
    node: Id
    generic: GenericSpec | None


class Connect(_Op):
    """A new connection. Joining two data-triggered sets merges their actions."""

    op: Literal["connect"] = "connect"
    view: Id
    source: Endpoint
    sinks: Annotated[list[Endpoint], Field(min_length=1, max_length=MAX_DECLS)]


class AddSink(_Op):
    op: Literal["add_sink"] = "add_sink"
    view: Id
    connection: Id
    sink: Endpoint


class RemoveSink(_Op):
    """Remove one sink (the last one removes the connection); a set may split."""

    op: Literal["remove_sink"] = "remove_sink"
    view: Id
    connection: Id
    sink: Endpoint


class Disconnect(_Op):
    op: Literal["disconnect"] = "disconnect"
    view: Id
    connection: Id


class InsertVariable(_Op):
    """Break a connection with a variable: source → variable → sinks (breaks data
    triggering: the set splits)."""

    op: Literal["insert_variable"] = "insert_variable"
    view: Id
    connection: Id
    type: TypeText
    name: Name | None = None
    initial: Value | None = None


# --------------------------------------------------------------------------------------
# Operations: control flow (`view` is a control-flow view id)


class AddFlowNode(_Op):
    op: Literal["add_flow_node"] = "add_flow_node"
    view: Id
    node: NewFlowNode
    scope: Id | None = None


class ConnectFlow(_Op):
    op: Literal["connect_flow"] = "connect_flow"
    view: Id
    source: FlowPort
    target: Id


class DisconnectFlow(_Op):
    op: Literal["disconnect_flow"] = "disconnect_flow"
    view: Id
    connection: Id


class UpdateFlowNode(_Op):
    """Change a node's content; each field applies to one kind of node: `branches`
    (case), `conditions` (wait), `event` (terminal), `trigger` (source), `join`
    (parallel). Branches and conditions are listed whole, as for ports."""

    op: Literal["update_flow_node"] = "update_flow_node"
    view: Id
    node: Id
    branches: Annotated[list[BranchSpec], Field(max_length=MAX_ITEMS)] | None = None
    conditions: Annotated[list[ConditionSpec], Field(max_length=MAX_ITEMS)] | None = None
    event: Name | None = None
    trigger: Trigger | None = None
    join: Literal["all", "first"] | None = None


class AddPath(_Op):
    op: Literal["add_path"] = "add_path"
    view: Id
    node: Id
    name: Name | None = None


class RemovePath(_Op):
    op: Literal["remove_path"] = "remove_path"
    view: Id
    node: Id
    path: Id


class AddExternalEvent(_Op):
    """An external event of an action: a boolean `condition` or an event `source`."""

    op: Literal["add_external_event"] = "add_external_event"
    view: Id
    action: Id
    name: Name
    condition: ExprText | None = None
    source: Id | None = None


class RemoveExternalEvent(_Op):
    op: Literal["remove_external_event"] = "remove_external_event"
    view: Id
    action: Id
    event: Id


class WrapInParallel(_Op):
    """Put nodes of one scope into a new parallel block with one path."""

    op: Literal["wrap_in_parallel"] = "wrap_in_parallel"
    view: Id
    nodes: Annotated[list[Id], Field(min_length=1, max_length=MAX_ELEMENTS)]
    join: Literal["all", "first"] = "all"
    entry: Id | None = None


class MoveToScope(_Op):
    op: Literal["move_to_scope"] = "move_to_scope"
    view: Id
    node: Id
    scope: Id | None


class ReorderUses(_Op):
    op: Literal["reorder_uses"] = "reorder_uses"
    view: Id
    uses: Annotated[list[Id], Field(max_length=MAX_ELEMENTS)]


# --------------------------------------------------------------------------------------
# Operations: layout, history, grouping


class SetBox(_Op):
    op: Literal["set_box"] = "set_box"
    view: Id
    element: Id
    box: Box


class ClearBox(_Op):
    op: Literal["clear_box"] = "clear_box"
    view: Id
    element: Id


class ApplyDiff(_Op):
    """Apply a diff (undo: the inverted diff of an earlier result; redo: the diff
    itself). Changes of `next_id` are ignored: the id counter never goes back."""

    op: Literal["apply_diff"] = "apply_diff"
    diff: Diff


class Batch(_Op):
    """Several operations as one user gesture: one history entry, one diff."""

    op: Literal["batch"] = "batch"
    label: Annotated[str, Field(max_length=200)] = ""
    ops: Annotated[list[Operation], Field(max_length=10_000)]


Operation = Annotated[
    AddImport
    | RemoveImport
    | AddType
    | UpdateType
    | RemoveType
    | AddFunction
    | UpdateFunction
    | RemoveFunction
    | AddDeviceType
    | UpdateDeviceType
    | RemoveDeviceType
    | SetImplementation
    | AddAttribute
    | UpdateAttribute
    | RemoveAttribute
    | AddInstance
    | AddDevice
    | AddVariable
    | AddConstant
    | AddPortNode
    | UpdateVariable
    | UpdateConstant
    | RemoveNode
    | Rename
    | SetAttribute
    | SetArrayLength
    | SetGeneric
    | Connect
    | AddSink
    | RemoveSink
    | Disconnect
    | InsertVariable
    | AddFlowNode
    | ConnectFlow
    | DisconnectFlow
    | UpdateFlowNode
    | AddPath
    | RemovePath
    | AddExternalEvent
    | RemoveExternalEvent
    | WrapInParallel
    | MoveToScope
    | ReorderUses
    | SetBox
    | ClearBox
    | ApplyDiff
    | Batch,
    Field(discriminator="op"),
]

Batch.model_rebuild()

_OPS_ADAPTER: TypeAdapter[list[Operation]] = TypeAdapter(list[Operation])
_OP_ADAPTER: TypeAdapter[Operation] = TypeAdapter(Operation)


def parse_operation(data: Any) -> Operation:
    """One operation from its JSON wire form (raises OperationError `invalid`)."""
    try:
        return _OP_ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise OperationError("invalid", first_error(exc)) from None


def parse_operations(data: Any) -> list[Operation]:
    try:
        return _OPS_ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise OperationError("invalid", first_error(exc)) from None


def operations_schema() -> dict[str, Any]:
    """JSON Schema of the wire form of one operation."""
    return _OP_ADAPTER.json_schema()


def first_error(exc: ValidationError) -> str:
    errs = exc.errors()
    if not errs:
        return "invalid"
    loc = "/".join(str(p) for p in errs[0]["loc"])
    return f"{loc or '(root)'}: {errs[0]['msg']}"
