"""The one direction of dependency (blocks ← codegen ← server, machine ← codegen and server,
blocks and machine apart) and the public front doors.

A module whose name starts with `_` (in any component: `blocks._model`,
`blocks._check._flow`, `codegen.backends.c._emit`), and a name starting with `_` in any module
(`codegen.sch2seq._Compiler`), is private to its top-level package: no file outside the
package imports it. Tests of a module may import it: `TESTS_OF` below says which test files
test which private modules; every other file, the shared test libraries (`codegenlib.py`,
`flowlib.py`, `checkerlib.py`, `needs.py`, …) included, uses public names only.
docs/architecture.md lists each package's public API.
"""

from __future__ import annotations

import ast
import fnmatch
import functools
import importlib
import importlib.util
from collections.abc import Iterator
from pathlib import Path

import pytest

import blocks
import machine

ROOT = Path(__file__).resolve().parent.parent
FORBIDDEN = {
    "blocks": {"codegen", "machine", "server"},
    "codegen": {"server"},
    "machine": {"blocks", "codegen", "server"},
}
# the packages whose private modules are guarded
PACKAGES = ("blocks", "codegen", "server", "machine")
SOURCES = (*PACKAGES, "tools", "bench", "tests")  # every directory of Python files

# Tests of a module may import it. A test file (tests/test_*.py, matched by the pattern on
# the left) may import the private modules and names of the modules on the right, each
# standing for itself and everything in it (a package stands for its modules). Nothing
# else in tests/ is a test of a private module.
TESTS_OF: dict[str, tuple[str, ...]] = {
    "test_types.py": ("blocks._types",),
    "test_expr.py": ("blocks._expr",),
    "test_io.py": ("blocks._io",),
    "test_dataflow.py": ("blocks._graph",),  # the cycles behind the data-triggered sets
    "test_ops.py": ("blocks._ops", "blocks._diff"),  # operations and the diffs they return
    "test_ops_properties.py": ("blocks._ops", "blocks._diff"),
    # the rules written once against the operations' own reading of them
    "test_rules.py": ("blocks._ops",),
    "test_views.py": ("blocks._check._views",),
    "test_check_*.py": ("blocks._check",),  # one family of rules each, run alone
    "test_codegen_c*.py": ("codegen.backends.c",),
    # The C emitter's expressions against the reference evaluator, compiled from the
    # expression text by the lowering's own expression compiler.
    "test_codegen_c.py": ("codegen.sch2seq",),
    "test_plant_c.py": ("codegen.backends.c._build",),  # the C plant, built alone
    "test_type_table.py": ("blocks._check._typetable",),  # its bounds
}


@functools.cache
def _parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"))


def _imports(path: Path) -> set[str]:
    """The top-level packages a file imports (absolute imports)."""
    return {name.split(".")[0] for _line, _st, name in _imported_names(_parse(path))}


def test_no_import_against_the_arrow() -> None:
    offenders = []
    for package, forbidden in FORBIDDEN.items():
        for path in (ROOT / package).rglob("*.py"):
            bad = _imports(path) & forbidden
            if bad:
                offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert offenders == []


def _private(name: str) -> bool:
    """Whether a dotted name is private to its top-level package (dunders are not)."""
    return any(c.startswith("_") and not c.endswith("__") for c in name.split(".")[1:])


