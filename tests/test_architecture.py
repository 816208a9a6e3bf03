"""The one direction of dependency (blocks ← codegen ← server, machine ← codegen and server,
blocks and machine apart) and the public front doors."""

from __future__ import annotations

import ast
from pathlib import Path

import blocks
import machine

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = {
    "blocks": {"codegen", "machine", "server"},
    "codegen": {"server"},
    "machine": {"blocks", "codegen", "server"},
}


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


def _modules_imported(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return found


def test_the_machine_is_used_through_its_front_door() -> None:
    # Outside machine/, only `machine` itself (its __all__) is imported, never a module
    # behind it; the machine's own tests included, like everybody else.
    offenders = []
    for top in ("blocks", "codegen", "server", "tests", "tools", "bench"):
        for path in (ROOT / top).rglob("*.py"):
            bad = {m for m in _modules_imported(path) if m.startswith("machine._")}
            if bad:
                offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert offenders == []


def test_public_names_of_machine() -> None:
    # A change here is a change of the machine's public API (machine/__init__.py).
    assert sorted(machine.__all__) == sorted(
        [
            "ACTUATOR_DEAD",
            "ACTUATOR_SATURATED",
            "AXIS_NAMES",
            "CHANNEL_FAULTS",
            "CHANNEL_NAMES",
            "END_STOP",
            "FAULT_KINDS",
            "OBJECT_FAULTS",
            "OK",
            "SENSOR_DEAD",
            "SENSOR_STUCK",
            "SERVO_KI",
            "SERVO_KP",
            "SERVO_T",
            "STATUS_NAMES",
            "AxisParams",
            "Expectation",
            "Fault",
            "Machine",
            "MachineParams",
            "ObjectParams",
            "Scenario",
            "ScenarioError",
            "c_files",
            "default_axes",
            "discretise",
            "dumps_scenario",
            "gaussian",
            "load_scenario",
            "loads_scenario",
            "plant_params_main",
            "plant_params_text",
            "python_files",
            "scenario_from_json",
            "write_plant_params",
        ]
    )
    for name in machine.__all__:
        assert hasattr(machine, name), name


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
    for package in ("blocks", "codegen", "machine", "server"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Name)
                    and node.func.id in ("eval", "exec", "compile")
                ):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []
