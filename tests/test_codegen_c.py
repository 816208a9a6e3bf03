"""The C back end (codegen/backends/c): generated C99 compiles with the strict flags, holds no
user text unescaped, evaluates expressions exactly as the reference evaluator, runs clean
under ASan and UBSan, runs its tasks on separate OS threads for `multi`, and its output
directory builds and runs by following its own README, with no server."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

import blocks
from blocks import expr as ex
from blocks import types as ty
from codegen.backends.c import _build
from codegen.backends.c._emit import CTYPE, CEmitter, _Fn, _reads, _uses, c_string, comment
from codegen.ir.seq import CallStmt, Dispatch, If, SeqProgram, Stmt
from codegen.passes import compile_program
from codegen.runs import run_directory, write_files
from machine import load_scenario, write_plant_params

ROOT = Path(__file__).resolve().parent.parent
PP = ROOT / "examples" / "pick_and_place.json"
SCEN = ROOT / "examples" / "scenarios"
HOSTILE = '*/ #include <x> "\n??/'

pytestmark = pytest.mark.usefixtures("c_toolchain")



def _compile(
    doc: blocks.Document, mapping: str, provenance: bool = True, check: bool = True
) -> tuple[Any, dict[str, str]]:
    """The passes with the C back end at the end: the mapped program and its files."""
    c = compile_program(doc, language="c", mapping=mapping, provenance=provenance, check=check)
    return c.mapped, c.files

@pytest.fixture(scope="module")
def pp() -> blocks.Document:
    return blocks.load(PP)


@pytest.fixture(scope="module")
def gen(pp: blocks.Document, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """PickAndPlace generated for each mapping, in its own directory."""
    out: dict[str, Path] = {}
    for mapping in ("sequential", "multi"):
        d = tmp_path_factory.mktemp(f"pp-{mapping}")
        _m, files = _compile(pp, mapping)
        write_files(files, d)
        out[mapping] = d
    return out


def _strict_compile(d: Path, files: list[str], tmp: Path) -> None:
    cmd = [_build.CC, *_build.STRICT, *_build.OPT, *_build.POSIX, "-I", str(d), "-c"]
    for f in files:
        proc = subprocess.run(
            [*cmd, str(d / f), "-o", str(tmp / (Path(f).stem + ".o"))],
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode == 0, proc.stderr


def test_generated_c_compiles_with_the_strict_flags(gen: dict[str, Path], tmp_path: Path) -> None:
    for d in gen.values():
        _strict_compile(
            d,
            [
                "program.c",
                "dualflow_rt.c",
                "df_sim.c",
                "df_hal_sim.c",
                "df_plant.c",
                "df_sim_main.c",
                "df_rt_main.c",
                "df_hal_stub.c",
                "df_json.c",
                "df_sim_all.c",
            ],
            tmp_path,
        )
    for flag in (
        "-std=c99",
        "-pedantic",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-Wconversion",
        "-Wshadow",
    ):
        assert flag in _build.STRICT
    assert "-ffp-contract=off" in _build.OPT and "-O2" in _build.OPT
    text = (gen["sequential"] / "Makefile").read_text()
    assert "-ffast-math" not in text and "-march=native" not in text


def test_no_heap_and_no_recursion(pp: blocks.Document, gen: dict[str, Path]) -> None:
    d = gen["sequential"]
    for f in d.glob("*.[ch]"):
        code = re.sub(r"/\*.*?\*/", "", f.read_text(), flags=re.S)
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", code), f.name
    mapped, _files = _compile(pp, "sequential")
    seq: SeqProgram = mapped.seq
    calls = {name: set(_callees(fn.body)) for name, fn in seq.functions.items()}
    state: dict[str, int] = {}

    def visit(n: str) -> None:  # depth-first: a back edge is recursion
        state[n] = 1
        for m in calls[n]:
            assert state.get(m) != 1, f"recursion through {n} -> {m}"
            if m not in state:
                visit(m)
        state[n] = 2

    for n in calls:
        if n not in state:
            visit(n)


def _callees(body: list[Stmt]) -> list[str]:
    out: list[str] = []
    for s in body:
        if isinstance(s, CallStmt):
            out.append(s.function)
        elif isinstance(s, If):
            out += _callees(s.then) + _callees(s.orelse)
        elif isinstance(s, Dispatch):
            for _pc, _l, b in s.cases:
                out += _callees(b)
        elif hasattr(s, "body") and hasattr(s, "handler"):
            out += _callees(s.body) + _callees(s.handler)  # type: ignore[attr-defined]
    return out


def _strip_comments(code: str) -> str:
    code = re.sub(r"/\*.*?\*/", "", code, flags=re.S)
    return "\n".join(line.rstrip() for line in code.splitlines() if line.strip())


def test_provenance_comments_can_be_switched_off(pp: blocks.Document) -> None:
    _m, on = _compile(pp, "sequential", provenance=True)
    _m, off = _compile(pp, "sequential", provenance=False)
    assert "std/Servo" in on["program.c"]  # a diagram element, in a comment
    assert "/* PickAndPlace/xAxis/sensor.x */" in on["program.c"]
    assert "/* PickAndPlace/xAxis/sensor.x */" not in off["program.c"]
    assert _strip_comments(on["program.c"]) == _strip_comments(off["program.c"])


def test_user_text_is_escaped(pp: blocks.Document, tmp_path: Path) -> None:
    """A hostile program name and instance name reach the code only escaped: the code
    compiles with the strict flags, and the name comes back intact from a run."""
    assert "*/" not in comment(HOSTILE) and "\n" not in comment(HOSTILE)
    assert "??" not in comment(HOSTILE)
    assert "\n" not in c_string(HOSTILE) and "??" not in c_string(HOSTILE)
    data = json.loads(PP.read_text())
    data["name"] = HOSTILE
    for n in data["body"]["dataflow"]["nodes"]:
        if n.get("name") == "MoveP1":
            n["name"] = HOSTILE.replace("\n", "").replace(" ", "")
    doc = blocks.loads(json.dumps(data))
    # the checker refuses both names (N011); the generator escapes them all the same
    assert sorted(d.ref.element for d in blocks.check(doc) if d.code == "N011") == ["doc", "i13"]
    _m, files = _compile(doc, "sequential", check=False)
    write_files(files, tmp_path)
    code = files["program.c"]
    assert "#include <x>" not in code.replace("/*", "\n/*").split("/*")[0]
    for line in code.splitlines():
        assert not line.lstrip().startswith("#include <x>")
    _strict_compile(tmp_path, ["program.c"], tmp_path)
    b = _build.compile_c(
        [tmp_path / "df_sim_all.c", tmp_path / "df_json.c", tmp_path / "df_sim_main.c"],
        tmp_path / "build",
        stem="sim",
        include=[tmp_path],
    )
    params = write_plant_params(load_scenario(SCEN / "nominal.json"), tmp_path / "n.params")
    proc = subprocess.run(
        [str(b.path), str(params), "--ticks", "10"], capture_output=True, text=True, check=True
    )
    assert json.loads(proc.stdout.splitlines()[-1])["program"] == HOSTILE


def test_the_usage_scan_reads_code_not_comments_or_string_literals() -> None:
    """Which locals a function declares is read from its code: a user name in a
    provenance comment or a STRING literal never makes a name look used or read."""
    assert not _uses(["    x = 1; /* v_k k */"], "v_k")
    assert not _uses(["    x = 1; /* P->r[0] */"], "P->")
    assert not _uses(['    s = "v_k /* x"; y = 1; /* v_k */'], "v_k")
    assert _uses(['    s = "a/*"; v_k = 1; /* b */'], "v_k")
    assert _uses(['    /* "a */ v_k = 1; /* " */'], "v_k")
    assert not _reads(['    v_k = 1; /* v_k + 1 */ s = "v_k";'], "v_k")
    assert _reads(['    s = "*/"; y = v_k;'], "v_k")


# ---- expressions -----------------------------------------------------------------------

I32 = (-(2**31), -(2**31) + 1, -7, -1, 0, 1, 2, 7, 2**31 - 1)
REALS = (0.0, -0.0, 1.5, -2.25, 1e308, -1e-320, float("inf"), float("-inf"), float("nan"), 3.0)
INT_EXPRS = [
    "a + b",
    "a - b",
    "a * b",
    "a DIV b",
    "a MOD b",
    "-a",
    "ABS(a)",
    "MIN(a, b)",
    "MAX(a, b)",
    "LIMIT(a, b, 3)",
    "(a DIV b) + (b MOD a)",
    "TRUNC(x)",
    "a = b",
    "a < b",
]
REAL_EXPRS = [
    "x / y",
    "x + y * 2.0",
    "SQRT(x)",
    "LN(x)",
    "EXP(x)",
    "SIN(x)",
    "COS(y)",
    "TAN(x)",
    "ATAN2(x, y)",
    "MIN(x, y)",
    "MAX(x, y)",
    "LIMIT(x, y, 2.0)",
    "FLOAT(a) / x",
    "ABS(x)",
    "x > y",
    "(x < y) OR (x / y > 1.0)",
    "(x # x) AND (y / (x - x) > 1.0)",
    "(a > 0) OR (b DIV (a - a) > 1)",
]


class _Low:
    """Stands in for the lowering pass: error sites by code."""

    def __init__(self) -> None:
        self.codes: list[str] = []

    def site(self, code: str, element: str, ref: Any, message: str = "") -> int:
        self.codes.append(code)
        return len(self.codes) - 1


def test_expressions_match_the_reference_evaluator(tmp_path: Path) -> None:
    from codegen.ir.seq import Local
    from codegen.sch2seq import _Compiler

    types = {"a": ty.INTEGER, "b": ty.INTEGER, "x": ty.REAL, "y": ty.REAL}
    lookup = {k: ex.Symbol(k, t) for k, t in types.items()} if hasattr(ex, "Symbol") else {}

    def typed(text: str) -> ex.TypedExpr:
        return ex.typecheck(text, lambda n: lookup.get(n))  # type: ignore[arg-type,return-value]

    low = _Low()
    part = SimpleNamespace(path="T", ref=None, names={})
    env = {k: [Local(k)] for k in types}
    inputs = [(a, b, x, y) for a in I32 for b in I32[::2] for x in REALS for y in REALS[::3]]
    seq = SeqProgram("t", "t", 0.001, [], [], {}, [], [], [], [], [], [], [], 0, 0, {}, {})
    em = CEmitter(seq, SimpleNamespace(tasks=[], processors=1, name="t"), provenance=False)
    lines = ["#include <math.h>", "#include <stdio.h>", '#include "dualflow_rt.h"', ""]
    exprs = INT_EXPRS + REAL_EXPRS
    for i, text in enumerate(exprs):
        ir = _Compiler(low, part, 0, env=env, types=types).leaves(typed(text))[0]  # type: ignore[arg-type]
        fn = _Fn(
            f"e{i}",
            0,
            0,
            {"a": "i", "b": "i", "x": "d", "y": "d"},
            {"a": "a", "b": "b", "x": "x", "y": "y"},
        )
        fn.attempts.append(["*err", "FAIL", False])
        body: list[str] = []
        code, _cty = em.ex(ir, fn, body, "    ")
        lines.append(
            f"static int e{i}(int32_t a, int32_t b, double x, double y, double *out, long *err)"
        )
        lines.append("{")
        for name, t in fn.temps:
            lines.append(f"    {CTYPE[t]} {name};")
        lines += body
        lines.append(f"    *out = (double)({code});")
        lines.append("    (void)a; (void)b; (void)x; (void)y; (void)err;")
        lines.append("    if (out == NULL) goto FAIL;")
        lines.append("    return 0;")
        lines.append("FAIL:")
        lines.append("    return 1;")
        lines.append("}")
    lines.append("int main(void)")
    lines.append("{")
    lines.append("    int32_t a, b; double x, y, v; long err; int rc, i;")
    lines.append('    while (scanf("%d %d %lf %lf", &a, &b, &x, &y) == 4) {')
    for i in range(len(exprs)):
        lines.append(f"        err = -1; rc = e{i}(a, b, x, y, &v, &err);")
        lines.append('        if (rc) printf("E%ld ", err); else printf("%a ", v);')
    lines.append('        printf("\\n");')
    lines.append("    }")
    lines.append("    (void)i;")
    lines.append("    return 0;")
    lines.append("}")
    src = tmp_path / "expr.c"
    src.write_text("\n".join(lines).replace("{ *err = ", "{ *err = "))
    rt = _build.RUNTIME_DIR / "dualflow_rt.c"
    b = _build.compile_c([src, rt], tmp_path, stem="expr", include=[_build.RUNTIME_DIR])
    feed = "\n".join(f"{a} {b} {x!r} {y!r}" for a, b, x, y in inputs) + "\n"
    proc = subprocess.run([str(b.path)], input=feed, capture_output=True, text=True, check=True)
    rows = proc.stdout.splitlines()
    assert len(rows) == len(inputs)
    checked = 0
    for (a, bb, x, y), row in zip(inputs, rows, strict=True):
        got = row.split()
        for text, g in zip(exprs, got, strict=True):
            env_v = {"a": a, "b": bb, "x": x, "y": y}
            try:
                want: Any = ex.evaluate(typed(text), env_v)
            except ex.ExprRuntimeError as e:
                assert g.startswith("E"), (
                    f"{text} at {env_v}: reference fails ({e.code}), C gives {g}"
                )
                assert low.codes[int(g[1:])] == e.code, f"{text} at {env_v}"
                continue
            assert not g.startswith("E"), f"{text} at {env_v}: C fails with {low.codes[int(g[1:])]}"
            v = float.fromhex(g)
            w = float(want)
            assert (v == w and str(v) == str(w)) or (v != v and w != w), (
                f"{text} at {env_v}: {v} != {w}"
            )
            checked += 1
    assert checked > 10000


# ---- runs --------------------------------------------------------------------------------


def test_asan_ubsan_clean(gen: dict[str, Path], tmp_path: Path) -> None:
    """PickAndPlace under -fsanitize=address,undefined -fno-sanitize-recover=all: a
    nominal run, a missed grasp and a device fault, clean."""
    d = gen["multi"]
    b = _build.compile_c(
        [d / "df_sim_all.c", d / "df_json.c", d / "df_sim_main.c"],
        tmp_path,
        stem="sim-asan",
        sanitize=True,
        include=[d],
    )
    assert "-fsanitize=address,undefined" in _build.SANITIZE
    assert "-fno-sanitize-recover=all" in _build.SANITIZE
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0"}
    for name in ("nominal", "no_object", "sensor_dead"):
        params = write_plant_params(
            load_scenario(SCEN / f"{name}.json"), tmp_path / f"{name}.params"
        )
        proc = subprocess.run(
            [str(b.path), str(params)],
            capture_output=True,
            text=True,
            env=env,
            timeout=300,
            check=False,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert "runtime error" not in proc.stderr and "Sanitizer" not in proc.stderr
        out = json.loads(proc.stdout.splitlines()[-1])
        assert out["event"] == ("done" if name == "nominal" else "error")


def test_multi_has_no_data_races(gen: dict[str, Path], tmp_path: Path) -> None:
    """The worker threads of `multi` under ThreadSanitizer: no data race."""
    d = gen["multi"]
    b = _build.compile_c(
        [d / "df_sim_all.c", d / "df_json.c", d / "df_sim_main.c"],
        tmp_path,
        stem="sim-tsan",
        sanitize="thread",
        include=[d],
    )
    params = write_plant_params(load_scenario(SCEN / "dx_plus5.json"), tmp_path / "p.params")
    proc = subprocess.run(
        [str(b.path), str(params)], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ThreadSanitizer" not in proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1])["event"] == "done"


def test_multi_runs_its_tasks_on_separate_os_threads(gen: dict[str, Path]) -> None:
    d = gen["multi"]
    meta = json.loads((d / "program.json").read_text())
    assert meta["processors"] > 1
    assert "barrier_wait(&P->workers->barrier)" in (d / "dualflow_rt.c").read_text()
    assert "df_rt_parallel" in (d / "program.c").read_text()
    out = run_directory(d, "c", SCEN / "nominal.json", ticks=200, measure=True)
    measured = out["measured"]  # execution times per task, for the schedulability report
    assert set(measured) == {t["name"] for t in meta["tasks"]}
    assert all(m["releases"] > 0 and m["max_ns"] >= m["mean_ns"] > 0 for m in measured.values())
    ids = out["native_thread_ids"]
    assert len(ids) == meta["processors"]
    assert len(set(ids.values())) == meta["processors"]  # a kernel thread per processor
    assert all(v > 0 for v in ids.values())
    # every task ran on the thread of its processor (recorded from inside the task)
    tids = out["task_thread_ids"]
    for task in meta["tasks"]:
        if tids[task["name"]]:
            assert tids[task["name"]] == ids[f"processor {task['processor']}"], task["name"]
    assert len({tids[t["name"]] for t in meta["tasks"] if tids[t["name"]]}) > 1


def test_output_builds_and_runs_by_its_readme(gen: dict[str, Path], tmp_path: Path) -> None:
    """Follow README.md in a copy of the directory: make, run ./sim, ./rt-sim, make rt,
    plant parameters for another scenario, the Python runner with its .npz trace."""
    d = tmp_path / "out"
    shutil.copytree(gen["sequential"], d, ignore=shutil.ignore_patterns("build"))
    readme = (d / "README.md").read_text()
    for step in (
        "make",
        "./sim nominal.params",
        "./rt-sim nominal.params --ticks 100",
        "python3 -m dualflow_c.plant_params SCENARIO.json scenario.params",
        "python3 -m dualflow_c.runner --scenario SCENARIO.json --trace trace.npz",
    ):
        assert step in readme, step
    subprocess.run(["make"], cwd=d, check=True, capture_output=True, timeout=300)
    out = json.loads(
        subprocess.run(
            ["./sim", "nominal.params"], cwd=d, check=True, capture_output=True, text=True
        ).stdout.splitlines()[-1]
    )
    assert out["event"] == "done" and out["error"] is None
    assert abs(out["object"]["x"] - 0.30) < 5e-3 and abs(out["object"]["y"] - 0.05) < 5e-3
    rt = subprocess.run(
        ["./rt-sim", "nominal.params", "--ticks", "50", "--no-fifo"],
        cwd=d,
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    rto = json.loads(rt.stdout.splitlines()[-1])
    assert rto["ticks"] == 50 and rto["sim_s"] >= 0.045  # 50 ticks of 1 ms on the clock
    assert (rto["event"], rto["error"]) == ("stopped", None)  # the cut asked for, no error
    subprocess.run(["make", "rt"], cwd=d, check=True, capture_output=True, timeout=300)
    stub = subprocess.run(
        ["./rt", "none", "--ticks", "5", "--no-fifo"],
        cwd=d,
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert json.loads(stub.stdout.splitlines()[-1])["ticks"] == 5
    assert json.loads(stub.stdout.splitlines()[-1])["event"] == "stopped"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run(
        [
            sys.executable,
            "-m",
            "dualflow_c.plant_params",
            str(SCEN / "no_object.json"),
            "no.params",
        ],
        cwd=d,
        check=True,
        env=env,
        timeout=120,
    )
    no = json.loads(
        subprocess.run(
            ["./sim", "no.params"], cwd=d, check=True, capture_output=True, text=True
        ).stdout.splitlines()[-1]
    )
    assert no["event"] == "error" and no["error"]["code"] == "missed"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "dualflow_c.runner",
            "--scenario",
            str(SCEN / "nominal.json"),
            "--trace",
            "trace.npz",
        ],
        cwd=d,
        check=True,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert json.loads(proc.stdout.splitlines()[-1])["event"] == "done"
    import numpy as np

    tr = np.load(d / "trace.npz")
    assert "x.pos" in tr.files and "PickAndPlace/xAxis.pos" in tr.files and "t" in tr.files


def test_simulation_speed(gen: dict[str, Path], tmp_path: Path) -> None:
    """The whole loop in C: PickAndPlace far faster than real time (the target, 10,000x,
    is measured and reported in docs/codegen_c.md; a loaded machine gets a margin)."""
    d = gen["sequential"]
    b = _build.compile_c(
        [d / "df_sim_all.c", d / "df_json.c", d / "df_sim_main.c"],
        tmp_path,
        stem="sim",
        include=[d],
    )
    params = write_plant_params(load_scenario(SCEN / "nominal.json"), tmp_path / "n.params")
    best = 0.0
    for _ in range(5):
        out = json.loads(
            subprocess.run(
                [str(b.path), str(params)], capture_output=True, text=True, check=True
            ).stdout.splitlines()[-1]
        )
        best = max(best, out["ticks"] * 0.001 / out["sim_s"])
    print(f"PickAndPlace in C: {best:,.0f}x real time")
    assert best >= 2000
