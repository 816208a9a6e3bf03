"""Dualflow's language: the document model, types and expressions, the checker, the
logical editing operations and the standard library. This is the front door; the
modules behind it are private."""

from ._check import Context, check, codes
from ._check._ports import DocumentPorts, FlowOutPort, document_ports
from ._dataflow import execution_order, triggered_sets
from ._diagnostics import Diagnostic, SourceRef, has_errors
from ._diff import Diff, DiffError, apply_diff, diff, invert
from ._io import (
    FORMAT_VERSION,
    MIGRATIONS,
    DocumentError,
    document_from_json,
    document_to_json,
    dump,
    dumps,
    json_schema,
    load,
    loads,
)
from ._model import Document, new_library, new_program
from ._ops import (
    Operation,
    OperationError,
    OpResult,
    apply_ops,
    operations_schema,
    parse_operation,
    parse_operations,
)
from ._workspace import (
    STDLIB_DIR,
    LibraryLoader,
    Part,
    Workspace,
    package_libraries,
    part_of_view,
    parts,
)

__all__ = [
    "FORMAT_VERSION",
    "MIGRATIONS",
    "STDLIB_DIR",
    "Context",
    "Diagnostic",
    "Diff",
    "DiffError",
    "Document",
    "DocumentError",
    "DocumentPorts",
    "FlowOutPort",
    "LibraryLoader",
    "OpResult",
    "Operation",
    "OperationError",
    "Part",
    "SourceRef",
    "Workspace",
    "apply_diff",
    "apply_ops",
    "check",
    "codes",
    "diff",
    "document_from_json",
    "document_ports",
    "document_to_json",
    "dump",
    "dumps",
    "execution_order",
    "has_errors",
    "invert",
    "json_schema",
    "load",
    "loads",
    "new_library",
    "new_program",
    "operations_schema",
    "package_libraries",
    "parse_operation",
    "parse_operations",
    "part_of_view",
    "parts",
    "triggered_sets",
]