def _imported_names(tree: ast.Module) -> Iterator[tuple[int, str, str]]:
    """(line, statement, dotted name) of every absolute import: `import a.b` is `a.b`,
    `from a.b import c` is `a.b.c`; and attribute chains on an imported package up to their
    first private component (`blocks._types` of `blocks._types.INTEGER` after
    `import blocks`)."""
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, "import", a.name
                if a.asname is None:
                    bound.add(a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            for a in node.names:
                yield node.lineno, f"from {node.module} import", f"{node.module}.{a.name}"
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            chain: list[str] = []
            inner: ast.expr = node
            while isinstance(inner, ast.Attribute):
                chain.append(inner.attr)
                inner = inner.value
            if isinstance(inner, ast.Name) and inner.id in bound:
                names = [inner.id, *reversed(chain)]
                for k in range(2, len(names) + 1):
                    if _private(".".join(names[:k])):
                        yield node.lineno, "uses", ".".join(names[:k])
                        break


def _under(name: str, module: str) -> bool:
    return name == module or name.startswith(module + ".")


def _tested_by(path: Path) -> tuple[str, ...]:
    """The private modules a file is a test of (TESTS_OF)."""
    if path.parent != ROOT / "tests":
        return ()
    return tuple(
        m for pattern, ms in TESTS_OF.items() if fnmatch.fnmatch(path.name, pattern) for m in ms
    )


@functools.cache
def _private_imports() -> list[tuple[Path, int, str, str]]:
    """(file, line, statement, dotted name) of every private module or name used from
    outside its top-level package."""
    found = []
    for source in SOURCES:
        for path in sorted((ROOT / source).rglob("*.py")):
            top = path.relative_to(ROOT).parts[0]
            seen: set[tuple[int, str]] = set()
            for line, statement, name in _imported_names(_parse(path)):
                package = name.split(".")[0]
                private = package in PACKAGES and package != top and _private(name)
                if private and (line, name) not in seen:
                    seen.add((line, name))
                    found.append((path, line, statement, name))
    return found


def test_no_private_import_across_packages() -> None:
    offenders: dict[tuple[str, int, str], list[str]] = {}
    for path, line, statement, name in _private_imports():
        if not any(_under(name, m) for m in _tested_by(path)):
            shown = name.rsplit(".", 1)[1] if statement.startswith("from ") else name
            offenders.setdefault((str(path.relative_to(ROOT)), line, statement), []).append(shown)
    if offenders:
        lines = [f"  {f}:{n}: {st} {', '.join(ns)}" for (f, n, st), ns in sorted(offenders.items())]
        pytest.fail(
            "private modules or names used outside their package; use the public API "
            "(docs/architecture.md), or, in a test of that module, list it in TESTS_OF:\n"
            + "\n".join(lines),
            pytrace=False,
        )


def test_every_test_exception_is_needed() -> None:
    used = {
        (path.name, m)
        for path, _line, _statement, name in _private_imports()
        for m in _tested_by(path)
        if _under(name, m)
    }
    stale = []
    for pattern, modules in TESTS_OF.items():
        files = [p.name for p in (ROOT / "tests").glob(pattern)]
        for m in modules:
            if importlib.util.find_spec(m) is None:
                stale.append(f"{pattern}: {m} does not exist")
            elif not any((f, m) in used for f in files):
                stale.append(f"{pattern}: no such test imports {m}'s private names: drop it")
    if stale:
        pytest.fail("TESTS_OF in tests/test_architecture.py:\n  " + "\n  ".join(stale), False)


def test_the_machine_is_used_through_its_front_door() -> None:
    # Outside machine/, only `machine` itself (its __all__) is imported, never a module
    # behind it; the machine's own tests included, like everybody else.
    offenders = []
    for top in ("blocks", "codegen", "server", "tests", "tools", "bench"):
        for path in (ROOT / top).rglob("*.py"):
            names = {name for _line, _st, name in _imported_names(_parse(path))}
            bad = {m for m in names if m.startswith("machine._")}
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
            "TICK",
            "AttrInfo",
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
            "frozen_heap",
            "function_events",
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
            "settle_heap",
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
    "blocks.build": "Condition Drawing Editing EndpointSpec endpoint program",
    "blocks.types": """BOOLEAN CHAR INTEGER INT_MAX INT_MIN PREDEFINED REAL STRING
        STRING_CAPACITY ArrayType EnumType FieldSpec RecordType RedefinedType ScalarType
        SubrangeType Type Value base_of coerce_value compatible default_value field_type format_real
        format_type format_value is_open leaf_paths redefine subpath_type""",
    "blocks.expr": """Binary Call Expr ExprError ExprRuntimeError ExprSyntaxError ExprTypeError
        Field Index Literal Name Now Symbol TypedExpr Unary evaluate format_expr free_names
        parse_expr typecheck typecheck_expected""",
    "codegen": """BACKENDS PASSES PASS_NAMES Backend CheckFailed CodegenError Compiled
        MappedProgram RunError RunResult Scalar SeqProgram backend compile_program generate
        print_map print_seq run""",
    "codegen.backends.c": "CC CEmitter c_string comment emit_c emit_module have_cc output_files",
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
    for package in ("blocks", "codegen", "machine", "server"):
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(_parse(path)):
                if (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Name)
                    and node.func.id in ("eval", "exec", "compile")
                ):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


