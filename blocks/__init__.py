"""Dualflow's language: the document model, types and expressions, the checker, the
logical editing operations and the standard library.

The public API is this module's `__all__` and three namespaces for the larger vocabularies:
`blocks.model` (every element of a document), `blocks.types` (resolved types and values)
and `blocks.expr` (the expression language); and `blocks.build`, documents built in Python
by the tools and the tests. Here: documents in and out (`load`,
`dumps`, migrations, JSON Schema), the workspace and its parts, the checker (`check`,
`codes`, `Diagnostic`) and its `Context` (what every rule resolves: types, interfaces,
attributes with `AttrInfo` and the built-in `TICK`, open arrays fixed by `specialise`,
the control-flow `out_ports` of a node, the data-triggered sets), the editing
operations with their diffs, and `frozen_heap`/`settle_heap`, which keep large checks and
compilations out of the garbage collector's repeated walks (blocks/_heap.py). Every
module with a leading underscore is private to this package; other packages import from
here (tests/test_architecture.py enforces it).
"""

from . import build, expr, model, types
from ._check import Context, check, codes
from ._check._context import TICK, AttrInfo, specialise
from ._check._flow import OutPort, out_ports
from ._check._ports import DocumentPorts, FlowOutPort, document_ports
from ._check._views import views_consistent
from ._dataflow import DataTriggering, execution_order, triggered_sets
from ._diagnostics import Diagnostic, SourceRef, has_errors
from ._diff import Diff, DiffError, apply_diff, apply_json, diff, invert
from ._heap import frozen_heap
from ._heap import settle as settle_heap
from ._io import (
    FORMAT_VERSION,
    MIGRATIONS,
    DocumentError,
    canonical_text,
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
from ._rules import function_events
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
    "TICK",
    "AttrInfo",
    "Context",
    "DataTriggering",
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
    "OutPort",
    "Part",
    "SourceRef",
    "Workspace",
    "apply_diff",
    "apply_json",
    "apply_ops",
    "build",
    "canonical_text",
    "check",
    "codes",
    "diff",
    "document_from_json",
    "document_ports",
    "document_to_json",
    "dump",
    "dumps",
    "execution_order",
    "expr",
    "frozen_heap",
    "function_events",
    "has_errors",
    "invert",
    "json_schema",
    "load",
    "loads",
    "model",
    "new_library",
    "new_program",
    "operations_schema",
    "out_ports",
    "package_libraries",
    "parse_operation",
    "parse_operations",
    "part_of_view",
    "parts",
    "settle_heap",
    "specialise",
    "triggered_sets",
    "types",
    "views_consistent",
]
