"""The one direction of dependency (blocks ← codegen ← server) and the public front door."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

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
            "TICK",
            "AttrInfo",
            "DataTriggering",
            "Diagnostic",
            "Diff",
            "DiffError",
            "Document",
            "DocumentError",
            "LibraryLoader",
            "OpResult",
            "Operation",
            "OperationError",
            "OutPort",
            "Part",
            "SourceRef",
            "Workspace",
            "apply_diff",
            "apply_ops",
            "check",
            "codes",
            "diff",
            "document_from_json",
            "document_to_json",
            "dump",
            "dumps",
            "execution_order",
            "expr",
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
            "specialise",
            "triggered_sets",
            "types",
            "views_consistent",
        ]
    )
    for name in blocks.__all__:
        assert hasattr(blocks, name), name


# The other public name lists (blocks' namespaces, codegen, its C back end): a change
# here is an API change too.
PUBLIC_NAMES = {
    "blocks.model": """ActionNode AliasTypeDecl ArrayTypeDecl AttributeDecl Body BodyNode Box
        CaseBranch CaseNode CompositeImpl Connection ConstantNode ControlFlowNode
        ControlFlowView DataFlowNode DataFlowView DeviceNode DeviceTypeDecl Document EndNode
        Endpoint EnumTypeDecl ExternalEvent FieldDecl FlowConnection FlowPort FunctionDecl
        GenericOutput GenericSpec Implementation Import InstanceNode InterruptTrigger
        ParallelNode ParallelPath PortDecl PortNode PrimitiveImpl RecordField RecordTypeDecl
        SourceNode StartNode SubrangeTypeDecl TerminalNode TimerTrigger Trigger TypeDecl
        VariableNode WaitCondition WaitNode""",
    "blocks.types": """BOOLEAN CHAR INTEGER INT_MAX INT_MIN PREDEFINED REAL STRING
        STRING_CAPACITY ArrayType EnumType FieldSpec RecordType RedefinedType ScalarType
        SubrangeType Type Value base_of coerce_value default_value field_type format_real
        format_type format_value is_open leaf_paths redefine subpath_type""",
    "blocks.expr": """Binary Call Expr ExprError ExprRuntimeError ExprSyntaxError ExprTypeError
        Field Index Literal Name Now Symbol TypedExpr Unary evaluate format_expr free_names
        parse_expr typecheck typecheck_expected""",
    "codegen": """BACKENDS PASSES PASS_NAMES Backend CheckFailed CodegenError Compiled
        MappedProgram RunError RunResult SeqProgram backend compile_program generate print_map
        print_seq run""",
    "codegen.c": "CC CEmitter c_string comment emit_c emit_module have_cc output_files",
}


@pytest.mark.parametrize("module", sorted(PUBLIC_NAMES))
def test_public_names(module: str) -> None:
    mod = importlib.import_module(module)
    assert sorted(mod.__all__) == sorted(PUBLIC_NAMES[module].split())
    for name in mod.__all__:
        assert hasattr(mod, name), name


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
