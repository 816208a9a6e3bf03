"""Logical editing operations (docs/operations.md).

The editor never edits one view alone: it sends operations, and each is applied to both
views of a part at once (adding an instance adds its action, connecting two instances
merges their actions, …). `apply_ops(doc, ops)` applies a list of operations atomically
to a copy of the document and returns the new document, the diff from the old one and
the ids it created; any failure raises `OperationError` and leaves the input untouched.
The inverse of any operation is the inverted diff, applied with the `apply_diff`
operation, so undo and redo are ordinary operations. See docs/operations.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from ._dataflow import triggered_sets
from ._diff import Diff, DiffError, apply_json, diff
from ._model import (
    ActionNode,
    AliasTypeDecl,
    ArrayTypeDecl,
    AttributeDecl,
    BodyNode,
    Box,
    CaseBranch,
    CaseNode,
    CompositeImpl,
    Connection,
    ConstantNode,
    ControlFlowView,
    DataFlowView,
    DeviceNode,
    DeviceTypeDecl,
    Document,
    EndNode,
    Endpoint,
    EnumTypeDecl,
    ExprText,
    ExternalEvent,
    FieldDecl,
    FlowConnection,
    FlowPort,
    FunctionDecl,
    GenericSpec,
    Id,
    Import,
    InstanceNode,
    Name,
    ParallelNode,
    ParallelPath,
    PortDecl,
    PortNode,
    PrimitiveImpl,
    RecordTypeDecl,
    SourceNode,
    StartNode,
    SubrangeTypeDecl,
    TerminalNode,
    Trigger,
    TypeText,
    Value,
    VariableNode,
    WaitCondition,
    WaitNode,
)
from ._rules import Member, OutPort, action_out_ports, function_events
from ._rules import out_ports as node_out_ports
from ._workspace import LibraryLoader, Part, Workspace, package_libraries, part_of_view, parts


class OperationError(Exception):
    """An operation that cannot be applied. `code` is stable and short (see
    docs/operations.md), `element` the id of the element concerned, if any."""

    def __init__(self, code: str, message: str, element: str | None = None) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message
        self.element = element


# Stable error codes.
ERROR_CODES: dict[str, str] = {
    "unknown_element": "no element with this id (in this view)",
    "unknown_view": "no view with this id",
    "wrong_view": "a data-flow view was given where a control-flow view is needed, or back",
    "wrong_kind": "the element is not of the kind this operation works on",
    "unknown_reference": "a function, device type, port or library that does not exist",
    "unknown_port": "the node has no out-port of this name",
    "name_taken": "the name is already used where it must be unique",
    "port_taken": "the out-port already has its one outgoing connection",
    "in_use": "the declaration is still used",
    "not_allowed": "the operation would break a rule of the language",
    "invalid": "the result (or a value given) is not a valid document",
    "diff_mismatch": "the diff does not apply to this document",
}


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
    bidirectional: bool = False
    doc: str = ""


class FieldSpec(_Op):
    id: Id | None = None
    name: Name
    type: TypeText
    direction: Literal["in", "out", "inout"] = "inout"
    flow: Literal["discrete", "continuous"] = "continuous"
    doc: str = ""


class AttributeSpec(_Op):
    id: Id | None = None
    name: Name
    type: TypeText
    mode: Literal["local", "global"] = "global"
    value: ExprText | None = None
    doc: str = ""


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

_TYPE_DECLS: dict[str, type[BaseModel]] = {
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
    branches: list[ExprText] = []


class NewWait(_Op):
    kind: Literal["wait"] = "wait"
    conditions: list[ConditionSpec] = []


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
    version: str = ""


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
    doc: str = ""
    inputs: list[PortSpec] = []
    outputs: list[PortSpec] = []
    events: list[Name] = ["done"]
    attributes: list[AttributeSpec] = []
    generic: bool = False


class UpdateFunction(_Op):
    """Change a function's interface; fields left out stay. A port given with the id of
    an existing port keeps that id (a rename is carried into the connections of every
    instance); a port without id is new; ports not listed are removed. `events_renamed`
    maps old event names to new ones, so connected out-ports follow; the connections of
    events that no longer exist are removed."""

    op: Literal["update_function"] = "update_function"
    function: Id
    name: Name | None = None
    doc: str | None = None
    inputs: list[PortSpec] | None = None
    outputs: list[PortSpec] | None = None
    events: list[Name] | None = None
    events_renamed: dict[Name, Name] = {}
    generic: bool | None = None


class RemoveFunction(_Op):
    op: Literal["remove_function"] = "remove_function"
    function: Id


class AddDeviceType(_Op):
    op: Literal["add_device_type"] = "add_device_type"
    name: Name
    doc: str = ""
    fields: list[FieldSpec] = []
    attributes: list[AttributeSpec] = []


class UpdateDeviceType(_Op):
    """Like `update_function`, for a device type's fields."""

    op: Literal["update_device_type"] = "update_device_type"
    device_type: Id
    name: Name | None = None
    doc: str | None = None
    fields: list[FieldSpec] | None = None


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
    attributes: dict[Name, ExprText] = {}
    array_length: Annotated[int, Field(ge=1, le=100_000)] | None = None
    generic: GenericSpec | None = None
    scope: Id | None = None


class AddDevice(_Op):
    """A device, appended to the part's uses-list."""

    op: Literal["add_device"] = "add_device"
    view: Id
    device_type: Name
    name: Name | None = None
    attributes: dict[Name, ExprText] = {}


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
    sinks: Annotated[list[Endpoint], Field(min_length=1)]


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
    branches: list[BranchSpec] | None = None
    conditions: list[ConditionSpec] | None = None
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
    nodes: Annotated[list[Id], Field(min_length=1)]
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
    uses: list[Id]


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
    label: str = ""
    ops: list[Operation]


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
        raise OperationError("invalid", _first_error(exc)) from None


def parse_operations(data: Any) -> list[Operation]:
    try:
        return _OPS_ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise OperationError("invalid", _first_error(exc)) from None


def operations_schema() -> dict[str, Any]:
    """JSON Schema of the wire form of one operation."""
    return _OP_ADAPTER.json_schema()


def _first_error(exc: ValidationError) -> str:
    errs = exc.errors()
    if not errs:
        return "invalid"
    loc = "/".join(str(p) for p in errs[0]["loc"])
    return f"{loc or '(root)'}: {errs[0]['msg']}"


class OpResult(BaseModel):
    model_config = ConfigDict(frozen=True)

    document: Document
    diff: Diff
    created: list[str] = []


def apply_ops(
    doc: Document,
    ops: Sequence[Operation] | Operation,
    *,
    loader: LibraryLoader = package_libraries,
) -> OpResult:
    """Apply operations, all or nothing, to a copy of `doc` (`doc` is never changed)."""
    if isinstance(ops, BaseModel):
        ops = [ops]
    before = doc.model_dump(mode="json")
    editor = _Editor(Document.model_validate(before), loader)
    for op in ops:
        editor.run(op)
    after = editor.doc.model_dump(mode="json")
    try:
        result = Document.model_validate(after)
    except ValidationError as exc:
        raise OperationError("invalid", _first_error(exc)) from None
    return OpResult(document=result, diff=diff(before, after), created=editor.created)


# --------------------------------------------------------------------------------------
# Out-ports of actions (§1.6; docs/operations.md "Out-ports of an action"): the rule is
# blocks/_rules.py; here what it depends on, and what each port stands for, so that a
# connection follows its event when actions merge or split.


@dataclass(frozen=True)
class _Sig:
    """What the out-ports of an action depend on."""

    instances: tuple[str, ...]
    names: dict[str, str]
    events: dict[str, list[str]]
    external: tuple[tuple[str, str], ...]  # (external event id, name)


# A logical event: ("ev", instance, event), ("done",), ("error",), ("ext", id),
# ("unknown", port).
_Logical = tuple[str, ...]


def _members(sig: _Sig) -> list[Member]:
    """The instances of the action that are function instances (an id that is not is left
    out: the checker reports it), with their events; a function that does not resolve
    counts as ending with `done`, so that an edit in progress keeps its connections."""
    return [
        Member(i, sig.names[i], function_events(sig.events[i]))
        for i in sig.instances
        if i in sig.events
    ]


def _ports(sig: _Sig) -> list[OutPort]:
    return action_out_ports(_members(sig), sig.external)


def action_ports(sig: _Sig) -> list[str]:
    return list(dict.fromkeys(p.name for p in _ports(sig)))


