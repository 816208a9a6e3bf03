"""The editor: every handler mixin combined over one working copy, the table from
operation kind to handler, and `apply_ops` (all or nothing, on a copy of the document).
tests/test_ops.py checks that the table has exactly one handler per operation kind of
`Operation` (blocks/_ops/schema.py)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from .._diff import Diff, diff
from .._model import Document
from .._workspace import LibraryLoader, package_libraries
from .controlflow import ControlFlow
from .dataflow import DataFlow
from .declarations import Declarations
from .errors import OperationError
from .layout import Layout
from .removal import Removal
from .renaming import Renaming
from .schema import Operation, first_error
from .sync import ActionSync


class Editor(Declarations, DataFlow, Removal, ActionSync, Renaming, ControlFlow, Layout):
    """One working copy, mutated in place by the operations of one call."""

    def run(self, op: Operation) -> None:
        handler = HANDLERS.get(op.op)
        if handler is None:  # pragma: no cover - every operation has a handler
            raise OperationError("invalid", f"unknown operation {op.op!r}")
        try:
            handler(self, op)
        except ValidationError as exc:
            raise OperationError("invalid", first_error(exc)) from None


# Operation kind (the `op` of its model in blocks/_ops/schema.py) -> its handler.
HANDLERS: dict[str, Callable[[Editor, Any], None]] = {
    "add_import": Declarations._op_add_import,
    "remove_import": Declarations._op_remove_import,
    "add_type": Declarations._op_add_type,
    "update_type": Declarations._op_update_type,
    "remove_type": Declarations._op_remove_type,
    "add_function": Declarations._op_add_function,
    "update_function": Declarations._op_update_function,
    "remove_function": Declarations._op_remove_function,
    "add_device_type": Declarations._op_add_device_type,
    "update_device_type": Declarations._op_update_device_type,
    "remove_device_type": Declarations._op_remove_device_type,
    "set_implementation": Declarations._op_set_implementation,
    "add_attribute": Declarations._op_add_attribute,
    "update_attribute": Declarations._op_update_attribute,
    "remove_attribute": Declarations._op_remove_attribute,
    "add_instance": DataFlow._op_add_instance,
    "add_device": DataFlow._op_add_device,
    "add_variable": DataFlow._op_add_variable,
    "add_constant": DataFlow._op_add_constant,
    "add_port_node": DataFlow._op_add_port_node,
    "update_variable": DataFlow._op_update_variable,
    "update_constant": DataFlow._op_update_constant,
    "set_attribute": DataFlow._op_set_attribute,
    "set_array_length": DataFlow._op_set_array_length,
    "set_generic": DataFlow._op_set_generic,
    "connect": DataFlow._op_connect,
    "add_sink": DataFlow._op_add_sink,
    "remove_sink": DataFlow._op_remove_sink,
    "disconnect": DataFlow._op_disconnect,
    "insert_variable": DataFlow._op_insert_variable,
    "remove_node": Removal._op_remove_node,
    "rename": Renaming._op_rename,
    "add_flow_node": ControlFlow._op_add_flow_node,
    "connect_flow": ControlFlow._op_connect_flow,
    "disconnect_flow": ControlFlow._op_disconnect_flow,
    "update_flow_node": ControlFlow._op_update_flow_node,
    "add_path": ControlFlow._op_add_path,
    "remove_path": ControlFlow._op_remove_path,
    "add_external_event": ControlFlow._op_add_external_event,
    "remove_external_event": ControlFlow._op_remove_external_event,
    "wrap_in_parallel": ControlFlow._op_wrap_in_parallel,
    "move_to_scope": ControlFlow._op_move_to_scope,
    "reorder_uses": ControlFlow._op_reorder_uses,
    "set_box": Layout._op_set_box,
    "clear_box": Layout._op_clear_box,
    "apply_diff": Layout._op_apply_diff,
    "batch": Layout._op_batch,
}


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
    editor = Editor(Document.model_validate(before), loader, before)
    for op in ops:
        editor.run(op)
    after = editor.doc.model_dump(mode="json")
    try:
        result = Document.model_validate(after)
    except ValidationError as exc:
        raise OperationError("invalid", first_error(exc)) from None
    return OpResult(document=result, diff=diff(before, after), created=editor.created)


def out_ports(
    doc: Document, view: str, node: str, *, loader: LibraryLoader = package_libraries
) -> list[str]:
    """The out-ports of a control-flow node, in order (what `connect_flow` accepts)."""
    editor = Editor(doc, loader)
    part = editor.cf_part(view)
    return editor.node_ports(part, editor.cf_node(part, node))