PASSES = ["doc2res", "res2thr", "thr2sch", "sch2seq", "seq2map"]


def _codegen_imports(path: Path) -> set[str]:
    """The codegen modules a module of codegen/ imports (relative imports resolved)."""
    package = ["codegen", *path.relative_to(ROOT / "codegen").parent.parts]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module.startswith("codegen"):
                found.add(module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("codegen"))
    return found


def _pass_files(name: str) -> list[Path]:
    """The files of a pass: codegen/<name>.py, or every module of the package
    codegen/<name>/."""
    package = ROOT / "codegen" / name
    if package.is_dir():
        return sorted(package.rglob("*.py"))
    return [ROOT / "codegen" / f"{name}.py"]


def test_passes_import_ir_modules_only() -> None:
    """Each IR has its own module under codegen/ir/; a pass imports the IRs it reads and
    writes (and the shared helpers of codegen/_common.py), never another pass; an IR
    module imports no pass. A pass that is a package (codegen/sch2seq/) may also import
    its own modules."""
    offenders = []
    for name in PASSES:
        files = _pass_files(name)
        assert files and all(f.is_file() for f in files), name
        own = f"codegen.{name}" if (ROOT / "codegen" / name).is_dir() else None
        for path in files:
            for module in sorted(_codegen_imports(path)):
                allowed = (
                    module.startswith("codegen.ir.")
                    or module == "codegen._common"
                    or (own is not None and _under(module, own))
                )
                if not allowed:
                    offenders.append(f"{path.relative_to(ROOT)} imports {module}")
    for path in sorted((ROOT / "codegen" / "ir").glob("*.py")):
        for module in sorted(_codegen_imports(path)):
            if module.split(".")[-1] in PASSES:
                offenders.append(f"{path.relative_to(ROOT)} imports the pass {module}")
    assert offenders == []


def test_both_back_ends_have_one_shape() -> None:
    """Each back end is a package under codegen/backends/ and an entry of the one table;
    its output holds its main file, its runner and the shared runner command line, and
    runs through the one harness (codegen.runs.run_directory reads only the table)."""
    from codegen import BACKENDS
    from codegen.passes import compile_program

    doc = blocks.load(ROOT / "examples" / "pick_and_place.json")
    assert set(BACKENDS) == {"python", "c"}
    for name, be in BACKENDS.items():
        assert (ROOT / "codegen" / "backends" / name / "__init__.py").is_file(), name
        files = compile_program(doc, language=name).files
        runner = be.runner.replace(".", "/") + ".py"
        cli = be.runner.rsplit(".", 1)[0].replace(".", "/") + "/runner_cli.py"
        assert {be.main, runner, cli} <= set(files), (name, sorted(files)[:20])
        shared = (ROOT / "codegen" / "backends" / "runner_cli.py").read_text(encoding="utf-8")
        assert files[cli] == shared, name
    assert not list((ROOT / "codegen" / "c").glob("**/*.py"))  # the old second layout