def _decode(sig: _Sig, port: str) -> _Logical:
    """What an out-port of the action stands for (the inverse of `_encode`)."""
    ports = _ports(sig)
    for p in ports:
        if p.external is not None and p.name == port:  # an external event's name wins
            return ("ext", p.external)
    for p in ports:
        if p.name == port:
            if p.role == "error":
                return ("error",)
            if p.instance is None or p.event is None:
                return ("done",)  # a data-triggered set's `done`
            return ("ev", p.instance, p.event)
    return ("unknown", port)


def _encode(sig: _Sig, logical: _Logical) -> str | None:
    """The out-port of the action that stands for `logical`, None when it has none."""
    ports = _ports(sig)
    kind = logical[0]
    if kind == "unknown":
        return logical[1]
    if kind == "ext":
        return next((p.name for p in ports if p.external == logical[1]), None)
    if kind == "error":
        return next((p.name for p in ports if p.role == "error"), None)
    # The normal end is the first out-port (a set's `done`, one instance's first event).
    normal = ports[0].name if ports and ports[0].role == "event" else None
    if kind == "done":
        return normal
    inst, event = logical[1], logical[2]
    named = next((p.name for p in ports if p.instance == inst and p.event == event), None)
    if named is not None:
        return named
    members = _members(sig)
    # A member of a set ending normally (its first event; `error` never is) is the set
    # ending normally.
    set_end = len(members) > 1 and event != "error"
    if set_end and any(m.id == inst and m.events[0] == event for m in members):
        return normal
    return None


def _flow_node_ports(node: Any, sig: _Sig | None) -> list[str]:
    if isinstance(node, ActionNode):
        return action_ports(sig) if sig is not None else []
    return [p.name for p in node_out_ports(node) or []]


_PREFIX = {
    "start": "s",
    "action": "a",
    "case": "cs",
    "wait": "w",
    "parallel": "par",
    "source": "src",
    "terminal": "t",
    "end": "e",
    "body": "b",
}


def _collect_ids(tree: Any, out: set[str]) -> None:
    if isinstance(tree, dict):
        ident = tree.get("id")
        if isinstance(ident, str):
            out.add(ident)
        for v in tree.values():
            _collect_ids(v, out)
    elif isinstance(tree, list):
        for v in tree:
            _collect_ids(v, out)


def _find(items: Iterable[Any], ident: str) -> Any | None:
    for item in items:
        if getattr(item, "id", None) == ident:
            return item
    return None


def _path_ids(cf: ControlFlowView) -> set[str]:
    return {p.id for n in cf.nodes if isinstance(n, ParallelNode) for p in n.paths}


def _nodes_in_paths(cf: ControlFlowView, path_ids: set[str]) -> list[Any]:
    """Every node inside the given paths, nested blocks included."""
    scopes = set(path_ids)
    found: dict[str, Any] = {}
    changed = True
    while changed:
        changed = False
        for n in cf.nodes:
            if n.id not in found and n.scope in scopes:
                found[n.id] = n
                changed = True
                if isinstance(n, ParallelNode):
                    scopes.update(p.id for p in n.paths)
    return list(found.values())


# --------------------------------------------------------------------------------------
# The editor: one working copy, mutated in place by the operations of one call.


