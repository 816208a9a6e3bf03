"""The one direction of dependency (blocks ← codegen ← server) and the public front door."""

from __future__ import annotations

import ast
from pathlib import Path

import blocks

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = {"blocks": {"codegen", "server"}, "codegen": {"server"}}


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


def test_no_import_against_the_arrow() -> None:
    offenders = []
    for package, forbidden in FORBIDDEN.items():
        for path in (ROOT / package).rglob("*.py"):
            bad = _imports(path) & forbidden
            if bad:
                offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert offenders == []


def test_public_names_of_blocks() -> None:
    # A change here is a change of the language's public API: update on purpose.
    assert sorted(blocks.__all__) == sorted(
        [
            "FORMAT_VERSION",
            "Context",
            "MIGRATIONS",
            "STDLIB_DIR",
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
    )
    for name in blocks.__all__:
        assert hasattr(blocks, name), name


def test_no_eval_or_exec_anywhere() -> None:
    # User text is parsed by the project's own parsers, never evaluated by Python.
    offenders = []
    for package in ("blocks", "codegen", "server"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Name)
                    and node.func.id in ("eval", "exec", "compile")
                ):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []
