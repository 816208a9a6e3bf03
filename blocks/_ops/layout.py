"""Operations on the layout (boxes of elements), on history (applying a diff: undo, redo)
and grouping (a batch of operations as one gesture)."""

from __future__ import annotations

from pydantic import ValidationError

from .._diff import Diff, DiffError, apply_json
from .._model import (
    ControlFlowView,
    DataFlowView,
    Document,
)
from .core import (
    EditorCore,
    collect_ids,
)
from .errors import OperationError
from .schema import (
    ApplyDiff,
    Batch,
    ClearBox,
    SetBox,
    first_error,
)


class Layout(EditorCore):
    """The handlers of layout, history and grouping."""

    def _layout_target(self, view: str, element: str) -> None:
        part = self._part(view)
        v: DataFlowView | ControlFlowView = (
            part.dataflow if part.dataflow.id == view else part.controlflow
        )
        if self.find(v.nodes, element) is None and self.find(v.connections, element) is None:
            raise OperationError("unknown_element", f"no element {element!r} in {view!r}", element)

    def _op_set_box(self, op: SetBox) -> None:
        self._layout_target(op.view, op.element)
        # in place (as `drop_layout`): assigning a new mapping would validate every box
        self.doc.layout.setdefault(op.view, {})[op.element] = op.box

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
            raise OperationError("diff_mismatch", first_error(exc)) from None
        collect_ids(data, self.ids)
        self._ws = None

    def _op_batch(self, op: Batch) -> None:
        for inner in op.ops:
            self.run(inner)