class _Editor:
    def __init__(self, doc: Document, loader: LibraryLoader) -> None:
        self.doc = doc
        self.loader = loader
        self.created: list[str] = []
        self.ids: set[str] = set()
        _collect_ids(doc.model_dump(mode="json"), self.ids)
        self._ws: Workspace | None = None

    # -- infrastructure ----------------------------------------------------------------

    def run(self, op: Operation) -> None:
        handler: Callable[[Any], None] | None = getattr(self, f"_op_{op.op}", None)
        if handler is None:  # pragma: no cover - every operation has a handler
            raise OperationError("invalid", f"unknown operation {op.op!r}")
        try:
            handler(op)
        except ValidationError as exc:
            raise OperationError("invalid", _first_error(exc)) from None

    def new_id(self, prefix: str) -> str:
        while True:
            n = self.doc.next_id
            self.doc.next_id = n + 1
            ident = f"{prefix}{n}"
            if ident not in self.ids:
                self.ids.add(ident)
                self.created.append(ident)
                return ident

    @property
    def ws(self) -> Workspace:
        if self._ws is None or self._ws.document is not self.doc:
            self._ws = Workspace(self.doc, self.loader)
        return self._ws

    def _part(self, view: str) -> Part:
        part = part_of_view(self.doc, view)
        if part is None:
            raise OperationError("unknown_view", f"there is no view {view!r}", view)
        return part

    def df_part(self, view: str) -> Part:
        part = self._part(view)
        if part.dataflow.id != view:
            raise OperationError("wrong_view", f"{view!r} is not a data-flow view", view)
        return part

    def cf_part(self, view: str) -> Part:
        part = self._part(view)
        if part.controlflow.id != view:
            raise OperationError("wrong_view", f"{view!r} is not a control-flow view", view)
        return part

    def df_node(self, part: Part, ident: str) -> Any:
        node = _find(part.dataflow.nodes, ident)
        if node is None:
            raise OperationError(
                "unknown_element", f"no node {ident!r} in view {part.dataflow.id!r}", ident
            )
        return node

    def cf_node(self, part: Part, ident: str) -> Any:
        node = _find(part.controlflow.nodes, ident)
        if node is None:
            raise OperationError(
                "unknown_element", f"no node {ident!r} in view {part.controlflow.id!r}", ident
            )
        return node

    def drop_layout(self, view: str, ids: Iterable[str]) -> None:
        boxes = self.doc.layout.get(view)
        if not boxes:
            return
        for ident in ids:
            boxes.pop(ident, None)
        if not boxes:
            del self.doc.layout[view]

    def events_of(self, function: str) -> list[str] | None:
        resolved = self.ws.function(function)
        return list(resolved.decl.events) if resolved is not None else None

    def sig(self, part: Part, action: ActionNode) -> _Sig:
        names: dict[str, str] = {}
        events: dict[str, list[str]] = {}
        for ident in action.instances:
            node = _find(part.dataflow.nodes, ident)
            if isinstance(node, InstanceNode):
                names[ident] = node.name
                found = self.events_of(node.function)
                events[ident] = found if found is not None else ["done"]
        return _Sig(
            tuple(action.instances),
            names,
            events,
            tuple((x.id, x.name) for x in action.external),
        )

    def sigs(self, part: Part) -> dict[str, _Sig]:
        return {
            n.id: self.sig(part, n) for n in part.controlflow.nodes if isinstance(n, ActionNode)
        }

    def node_ports(self, part: Part, node: Any) -> list[str]:
        sig = self.sig(part, node) if isinstance(node, ActionNode) else None
        return _flow_node_ports(node, sig)

    # -- declarations ------------------------------------------------------------------

    def _decl_names(self) -> dict[str, str]:
        names: dict[str, str] = {}
        for group in (self.doc.types, self.doc.functions, self.doc.device_types):
            for d in group:
                names[d.name] = d.id
        return names

    def _check_decl_name(self, name: str, keep: str | None = None) -> None:
        owner = self._decl_names().get(name)
        if owner is not None and owner != keep:
            raise OperationError(
                "name_taken", f"a declaration named {name!r} already exists", owner
            )

    def _function(self, ident: str) -> FunctionDecl:
        fn = _find(self.doc.functions, ident)
        if fn is None:
            raise OperationError("unknown_element", f"no function {ident!r}", ident)
        return fn

    def _device_type(self, ident: str) -> DeviceTypeDecl:
        dt = _find(self.doc.device_types, ident)
        if dt is None:
            raise OperationError("unknown_element", f"no device type {ident!r}", ident)
        return dt

    def _op_add_import(self, op: AddImport) -> None:
        if any(i.library == op.library for i in self.doc.imports):
            raise OperationError("name_taken", f"library {op.library!r} is already imported")
        self.doc.imports.append(Import(library=op.library, version=op.version))
        self._ws = None

    def _op_remove_import(self, op: RemoveImport) -> None:
        kept = [i for i in self.doc.imports if i.library != op.library]
        if len(kept) == len(self.doc.imports):
            raise OperationError("unknown_reference", f"library {op.library!r} is not imported")
        self.doc.imports = kept
        self._ws = None

    def _type_decl(self, spec: BaseModel, ident: str) -> Any:
        data = spec.model_dump(exclude={"id"})
        return _TYPE_DECLS[data["kind"]].model_validate({**data, "id": ident})

    def _op_add_type(self, op: AddType) -> None:
        self._check_decl_name(op.decl.name)
        self.doc.types.append(self._type_decl(op.decl, self.new_id("ty")))

    def _op_update_type(self, op: UpdateType) -> None:
        index = next((k for k, t in enumerate(self.doc.types) if t.id == op.type), None)
        if index is None:
            raise OperationError("unknown_element", f"no type {op.type!r}", op.type)
        self._check_decl_name(op.decl.name, keep=op.type)
        types = list(self.doc.types)
        types[index] = self._type_decl(op.decl, op.type)
        self.doc.types = types

    def _op_remove_type(self, op: RemoveType) -> None:
        if _find(self.doc.types, op.type) is None:
            raise OperationError("unknown_element", f"no type {op.type!r}", op.type)
        self.doc.types = [t for t in self.doc.types if t.id != op.type]

    def _ports(self, specs: Iterable[PortSpec], existing: list[PortDecl]) -> list[PortDecl]:
        known = {p.id: p for p in existing}
        out: list[PortDecl] = []
        names: set[str] = set()
        for s in specs:
            if s.name in names:
                raise OperationError("name_taken", f"two ports named {s.name!r}", s.id)
            names.add(s.name)
            if s.id is not None and s.id not in known:
                raise OperationError("unknown_element", f"no port {s.id!r}", s.id)
            ident = s.id if s.id is not None else self.new_id("pd")
            out.append(PortDecl(**{**s.model_dump(exclude={"id"}), "id": ident}))
        return out

    def _fields(self, specs: Iterable[FieldSpec], existing: list[FieldDecl]) -> list[FieldDecl]:
        known = {f.id for f in existing}
        out: list[FieldDecl] = []
        names: set[str] = set()
        for s in specs:
            if s.name in names:
                raise OperationError("name_taken", f"two fields named {s.name!r}", s.id)
            names.add(s.name)
            if s.id is not None and s.id not in known:
                raise OperationError("unknown_element", f"no field {s.id!r}", s.id)
            ident = s.id if s.id is not None else self.new_id("fd")
            out.append(FieldDecl(**{**s.model_dump(exclude={"id"}), "id": ident}))
        return out

    def _attributes(self, specs: Iterable[AttributeSpec]) -> list[AttributeDecl]:
        out: list[AttributeDecl] = []
        for s in specs:
            if any(a.name == s.name for a in out):
                raise OperationError("name_taken", f"two attributes named {s.name!r}")
            out.append(AttributeDecl(**{**s.model_dump(exclude={"id"}), "id": self.new_id("at")}))
        return out

    @staticmethod
    def _check_events(events: list[str]) -> None:
        if len(set(events)) != len(events):
            raise OperationError("name_taken", "an event is listed twice")
        if "error" in events:
            raise OperationError("not_allowed", "`error` is implicit; do not list it")
        if not events:
            raise OperationError("not_allowed", "a function needs at least one event")

    def _op_add_function(self, op: AddFunction) -> None:
        self._check_decl_name(op.name)
        self._check_events(op.events)
        ident = self.new_id("fn")
        inputs = self._ports(op.inputs, [])
        outputs = self._ports(op.outputs, [])
        if {p.name for p in inputs} & {p.name for p in outputs}:
            raise OperationError("name_taken", "an input and an output have the same name")
        self.doc.functions.append(
            FunctionDecl(
                id=ident,
                name=op.name,
                doc=op.doc,
                inputs=inputs,
                outputs=outputs,
                events=op.events,
                attributes=self._attributes(op.attributes),
                generic=op.generic,
            )
        )

    def _each_df(self) -> Iterable[Part]:
        return list(parts(self.doc))

    def _rename_function_refs(self, old: str, new: str, device: bool) -> None:
        for part in self._each_df():
            for n in part.dataflow.nodes:
                if not device and isinstance(n, InstanceNode) and n.function == old:
                    n.function = new
                if device and isinstance(n, DeviceNode) and n.device_type == old:
                    n.device_type = new

    def _rename_port_refs(
        self, decl: FunctionDecl | DeviceTypeDecl, renames: dict[str, str]
    ) -> None:
        """Carry port (field) renames into the endpoints of every instance (device) of
        `decl` in this document and into the port nodes of its own implementation."""
        if not renames:
            return
        device = isinstance(decl, DeviceTypeDecl)
        for part in self._each_df():
            users = {
                n.id
                for n in part.dataflow.nodes
                if (not device and isinstance(n, InstanceNode) and n.function == decl.name)
                or (device and isinstance(n, DeviceNode) and n.device_type == decl.name)
            }
            if part.decl is decl:
                for n in part.dataflow.nodes:
                    if isinstance(n, PortNode) and n.port in renames:
                        n.port = renames[n.port]
            if not users:
                continue
            for c in part.dataflow.connections:
                for end in [c.source, *c.sinks]:
                    if end.node in users and end.path and end.path[0] in renames:
                        end.path = [renames[str(end.path[0])], *end.path[1:]]

    def _op_update_function(self, op: UpdateFunction) -> None:
        fn = self._function(op.function)
        old_name = fn.name
        if op.name is not None and op.name != fn.name:
            self._check_decl_name(op.name, keep=fn.id)
        old_ports = {p.id: p.name for p in [*fn.inputs, *fn.outputs]}
        old_sigs = {p.key: self.sigs(p) for p in self._each_df()}
        inputs = self._ports(op.inputs, fn.inputs) if op.inputs is not None else fn.inputs
        outputs = self._ports(op.outputs, fn.outputs) if op.outputs is not None else fn.outputs
        all_ports = [*inputs, *outputs]
        if len({p.name for p in all_ports}) != len(all_ports):
            raise OperationError("name_taken", "two ports of the function have the same name")
        if len({p.id for p in all_ports}) != len(all_ports):
            raise OperationError("not_allowed", "a port is listed twice")
        events = op.events if op.events is not None else fn.events
        if op.events is not None:
            self._check_events(events)
        fn.inputs, fn.outputs, fn.events = inputs, outputs, events
        if op.doc is not None:
            fn.doc = op.doc
        if op.generic is not None:
            fn.generic = op.generic
        renames = {
            old_ports[p.id]: p.name
            for p in all_ports
            if p.id in old_ports and old_ports[p.id] != p.name
        }
        self._rename_port_refs(fn, renames)
        if op.name is not None and op.name != old_name:
            self._rename_function_refs(old_name, op.name, device=False)
            fn.name = op.name
        mapping = dict(op.events_renamed)

        def event_map(inst: InstanceNode, event: str) -> str | None:
            if inst.function != fn.name:
                return event
            return mapping.get(event, event)

        for part in self._each_df():
            if part.key in old_sigs:
                self._fix_external(part, old_sigs[part.key])
                self.remap(part, old_sigs[part.key], {}, [], event_map)

    def _op_remove_function(self, op: RemoveFunction) -> None:
        fn = self._function(op.function)
        for part in self._each_df():
            for n in part.dataflow.nodes:
                if isinstance(n, InstanceNode) and n.function == fn.name:
                    raise OperationError(
                        "in_use", f"function {fn.name!r} is used by instance {n.name!r}", n.id
                    )
        self._drop_impl_layout(fn)
        self.doc.functions = [f for f in self.doc.functions if f.id != fn.id]

    def _op_add_device_type(self, op: AddDeviceType) -> None:
        self._check_decl_name(op.name)
        ident = self.new_id("dt")
        self.doc.device_types.append(
            DeviceTypeDecl(
                id=ident,
                name=op.name,
                doc=op.doc,
                fields=self._fields(op.fields, []),
                attributes=self._attributes(op.attributes),
            )
        )

    def _op_update_device_type(self, op: UpdateDeviceType) -> None:
        dt = self._device_type(op.device_type)
        old_name = dt.name
        if op.name is not None and op.name != dt.name:
            self._check_decl_name(op.name, keep=dt.id)
        if op.fields is not None:
            old = {f.id: f.name for f in dt.fields}
            fields = self._fields(op.fields, dt.fields)
            if len({f.id for f in fields}) != len(fields):
                raise OperationError("not_allowed", "a field is listed twice")
            dt.fields = fields
            self._rename_port_refs(
                dt, {old[f.id]: f.name for f in fields if f.id in old and old[f.id] != f.name}
            )
        if op.doc is not None:
            dt.doc = op.doc
        if op.name is not None and op.name != old_name:
            self._rename_function_refs(old_name, op.name, device=True)
            dt.name = op.name

    def _op_remove_device_type(self, op: RemoveDeviceType) -> None:
        dt = self._device_type(op.device_type)
        for part in self._each_df():
            for n in part.dataflow.nodes:
                if isinstance(n, DeviceNode) and n.device_type == dt.name:
                    raise OperationError(
                        "in_use", f"device type {dt.name!r} is used by device {n.name!r}", n.id
                    )
        self._drop_impl_layout(dt)
        self.doc.device_types = [d for d in self.doc.device_types if d.id != dt.id]

    def _drop_impl_layout(self, decl: FunctionDecl | DeviceTypeDecl) -> None:
        if isinstance(decl.implementation, CompositeImpl):
            for view in (decl.implementation.dataflow.id, decl.implementation.controlflow.id):
                self.doc.layout.pop(view, None)

    def _op_set_implementation(self, op: SetImplementation) -> None:
        decl: FunctionDecl | DeviceTypeDecl | None = _find(self.doc.functions, op.declaration)
        if decl is None:
            decl = _find(self.doc.device_types, op.declaration)
        if decl is None:
            raise OperationError(
                "unknown_element", f"no function or device type {op.declaration!r}", op.declaration
            )
        spec = op.implementation
        if isinstance(spec, CompositeSpec) and isinstance(decl.implementation, CompositeImpl):
            raise OperationError(
                "not_allowed", f"{decl.name!r} already has a composite implementation", decl.id
            )
        self._drop_impl_layout(decl)
        if spec is None:
            decl.implementation = None
        elif isinstance(spec, PrimitiveSpec):
            decl.implementation = PrimitiveImpl(symbol=spec.symbol)
        else:
            df = DataFlowView(id=self.new_id("df"))
            cf = ControlFlowView(id=self.new_id("cf"), nodes=[StartNode(id=self.new_id("s"))])
            decl.implementation = CompositeImpl(dataflow=df, controlflow=cf)

    def _attribute_owners(self) -> list[Document | FunctionDecl | DeviceTypeDecl]:
        return [self.doc, *self.doc.functions, *self.doc.device_types]

    def _find_attribute(self, ident: str) -> tuple[Any, AttributeDecl]:
        for owner in self._attribute_owners():
            found = _find(owner.attributes, ident)
            if found is not None:
                return owner, found
        raise OperationError("unknown_element", f"no attribute {ident!r}", ident)

    def _op_add_attribute(self, op: AddAttribute) -> None:
        owner: Any = self.doc
        if op.owner is not None:
            owner = _find(self.doc.functions, op.owner) or _find(self.doc.device_types, op.owner)
            if owner is None:
                raise OperationError(
                    "unknown_element", f"no function or device type {op.owner!r}", op.owner
                )
        if any(a.name == op.decl.name for a in owner.attributes):
            raise OperationError("name_taken", f"attribute {op.decl.name!r} already exists")
        owner.attributes.append(self._attributes([op.decl])[0])

    def _op_update_attribute(self, op: UpdateAttribute) -> None:
        owner, attr = self._find_attribute(op.attribute)
        if any(a.name == op.decl.name and a.id != attr.id for a in owner.attributes):
            raise OperationError("name_taken", f"attribute {op.decl.name!r} already exists")
        new = AttributeDecl(**{**op.decl.model_dump(exclude={"id"}), "id": attr.id})
        owner.attributes = [new if a.id == attr.id else a for a in owner.attributes]

    def _op_remove_attribute(self, op: RemoveAttribute) -> None:
        owner, attr = self._find_attribute(op.attribute)
        owner.attributes = [a for a in owner.attributes if a.id != attr.id]

    # -- data flow: adding -------------------------------------------------------------

    @staticmethod
    def _names(df: DataFlowView) -> dict[str, str]:
        return {
            n.name: n.id
            for n in df.nodes
            if isinstance(n, (InstanceNode, DeviceNode, VariableNode)) and n.name is not None
        }

    def _name(self, df: DataFlowView, wanted: str | None, base: str, keep: str = "") -> str:
        names = self._names(df)
        if wanted is not None:
            if names.get(wanted, keep) != keep:
                raise OperationError(
                    "name_taken", f"{wanted!r} is already used in this view", names[wanted]
                )
            return wanted
        if base not in names:
            return base
        k = 2
        while f"{base}{k}" in names:
            k += 1
        return f"{base}{k}"

    def _scope(self, part: Part, scope: str | None) -> str | None:
        if scope is not None and scope not in _path_ids(part.controlflow):
            raise OperationError(
                "unknown_element", f"no parallel path {scope!r} in this part", scope
            )
        return scope

    def _op_add_instance(self, op: AddInstance) -> None:
        part = self.df_part(op.view)
        resolved = self.ws.function(op.function)
        if resolved is None:
            raise OperationError("unknown_reference", f"no function {op.function!r}")
        if op.generic is not None and not resolved.decl.generic:
            raise OperationError(
                "not_allowed", f"{op.function!r} is not generic: it takes no generic spec"
            )
        scope = self._scope(part, op.scope)
        name = self._name(part.dataflow, op.name, op.function.rpartition(".")[2])
        inst = InstanceNode(
            id=self.new_id("i"),
            name=name,
            function=op.function,
            attributes=op.attributes,
            array_length=op.array_length,
            generic=op.generic,
        )
        part.dataflow.nodes.append(inst)
        part.controlflow.nodes.append(
            ActionNode(id=self.new_id("a"), scope=scope, instances=[inst.id])
        )

    def _op_add_device(self, op: AddDevice) -> None:
        part = self.df_part(op.view)
        if self.ws.device_type(op.device_type) is None:
            raise OperationError("unknown_reference", f"no device type {op.device_type!r}")
        name = self._name(part.dataflow, op.name, op.device_type.rpartition(".")[2])
        dev = DeviceNode(
            id=self.new_id("d"), name=name, device_type=op.device_type, attributes=op.attributes
        )
        part.dataflow.nodes.append(dev)
        part.controlflow.uses.append(dev.id)

    def _op_add_variable(self, op: AddVariable) -> None:
        part = self.df_part(op.view)
        name = self._name(part.dataflow, op.name, "") if op.name is not None else None
        part.dataflow.nodes.append(
            VariableNode(id=self.new_id("v"), name=name, type=op.type, initial=op.initial)
        )

    def _op_add_constant(self, op: AddConstant) -> None:
        part = self.df_part(op.view)
        part.dataflow.nodes.append(ConstantNode(id=self.new_id("k"), type=op.type, value=op.value))

    def _op_add_port_node(self, op: AddPortNode) -> None:
        part = self.df_part(op.view)
        if part.decl is None:
            raise OperationError("not_allowed", "a program has no interface ports")
        if isinstance(part.decl, FunctionDecl):
            names = [p.name for p in [*part.decl.inputs, *part.decl.outputs]]
        else:
            names = [f.name for f in part.decl.fields]
        if op.port not in names:
            raise OperationError(
                "unknown_reference", f"{part.name!r} has no port {op.port!r}", part.decl.id
            )
        part.dataflow.nodes.append(PortNode(id=self.new_id("p"), port=op.port))

    def _op_update_variable(self, op: UpdateVariable) -> None:
        part = self.df_part(op.view)
        node = self.df_node(part, op.node)
        if not isinstance(node, VariableNode):
            raise OperationError("wrong_kind", f"{op.node!r} is not a variable", op.node)
        if op.type is not None:
            node.type = op.type
        if "initial" in op.model_fields_set:
            node.initial = op.initial

    def _op_update_constant(self, op: UpdateConstant) -> None:
        part = self.df_part(op.view)
        node = self.df_node(part, op.node)
        if not isinstance(node, ConstantNode):
            raise OperationError("wrong_kind", f"{op.node!r} is not a constant", op.node)
        if op.type is not None:
            node.type = op.type
        if "value" in op.model_fields_set:
            node.value = op.value

    def _instance_or_device(self, part: Part, ident: str) -> InstanceNode | DeviceNode:
        node = self.df_node(part, ident)
        if not isinstance(node, (InstanceNode, DeviceNode)):
            raise OperationError("wrong_kind", f"{ident!r} is not an instance or device", ident)
        return node

    def _instance(self, part: Part, ident: str) -> InstanceNode:
        node = self.df_node(part, ident)
        if not isinstance(node, InstanceNode):
            raise OperationError("wrong_kind", f"{ident!r} is not a function instance", ident)
        return node

    def _op_set_attribute(self, op: SetAttribute) -> None:
        node = self._instance_or_device(self.df_part(op.view), op.node)
        settings = dict(node.attributes)
        if op.value is None:
            if op.name not in settings:
                raise OperationError(
                    "unknown_element", f"{op.name!r} is not set on this node", op.node
                )
            del settings[op.name]
        else:
            settings[op.name] = op.value
        node.attributes = settings

    def _op_set_array_length(self, op: SetArrayLength) -> None:
        self._instance(self.df_part(op.view), op.node).array_length = op.length

    def _op_set_generic(self, op: SetGeneric) -> None:
        inst = self._instance(self.df_part(op.view), op.node)
        resolved = self.ws.function(inst.function)
        if op.generic is not None and resolved is not None and not resolved.decl.generic:
            raise OperationError("not_allowed", f"{inst.function!r} is not generic", inst.id)
        inst.generic = op.generic

    # -- data flow: connections and the actions that follow them -----------------------

    def _endpoint(self, part: Part, end: Endpoint) -> Any:
        return self.df_node(part, end.node)

    def _op_connect(self, op: Connect) -> None:
        part = self.df_part(op.view)
        self._endpoint(part, op.source)
        seen: list[Endpoint] = []
        for sink in op.sinks:
            self._endpoint(part, sink)
            if sink == op.source:
                raise OperationError("not_allowed", "a connection cannot feed its own source")
            if sink in seen:
                raise OperationError("not_allowed", "a sink is listed twice", sink.node)
            seen.append(sink)
        old = self.sigs(part)
        part.dataflow.connections.append(
            Connection(id=self.new_id("c"), source=op.source, sinks=list(op.sinks))
        )
        self.sync(part, old, prefer=[op.source.node, *(s.node for s in op.sinks)])

    def _connection(self, part: Part, ident: str) -> Connection:
        conn = _find(part.dataflow.connections, ident)
        if conn is None:
            raise OperationError("unknown_element", f"no connection {ident!r}", ident)
        return conn

    def _op_add_sink(self, op: AddSink) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        self._endpoint(part, op.sink)
        if op.sink in conn.sinks or op.sink == conn.source:
            raise OperationError("not_allowed", "this sink is already connected", op.connection)
        old = self.sigs(part)
        conn.sinks = [*conn.sinks, op.sink]
        self.sync(part, old, prefer=[conn.source.node, op.sink.node])

    def _op_remove_sink(self, op: RemoveSink) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        if op.sink not in conn.sinks:
            raise OperationError("unknown_element", "the connection has no such sink", conn.id)
        old = self.sigs(part)
        rest = [s for s in conn.sinks if s != op.sink]
        if rest:
            conn.sinks = rest
        else:
            self._drop_connections(part, {conn.id})
        self.sync(part, old)

    def _drop_connections(self, part: Part, ids: set[str]) -> None:
        part.dataflow.connections = [c for c in part.dataflow.connections if c.id not in ids]
        self.drop_layout(part.dataflow.id, ids)

    def _op_disconnect(self, op: Disconnect) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        old = self.sigs(part)
        self._drop_connections(part, {conn.id})
        self.sync(part, old)

    def _op_insert_variable(self, op: InsertVariable) -> None:
        part = self.df_part(op.view)
        conn = self._connection(part, op.connection)
        for end in [conn.source, *conn.sinks]:
            node = _find(part.dataflow.nodes, end.node)
            if not isinstance(node, (InstanceNode, PortNode)):
                raise OperationError(
                    "not_allowed",
                    "a variable can only be inserted between function instances or interface "
                    "ports (variables, constants and devices are never connected directly)",
                    end.node,
                )
        old = self.sigs(part)
        name = self._name(part.dataflow, op.name, "") if op.name is not None else None
        var = VariableNode(id=self.new_id("v"), name=name, type=op.type, initial=op.initial)
        part.dataflow.nodes.append(var)
        after = Connection(id=self.new_id("c"), source=Endpoint(node=var.id), sinks=conn.sinks)
        conn.sinks = [Endpoint(node=var.id)]
        index = part.dataflow.connections.index(conn)
        part.dataflow.connections.insert(index + 1, after)
        self.sync(part, old)

    # -- removing ----------------------------------------------------------------------

    def _op_remove_node(self, op: RemoveNode) -> None:
        part = self._part(op.view)
        if part.dataflow.id == op.view:
            node = self.df_node(part, op.node)
            old = self.sigs(part)
            self._remove_df_nodes(part, {node.id})
            self.sync(part, old, removed={node.id})
        else:
            self._remove_cf_node(part, self.cf_node(part, op.node))

    def _remove_df_nodes(self, part: Part, ids: set[str]) -> None:
        df, cf = part.dataflow, part.controlflow
        dropped: set[str] = set()
        for c in df.connections:
            if c.source.node in ids:
                dropped.add(c.id)
            elif any(s.node in ids for s in c.sinks):
                rest = [s for s in c.sinks if s.node not in ids]
                if rest:
                    c.sinks = rest
                else:
                    dropped.add(c.id)
        self._drop_connections(part, dropped)
        df.nodes = [n for n in df.nodes if n.id not in ids]
        if any(u in ids for u in cf.uses):
            cf.uses = [u for u in cf.uses if u not in ids]
        for a in cf.nodes:
            if isinstance(a, ActionNode) and any(i in ids for i in a.instances):
                a.instances = [i for i in a.instances if i not in ids]
        self.drop_layout(df.id, ids)

    def _drop_flow(self, part: Part, ids: set[str]) -> None:
        cf = part.controlflow
        cf.connections = [c for c in cf.connections if c.id not in ids]
        self.drop_layout(cf.id, ids)

    def _remove_cf_nodes(self, part: Part, ids: set[str]) -> None:
        """Remove nodes and every flow connection touching them (no re-joining)."""
        cf = part.controlflow
        self._drop_flow(
            part, {c.id for c in cf.connections if c.source.node in ids or c.target in ids}
        )
        cf.nodes = [n for n in cf.nodes if n.id not in ids]
        self.drop_layout(cf.id, ids)
        # References to removed event sources go with them.
        for n in cf.nodes:
            if isinstance(n, ActionNode) and any(x.source in ids for x in n.external):
                gone = {x.name for x in n.external if x.source in ids}
                self._drop_flow(
                    part,
                    {
                        c.id
                        for c in cf.connections
                        if c.source.node == n.id and c.source.port in gone
                    },
                )
                n.external = [x for x in n.external if x.source not in ids]
            if isinstance(n, WaitNode) and any(w.source in ids for w in n.conditions):
                gone = {w.id for w in n.conditions if w.source in ids}
                self._drop_flow(
                    part,
                    {
                        c.id
                        for c in cf.connections
                        if c.source.node == n.id and c.source.port in gone
                    },
                )
                n.conditions = [w for w in n.conditions if w.source not in ids]

    def _remove_action(self, part: Part, action: ActionNode) -> None:
        """Remove an action, re-joining the control flow around it: with incoming
        connections and exactly one connected out-port, the incoming ones are redirected
        to that out-port's target (except those from event sources); otherwise they go."""
        cf = part.controlflow
        incoming = [c for c in cf.connections if c.target == action.id]
        outgoing = [c for c in cf.connections if c.source.node == action.id]
        drop = {c.id for c in outgoing}
        target = outgoing[0].target if len(outgoing) == 1 else None
        for c in incoming:
            src = _find(cf.nodes, c.source.node)
            if target is None or target == action.id or isinstance(src, SourceNode):
                drop.add(c.id)
            else:
                c.target = target
        self._drop_flow(part, drop)
        self._remove_cf_nodes(part, {action.id})

    def _remove_cf_node(self, part: Part, node: Any) -> None:
        cf = part.controlflow
        if isinstance(node, StartNode):
            raise OperationError("not_allowed", "every scope keeps its start node", node.id)
        if isinstance(node, ActionNode):
            old = self.sigs(part)
            instances = {i for i in node.instances if _find(part.dataflow.nodes, i) is not None}
            if instances:
                self._remove_df_nodes(part, instances)
                self.sync(part, old, removed=instances)
            if _find(cf.nodes, node.id) is not None:
                self._remove_action(part, node)
            return
        if isinstance(node, ParallelNode):
            inner = _nodes_in_paths(cf, {p.id for p in node.paths})
            self._remove_nested(part, inner)
        self._remove_cf_nodes(part, {node.id})

    def _remove_nested(self, part: Part, inner: list[Any]) -> None:
        """Remove the nodes of removed paths, with the instances of their actions."""
        old = self.sigs(part)
        instances = {
            i
            for n in inner
            if isinstance(n, ActionNode)
            for i in n.instances
            if _find(part.dataflow.nodes, i) is not None
        }
        self._remove_cf_nodes(part, {n.id for n in inner})
        if instances:
            self._remove_df_nodes(part, instances)
            self.sync(part, old, removed=instances)

    # -- keeping actions equal to data-triggered sets ----------------------------------

    def sync(
        self,
        part: Part,
        old: dict[str, _Sig],
        *,
        prefer: Sequence[str] = (),
        removed: set[str] | None = None,
    ) -> None:
        """After a change of the data flow: every data-triggered set in one action.

        Actions emptied by removed instances are removed (re-joining the control flow);
        an action whose set fell apart splits (the part holding its first instance keeps
        it, each other part gets a new action in the same scope); actions holding parts of
        one set merge into the first (the action of `prefer[0]`, …, else view order);
        out-ports are remapped (docs/operations.md)."""
        df, cf = part.dataflow, part.controlflow
        removed = removed or set()
        sets = triggered_sets(df)
        set_of = {i: k for k, s in enumerate(sets) for i in s}
        # 1. Actions emptied by this change go, re-joining the flow around them.
        for a in [n for n in cf.nodes if isinstance(n, ActionNode)]:
            if not a.instances and a.id in old and old[a.id].instances:
                self._remove_action(part, a)
        # 2. Split actions whose instances belong to several sets.
        for a in [n for n in cf.nodes if isinstance(n, ActionNode)]:
            groups: dict[int, list[str]] = {}
            for i in a.instances:
                if i in set_of:
                    groups.setdefault(set_of[i], []).append(i)
            if len(groups) < 2:
                continue
            keys = list(groups)
            moved = {i for k in keys[1:] for i in groups[k]}
            a.instances = [i for i in a.instances if i not in moved]
            at = cf.nodes.index(a)
            for offset, k in enumerate(keys[1:], start=1):
                cf.nodes.insert(
                    at + offset,
                    ActionNode(id=self.new_id("a"), scope=a.scope, instances=groups[k]),
                )
        # 3. Merge actions holding parts of one set.
        actions = [n for n in cf.nodes if isinstance(n, ActionNode)]
        rank = {i: k for k, i in enumerate(prefer)}
        merged_into: dict[str, str] = {}
        priority: list[str] = []
        for s in sets:
            holders = [a for a in actions if any(i in s for i in a.instances)]
            holders.sort(
                key=lambda a: min(
                    (rank.get(i, len(rank)) for i in a.instances if i in s), default=len(rank)
                )
            )
            if not holders:
                continue
            keep = holders[0]
            priority.extend(h.id for h in holders)
            held = {i for h in holders for i in h.instances}
            missing = [i for i in df.nodes if i.id in s and i.id not in held]
            if len(holders) == 1 and not missing:
                continue
            instances = list(keep.instances)
            external = list(keep.external)
            for other in holders[1:]:
                instances += [i for i in other.instances if i not in instances]
                external += other.external
                merged_into[other.id] = keep.id
            instances += [i.id for i in missing if i.id not in instances]
            keep.instances = instances
            keep.external = self._unique_external(part, keep, external)
            for other in holders[1:]:
                self._absorb(part, other, keep, {h.id for h in holders})
        # 4. External events keep names of their own; out-ports follow the new structure.
        self._fix_external(part, old)
        self.remap(part, old, merged_into, priority)

    def _fix_external(self, part: Part, old: dict[str, _Sig]) -> None:
        """Rename the external events of changed actions that now share a name with
        another out-port (`abort` becomes `abort2`); the remapping carries their
        connections along."""
        for a in part.controlflow.nodes:
            if isinstance(a, ActionNode) and a.external:
                sig = self.sig(part, a)
                before = old.get(a.id)
                if before is None or before.instances != sig.instances or before != sig:
                    fixed = self._unique_external(part, a, list(a.external))
                    if fixed != a.external:
                        a.external = fixed

    def _unique_external(
        self, part: Part, action: ActionNode, external: list[ExternalEvent]
    ) -> list[ExternalEvent]:
        taken = set(action_ports(_without_external(self.sig(part, action))))
        out: list[ExternalEvent] = []
        for x in external:
            name, k = x.name, 2
            while name in taken:
                name, k = f"{x.name}{k}", k + 1
            taken.add(name)
            out.append(x if name == x.name else x.model_copy(update={"name": name}))
        return out

    def _absorb(self, part: Part, other: ActionNode, keep: ActionNode, merged: set[str]) -> None:
        """`other` merged into `keep`: its incoming connections now lead to `keep` (those
        from another scope, and those between the merged actions, go); it leaves the
        view."""
        cf = part.controlflow
        drop: set[str] = set()
        for c in cf.connections:
            if c.target == other.id:
                src = _find(cf.nodes, c.source.node)
                if src is None or src.scope != keep.scope or c.source.node in merged:
                    drop.add(c.id)
                else:
                    c.target = keep.id
        self._drop_flow(part, drop)
        cf.nodes = [n for n in cf.nodes if n.id != other.id]
        self.drop_layout(cf.id, {other.id})

    def remap(
        self,
        part: Part,
        old: dict[str, _Sig],
        merged_into: dict[str, str],
        priority: Sequence[str],
        event_map: Callable[[InstanceNode, str], str | None] | None = None,
    ) -> None:
        """Move every flow connection leaving an action to the out-port that now stands
        for the same event; when two land on one out-port, the first in `priority` order
        is kept; a connection whose event no longer exists goes."""
        cf, df = part.controlflow, part.dataflow
        actions = {n.id: n for n in cf.nodes if isinstance(n, ActionNode)}
        holder_inst: dict[str, str] = {}
        holder_ext: dict[str, str] = {}
        for a in actions.values():
            for i in a.instances:
                holder_inst.setdefault(i, a.id)
            for x in a.external:
                holder_ext.setdefault(x.id, a.id)
        sigs = {aid: self.sig(part, a) for aid, a in actions.items()}
        nodes = {n.id: n for n in cf.nodes}
        plan: list[tuple[int, FlowConnection, FlowPort | None]] = []
        order = {aid: k for k, aid in enumerate(priority)}
        for c in cf.connections:
            src = c.source.node
            if src not in old:
                plan.append((-1, c, c.source))
                continue
            logical = _decode(old[src], c.source.port)
            target: str | None
            if logical[0] == "ev":
                if event_map is not None:
                    inst = _find(df.nodes, logical[1])
                    event = event_map(inst, logical[2]) if inst is not None else logical[2]
                    if event is None:
                        plan.append((0, c, None))
                        continue
                    logical = ("ev", logical[1], event)
                target = holder_inst.get(logical[1])
            elif logical[0] == "ext":
                target = holder_ext.get(logical[1])
            else:
                target = merged_into.get(src, src)
                target = target if target in actions else None
            port = _encode(sigs[target], logical) if target is not None else None
            new = FlowPort(node=target, port=port) if target and port else None
            if new is not None and new != c.source:
                dest = nodes.get(c.target)
                if dest is None or dest.scope != nodes[target].scope or c.target == target:
                    new = None
            plan.append((order.get(src, len(order)), c, new))
        claimed: set[tuple[str, str]] = set()
        drop: set[str] = set()
        # Connections that keep their out-port claim it first, then the moved ones in
        # priority order.
        for _, c, new in sorted(plan, key=lambda t: (t[2] != t[1].source, t[0])):
            if new is None:
                drop.add(c.id)
                continue
            key = (new.node, new.port)
            if key in claimed and new != c.source:
                drop.add(c.id)
                continue
            claimed.add(key)
            if new != c.source:
                c.source = new
        if drop:
            self._drop_flow(part, drop)

    # -- renaming ----------------------------------------------------------------------

    def _op_rename(self, op: Rename) -> None:
        if op.view is None:
            self._rename_declaration(op.element, op.name)
            return
        part = self._part(op.view)
        if part.dataflow.id == op.view:
            node = self.df_node(part, op.element)
            if not isinstance(node, (InstanceNode, DeviceNode, VariableNode)):
                raise OperationError("wrong_kind", f"{op.element!r} has no name", op.element)
            old = self.sigs(part)
            node.name = self._name(part.dataflow, op.name, "", keep=node.id)
            if isinstance(node, InstanceNode):
                self._fix_external(part, old)
                self.remap(part, old, {}, [])
            return
        cf = part.controlflow
        for n in cf.nodes:
            if isinstance(n, ParallelNode):
                path = _find(n.paths, op.element)
                if path is not None:
                    path.name = op.name
                    return
            if isinstance(n, ActionNode):
                ext = _find(n.external, op.element)
                if ext is not None:
                    ports = self.node_ports(part, n)
                    if op.name in ports and op.name != ext.name:
                        raise OperationError(
                            "name_taken", f"the action already has an out-port {op.name!r}", n.id
                        )
                    old = self.sigs(part)
                    ext.name = op.name
                    self.remap(part, old, {}, [])
                    return
        if _find(cf.nodes, op.element) is not None:
            raise OperationError("wrong_kind", f"{op.element!r} has no name", op.element)
        raise OperationError("unknown_element", f"no element {op.element!r}", op.element)

    def _rename_declaration(self, ident: str, name: str) -> None:
        fn = _find(self.doc.functions, ident)
        if fn is not None:
            self._op_update_function(UpdateFunction(function=ident, name=name))
            return
        dt = _find(self.doc.device_types, ident)
        if dt is not None:
            self._op_update_device_type(UpdateDeviceType(device_type=ident, name=name))
            return
        ty = _find(self.doc.types, ident)
        if ty is not None:
            self._check_decl_name(name, keep=ident)
            ty.name = name
            return
        for owner in self._attribute_owners():
            attr = _find(owner.attributes, ident)
            if attr is not None:
                if any(a.name == name and a.id != ident for a in owner.attributes):
                    raise OperationError("name_taken", f"attribute {name!r} already exists")
                attr.name = name
                return
        for fn in self.doc.functions:
            port = _find([*fn.inputs, *fn.outputs], ident)
            if port is not None:
                if any(p.name == name and p.id != ident for p in [*fn.inputs, *fn.outputs]):
                    raise OperationError("name_taken", f"port {name!r} already exists", fn.id)
                old = port.name
                port.name = name
                self._rename_port_refs(fn, {old: name})
                return
        for dt in self.doc.device_types:
            fld = _find(dt.fields, ident)
            if fld is not None:
                if any(f.name == name and f.id != ident for f in dt.fields):
                    raise OperationError("name_taken", f"field {name!r} already exists", dt.id)
                old = fld.name
                fld.name = name
                self._rename_port_refs(dt, {old: name})
                return
        raise OperationError("unknown_element", f"no declaration {ident!r}", ident)

    # -- control flow ------------------------------------------------------------------

    def _op_add_flow_node(self, op: AddFlowNode) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        scope = self._scope(part, op.scope)
        spec = op.node
        ident = self.new_id(_PREFIX[spec.kind])
        node: Any
        if isinstance(spec, NewStart):
            if any(isinstance(n, StartNode) and n.scope == scope for n in cf.nodes):
                raise OperationError("not_allowed", "this scope already has its start node")
            node = StartNode(id=ident, scope=scope)
        elif isinstance(spec, NewCase):
            branches = [CaseBranch(id=self.new_id("br"), condition=c) for c in spec.branches]
            node = CaseNode(id=ident, scope=scope, branches=branches)
        elif isinstance(spec, NewWait):
            node = WaitNode(
                id=ident, scope=scope, conditions=self._conditions(part, spec.conditions, [])
            )
        elif isinstance(spec, NewParallel):
            paths = [ParallelPath(id=self.new_id("pa"), name=name) for name in spec.paths]
            node = ParallelNode(id=ident, scope=scope, join=spec.join, paths=paths)
        elif isinstance(spec, NewSource):
            node = SourceNode(id=ident, scope=scope, trigger=spec.trigger)
        elif isinstance(spec, NewTerminal):
            node = TerminalNode(id=ident, scope=scope, event=spec.event)
        elif isinstance(spec, NewEnd):
            node = EndNode(id=ident, scope=scope)
        else:
            if not isinstance(part.decl, DeviceTypeDecl):
                raise OperationError("not_allowed", "only a device type's control flow has a body")
            if any(isinstance(n, BodyNode) for n in cf.nodes):
                raise OperationError("not_allowed", "a device type has exactly one body node")
            node = BodyNode(id=ident, scope=scope)
        cf.nodes.append(node)
        if isinstance(node, ParallelNode):
            for p in node.paths:
                cf.nodes.append(StartNode(id=self.new_id("s"), scope=p.id))

    def _conditions(
        self, part: Part, specs: Iterable[ConditionSpec], existing: list[WaitCondition]
    ) -> list[WaitCondition]:
        known = {w.id for w in existing}
        out: list[WaitCondition] = []
        for s in specs:
            if (s.condition is None) == (s.source is None):
                raise OperationError("invalid", "a condition is an expression or a source")
            if s.source is not None:
                self._source_node(part, s.source)
            if s.id is not None and s.id not in known:
                raise OperationError("unknown_element", f"no condition {s.id!r}", s.id)
            ident = s.id if s.id is not None else self.new_id("wc")
            out.append(WaitCondition(id=ident, condition=s.condition, source=s.source))
        return out

    def _source_node(self, part: Part, ident: str) -> SourceNode:
        node = self.cf_node(part, ident)
        if not isinstance(node, SourceNode):
            raise OperationError("wrong_kind", f"{ident!r} is not an event source", ident)
        return node

    def _op_connect_flow(self, op: ConnectFlow) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        src = self.cf_node(part, op.source.node)
        dst = self.cf_node(part, op.target)
        if op.source.port not in self.node_ports(part, src):
            raise OperationError(
                "unknown_port", f"{src.id!r} has no out-port {op.source.port!r}", src.id
            )
        if isinstance(dst, (StartNode, SourceNode)):
            raise OperationError("not_allowed", f"nothing leads into a {dst.kind} node", dst.id)
        if isinstance(src, SourceNode) and not isinstance(dst, ActionNode):
            raise OperationError("not_allowed", "an event source drives an action", dst.id)
        if src.scope != dst.scope:
            raise OperationError(
                "not_allowed", "a control-flow connection stays inside its scope", dst.id
            )
        for c in cf.connections:
            if c.source == op.source:
                raise OperationError(
                    "port_taken", f"out-port {op.source.port!r} is already connected", c.id
                )
        cf.connections.append(FlowConnection(id=self.new_id("f"), source=op.source, target=dst.id))

    def _op_disconnect_flow(self, op: DisconnectFlow) -> None:
        part = self.cf_part(op.view)
        if _find(part.controlflow.connections, op.connection) is None:
            raise OperationError(
                "unknown_element", f"no connection {op.connection!r}", op.connection
            )
        self._drop_flow(part, {op.connection})

    def _drop_ports(self, part: Part, node: str, ports: set[str]) -> None:
        cf = part.controlflow
        self._drop_flow(
            part, {c.id for c in cf.connections if c.source.node == node and c.source.port in ports}
        )

    def _op_update_flow_node(self, op: UpdateFlowNode) -> None:
        part = self.cf_part(op.view)
        node = self.cf_node(part, op.node)

        def wrong(field: str) -> OperationError:
            return OperationError("wrong_kind", f"a {node.kind} node has no {field}", node.id)

        if op.branches is not None:
            if not isinstance(node, CaseNode):
                raise wrong("branches")
            known = {b.id for b in node.branches}
            branches: list[CaseBranch] = []
            for b in op.branches:
                if b.id is not None and b.id not in known:
                    raise OperationError("unknown_element", f"no branch {b.id!r}", b.id)
                bid = b.id if b.id is not None else self.new_id("br")
                branches.append(CaseBranch(id=bid, condition=b.condition))
            if len({b.id for b in branches}) != len(branches):
                raise OperationError("not_allowed", "a branch is listed twice", node.id)
            self._drop_ports(part, node.id, known - {b.id for b in branches})
            node.branches = branches
        if op.conditions is not None:
            if not isinstance(node, WaitNode):
                raise wrong("conditions")
            conds = self._conditions(part, op.conditions, node.conditions)
            if len({w.id for w in conds}) != len(conds):
                raise OperationError("not_allowed", "a condition is listed twice", node.id)
            self._drop_ports(part, node.id, {w.id for w in node.conditions} - {w.id for w in conds})
            node.conditions = conds
        if op.event is not None:
            if not isinstance(node, TerminalNode):
                raise wrong("event")
            node.event = op.event
        if op.trigger is not None:
            if not isinstance(node, SourceNode):
                raise wrong("trigger")
            node.trigger = op.trigger
        if op.join is not None:
            if not isinstance(node, ParallelNode):
                raise wrong("join")
            node.join = op.join

    def _parallel(self, part: Part, ident: str) -> ParallelNode:
        node = self.cf_node(part, ident)
        if not isinstance(node, ParallelNode):
            raise OperationError("wrong_kind", f"{ident!r} is not a parallel block", ident)
        return node

    def _op_add_path(self, op: AddPath) -> None:
        part = self.cf_part(op.view)
        node = self._parallel(part, op.node)
        path = ParallelPath(id=self.new_id("pa"), name=op.name)
        node.paths = [*node.paths, path]
        part.controlflow.nodes.append(StartNode(id=self.new_id("s"), scope=path.id))

    def _op_remove_path(self, op: RemovePath) -> None:
        part = self.cf_part(op.view)
        node = self._parallel(part, op.node)
        if _find(node.paths, op.path) is None:
            raise OperationError("unknown_element", f"no path {op.path!r} in {node.id!r}", op.path)
        if len(node.paths) == 1:
            raise OperationError("not_allowed", "a parallel block keeps at least one path", node.id)
        self._remove_nested(part, _nodes_in_paths(part.controlflow, {op.path}))
        node.paths = [p for p in node.paths if p.id != op.path]

    def _action(self, part: Part, ident: str) -> ActionNode:
        node = self.cf_node(part, ident)
        if not isinstance(node, ActionNode):
            raise OperationError("wrong_kind", f"{ident!r} is not an action", ident)
        return node

    def _op_add_external_event(self, op: AddExternalEvent) -> None:
        part = self.cf_part(op.view)
        action = self._action(part, op.action)
        if (op.condition is None) == (op.source is None):
            raise OperationError("invalid", "an external event is a condition or a source")
        if op.source is not None:
            self._source_node(part, op.source)
        if op.name in self.node_ports(part, action):
            raise OperationError(
                "name_taken", f"the action already has an out-port {op.name!r}", action.id
            )
        ext = ExternalEvent(
            id=self.new_id("x"), name=op.name, condition=op.condition, source=op.source
        )
        action.external = [*action.external, ext]

    def _op_remove_external_event(self, op: RemoveExternalEvent) -> None:
        part = self.cf_part(op.view)
        action = self._action(part, op.action)
        ext = _find(action.external, op.event)
        if ext is None:
            raise OperationError("unknown_element", f"no external event {op.event!r}", op.event)
        self._drop_ports(part, action.id, {ext.name})
        action.external = [x for x in action.external if x.id != ext.id]

    def _op_wrap_in_parallel(self, op: WrapInParallel) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        if len(set(op.nodes)) != len(op.nodes):
            raise OperationError("not_allowed", "a node is listed twice")
        nodes = [self.cf_node(part, i) for i in op.nodes]
        scope = nodes[0].scope
        for n in nodes:
            if isinstance(n, StartNode):
                raise OperationError("not_allowed", "a start node stays in its scope", n.id)
            if n.scope != scope:
                raise OperationError("not_allowed", "the nodes must share one scope", n.id)
        selected = set(op.nodes)
        if op.entry is not None and op.entry not in selected:
            raise OperationError("not_allowed", "the entry must be one of the nodes", op.entry)
        outside_in = [
            c for c in cf.connections if c.target in selected and c.source.node not in selected
        ]
        entry = op.entry
        if entry is None:
            targets = {c.target for c in outside_in}
            entry = next((i for i in op.nodes if i in targets), None)
            if entry is None:
                entry = next((n.id for n in nodes if not isinstance(n, SourceNode)), None)
        block = ParallelNode(id=self.new_id("par"), scope=scope, join=op.join, paths=[])
        path = ParallelPath(id=self.new_id("pa"))
        block.paths = [path]
        start = StartNode(id=self.new_id("s"), scope=path.id)
        at = min(cf.nodes.index(n) for n in nodes)
        cf.nodes.insert(at, start)
        cf.nodes.insert(at, block)
        for n in nodes:
            n.scope = path.id
        kinds = {n.id: n for n in cf.nodes}
        drop: set[str] = set()
        for c in outside_in:
            if isinstance(kinds.get(c.source.node), SourceNode):
                drop.add(c.id)
            else:
                c.target = block.id
        leaving = [
            c for c in cf.connections if c.source.node in selected and c.target not in selected
        ]
        exits: list[str] = []
        end: EndNode | None = None
        for c in leaving:
            if isinstance(kinds[c.source.node], SourceNode):
                drop.add(c.id)
                continue
            if c.target not in exits:
                exits.append(c.target)
            if end is None:
                end = EndNode(id=self.new_id("e"), scope=path.id)
                cf.nodes.insert(cf.nodes.index(start) + 1, end)
            c.target = end.id
        self._drop_flow(part, drop)
        if entry is not None and not isinstance(kinds[entry], SourceNode):
            cf.connections.append(
                FlowConnection(
                    id=self.new_id("f"), source=FlowPort(node=start.id, port="out"), target=entry
                )
            )
        if len(exits) == 1:
            cf.connections.append(
                FlowConnection(
                    id=self.new_id("f"),
                    source=FlowPort(node=block.id, port="done"),
                    target=exits[0],
                )
            )

    def _op_move_to_scope(self, op: MoveToScope) -> None:
        part = self.cf_part(op.view)
        cf = part.controlflow
        node = self.cf_node(part, op.node)
        scope = self._scope(part, op.scope)
        if isinstance(node, StartNode):
            raise OperationError("not_allowed", "a start node stays in its scope", node.id)
        if isinstance(node, ParallelNode):
            own = {p.id for p in node.paths}
            inner = {
                p.id
                for n in _nodes_in_paths(cf, own)
                if isinstance(n, ParallelNode)
                for p in n.paths
            }
            if scope in own | inner:
                raise OperationError(
                    "not_allowed", "a parallel block cannot move into itself", node.id
                )
        if node.scope == scope:
            return
        node.scope = scope
        self._drop_flow(
            part,
            {c.id for c in cf.connections if node.id in (c.source.node, c.target)},
        )

    def _op_reorder_uses(self, op: ReorderUses) -> None:
        part = self.cf_part(op.view)
        if sorted(op.uses) != sorted(part.controlflow.uses):
            raise OperationError(
                "not_allowed", "the new uses-list must be a permutation of the old one"
            )
        part.controlflow.uses = list(op.uses)

    # -- layout, history, grouping -----------------------------------------------------

    def _layout_target(self, view: str, element: str) -> None:
        part = self._part(view)
        v: DataFlowView | ControlFlowView = (
            part.dataflow if part.dataflow.id == view else part.controlflow
        )
        if _find([*v.nodes, *v.connections], element) is None:
            raise OperationError("unknown_element", f"no element {element!r} in {view!r}", element)

    def _op_set_box(self, op: SetBox) -> None:
        self._layout_target(op.view, op.element)
        boxes = dict(self.doc.layout.get(op.view, {}))
        boxes[op.element] = op.box
        layout = dict(self.doc.layout)
        layout[op.view] = boxes
        self.doc.layout = layout

    def _op_clear_box(self, op: ClearBox) -> None:
        if op.element not in self.doc.layout.get(op.view, {}):
            raise OperationError("unknown_element", f"no box for {op.element!r}", op.element)
        self.drop_layout(op.view, [op.element])

    def _op_apply_diff(self, op: ApplyDiff) -> None:
        changes = [c for c in op.diff.changes if c.path != ["next_id"]]
        try:
            data = apply_json(self.doc.model_dump(mode="json"), Diff(changes=changes))
        except DiffError as exc:
            raise OperationError("diff_mismatch", exc.message) from None
        data["next_id"] = self.doc.next_id
        try:
            self.doc = Document.model_validate(data)
        except ValidationError as exc:
            raise OperationError("diff_mismatch", _first_error(exc)) from None
        _collect_ids(data, self.ids)
        self._ws = None

    def _op_batch(self, op: Batch) -> None:
        for inner in op.ops:
            self.run(inner)


def _without_external(sig: _Sig) -> _Sig:
    return _Sig(sig.instances, sig.names, sig.events, ())


def out_ports(
    doc: Document, view: str, node: str, *, loader: LibraryLoader = package_libraries
) -> list[str]:
    """The out-ports of a control-flow node, in order (what `connect_flow` accepts)."""
    editor = _Editor(doc, loader)
    part = editor.cf_part(view)
    return editor.node_ports(part, editor.cf_node(part, node))
