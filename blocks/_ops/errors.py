"""The error of an operation that cannot be applied, and its stable codes
(docs/operations.md)."""

from __future__ import annotations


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
