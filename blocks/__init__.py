"""Dualflow's language: the document model, types and expressions, the checker, the
logical editing operations and the standard library. This is the front door; the
modules behind it are private."""

from ._check import check, codes
from ._dataflow import execution_order, triggered_sets
from ._diagnostics import Diagnostic, SourceRef, has_errors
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
from ._model import Document
from ._workspace import Part, Workspace, package_libraries, part_of_view, parts

__all__ = [
    "FORMAT_VERSION",
    "MIGRATIONS",
    "Diagnostic",
    "Document",
    "DocumentError",
    "Part",
    "SourceRef",
    "Workspace",
    "check",
    "codes",
    "document_from_json",
    "document_to_json",
    "dump",
    "dumps",
    "execution_order",
    "has_errors",
    "json_schema",
    "load",
    "loads",
    "package_libraries",
    "part_of_view",
    "parts",
    "triggered_sets",
]
