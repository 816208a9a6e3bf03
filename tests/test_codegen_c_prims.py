"""The C bodies of the `std` primitives (codegen/backends/c/_prims.py) equal the Python bodies
(codegen/backends/python/prims.py) bit for bit: the same outputs, event and error site
for the same inputs, edge cases included (zero distance, triangular profiles, the end of
a profile, counter overflow, touching on one side)."""

from __future__ import annotations

import importlib.util
import math
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from codegen import Scalar
from codegen.backends.c import _build, _prims
from codegen.backends.c._emit import CTYPE, _Fn
from codegen.backends.python import prims as py_prims
from codegen.ir.seq import Prim

ROOT = Path(__file__).resolve().parent.parent
REAL, INT, BOOL = Scalar("REAL"), Scalar("INTEGER"), Scalar("BOOLEAN")
N = 2  # the length of the open arrays
SITES = {"div_by_zero": 11, "domain": 12, "overflow": 13, "range": 14}

pytestmark = pytest.mark.usefixtures("c_toolchain")


def _spec(symbol: str) -> tuple[dict[str, list[Scalar]], dict[str, list[Scalar]], dict[str, Any]]:
    """inputs (bidirectional outputs included), outputs, attributes of each primitive"""
    r = [REAL] * N
    prof = [REAL] * 4
    if symbol == "std.PI":
        return (
            {"desired": [REAL], "actual": [REAL], "integ": [REAL], "u_min": [REAL]},
            {"u": [REAL], "integ": [REAL]},
            {"Kp": (80000.0, REAL), "Ki": (224000.0, REAL), "T": (0.02, REAL)},
        )
    if symbol in ("std.Plan", "std.PlanBy"):
        second = "goal" if symbol == "std.Plan" else "delta"
        return (
            {"start": r, second: r},
            {"origin": r, "target": r, "profile": prof, "k": [INT]},
            {"v_max": (0.1, REAL), "a_max": (0.5, REAL)},
        )
    if symbol == "std.SetPoint":
        return (
            {"origin": r, "target": r, "profile": prof, "k": [INT]},
            {"pos": r, "k": [INT]},
            {"T": (0.02, REAL), "settle": (0.1, REAL)},
        )
    assert symbol == "std.Centre"
    return (
        {"left": [BOOL], "right": [BOOL], "wrist": [REAL]},
        {"wrist": [REAL]},
        {"step": (0.0002, REAL)},
    )


def _prim(symbol: str) -> Prim:
    ins, outs, attrs = _spec(symbol)
    inputs = {p: [f"i_{p}_{j}" for j in range(len(s))] for p, s in ins.items()}
    outputs = {p: [f"o_{p}_{j}" for j in range(len(s))] for p, s in outs.items()}
    scalars = {**ins, **outs}
    events = ["done", "finished"] if symbol == "std.SetPoint" else ["done"]
    return Prim(symbol, "T", N, attrs, inputs, outputs, scalars, "q", events, 10, dict(SITES))  # type: ignore[arg-type]


def _inputs(symbol: str, rng: random.Random) -> list[dict[str, list[Any]]]:
    ins, _o, _a = _spec(symbol)
    cases: list[dict[str, list[Any]]] = []
    for i in range(400):
        case: dict[str, list[Any]] = {}
        for port, sc in ins.items():
            vals: list[Any] = []
            for s in sc:
                if s.kind == "BOOLEAN":
                    vals.append(rng.random() < 0.5)
                elif s.kind == "INTEGER":
                    vals.append(rng.choice([0, 1, 7, 24, 51, 2**31 - 1, rng.randrange(0, 400)]))
                else:
                    vals.append(rng.choice([0.0, rng.uniform(-0.5, 0.5), rng.uniform(-1e-3, 1e-3)]))
            case[port] = vals
        if symbol == "std.SetPoint":  # a consistent profile, some of the time
            length = abs(case["profile"][0])
            vp = min(0.1, math.sqrt(length * 0.5)) if length else 0.0
            ta = vp / 0.5
            tt = (length / 0.1 + ta) if length >= 0.1 * ta else 2.0 * ta
            if i % 3:
                case["profile"] = [length, vp, ta, tt]
        if i % 17 == 0 and "start" in case:
            case[next(p for p in case if p != "start")] = (
                list(case["start"]) if symbol == "std.Plan" else [0.0] * N
            )
        cases.append(case)
    return cases


def _python_module(symbols: list[str], tmp: Path) -> Any:
    lines = [
        "from dualflow_rt.ops import DFError, _i32, _sqrt  # noqa: F401",
        "",
    ]
    for n, symbol in enumerate(symbols):
        p = _prim(symbol)
        ins = {port: list(names) for port, names in p.inputs.items()}
        body = py_prims.BODIES[symbol](p, ins, lambda x, n=n: f"_t{n}_{x}")
        args = [name for names in p.inputs.values() for name in names]
        outs = [name for names in p.outputs.values() for name in names]
        lines.append(f"def f{n}({', '.join(args)}):")
        lines.append("    try:")
        lines += ["        " + line for line in body]
        lines.append("    except DFError as x:")
        lines.append("        return ('E', x.site)")
        lines.append(f"    return ({', '.join(outs)}, q)")
        lines.append("")
    path = tmp / "pybodies.py"
    path.write_text("\n".join(lines))
    sys.path.insert(0, str(ROOT / "codegen" / "backends" / "python" / "runtime"))
    try:
        spec = importlib.util.spec_from_file_location("pybodies", path)
        assert spec and spec.loader
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.pop(0)
    return mod


def _c_program(symbols: list[str], tmp: Path) -> Path:
    tys = {"REAL": "d", "INTEGER": "i", "BOOLEAN": "b"}
    lines = ["#include <math.h>", "#include <stdio.h>", '#include "dualflow_rt.h"', ""]
    for n, symbol in enumerate(symbols):
        p = _prim(symbol)
        fn = _Fn(f"f{n}", 0, 0, {}, {})
        fn.attempts.append(["*err", "FAIL", False])
        ins = {
            port: [(name, tys[p.scalars[port][j].kind]) for j, name in enumerate(names)]
            for port, names in p.inputs.items()
        }
        outs = {port: list(names) for port, names in p.outputs.items()}
        ctx = _prims.PrimCtx(
            p,
            ins,
            outs,
            "q",
            fn,
            lambda site, o, i: o.append(f"{i}{{ *err = {site}; goto FAIL; }}"),
        )
        body: list[str] = []
        _prims.BODIES[symbol](ctx, body, "    ")
        params = ", ".join(f"{CTYPE[t]} {name}" for names in ins.values() for name, t in names)
        lines.append(f"static int f{n}({params}, FILE *out, long *err)")
        lines.append("{")
        for port, names in outs.items():
            for j, name in enumerate(names):
                lines.append(f"    {CTYPE[tys[p.scalars[port][j].kind]]} {name} = 0;")
        lines.append("    int64_t q = 0;")
        for name, t in fn.temps:
            lines.append(f"    {CTYPE[t]} {name} = 0;")
        lines += body
        for port, names in outs.items():
            for j, name in enumerate(names):
                kind = p.scalars[port][j].kind
                fmt = '"%a "' if kind == "REAL" else '"%d "'
                cast = name if kind == "REAL" else f"(int){name}"
                lines.append(f"    fprintf(out, {fmt}, {cast});")
        lines.append('    fprintf(out, "%d\\n", (int)q);')
        lines.append("    (void)err;")
        lines.append("    if (out == NULL) goto FAIL;")
        lines.append("    return 0;")
        lines.append("FAIL:")
        lines.append('    fprintf(out, "E%ld\\n", *err);')
        lines.append("    return 1;")
        lines.append("}")
        lines.append("")
    lines.append("int main(void)")
    lines.append("{")
    lines.append("    int which;")
    lines.append("    long err = -1;")
    lines.append('    while (scanf("%d", &which) == 1) {')
    for n, symbol in enumerate(symbols):
        p = _prim(symbol)
        decls, reads, args = [], [], []
        for port, names in p.inputs.items():
            for j, name in enumerate(names):
                kind = p.scalars[port][j].kind
                if kind == "REAL":
                    decls.append(f"double {name};")
                    reads.append(f'scanf("%lf", &{name})')
                    args.append(name)
                else:
                    decls.append(f"int {name};")
                    reads.append(f'scanf("%d", &{name})')
                    args.append(f"({'bool' if kind == 'BOOLEAN' else 'int32_t'}){name}")
        lines.append(f"        if (which == {n}) {{")
        lines += [f"            {d}" for d in decls]
        lines.append(f"            if ({' != 1 || '.join(reads)} != 1) return 1;")
        lines.append(f"            (void)f{n}({', '.join(args)}, stdout, &err);")
        lines.append("        }")
    lines.append("    }")
    lines.append("    return 0;")
    lines.append("}")
    src = tmp / "cbodies.c"
    src.write_text("\n".join(lines) + "\n")
    b = _build.compile_c(
        [src, _build.RUNTIME_DIR / "dualflow_rt.c"],
        tmp,
        stem="cbodies",
        include=[_build.RUNTIME_DIR],
    )
    return b.path


def test_c_bodies_equal_python_bodies(tmp_path: Path) -> None:
    symbols = sorted(set(py_prims.BODIES) & set(_prims.BODIES))
    assert set(symbols) == {"std.PI", "std.Plan", "std.PlanBy", "std.SetPoint", "std.Centre"}
    assert set(_prims.BODIES) >= set(py_prims.BODIES)  # a C body for every Python body
    mod = _python_module(symbols, tmp_path)
    exe = _c_program(symbols, tmp_path)
    rng = random.Random(4)
    feed: list[str] = []
    want: list[str] = []
    for n, symbol in enumerate(symbols):
        for case in _inputs(symbol, rng):
            flat = [v for vals in case.values() for v in vals]
            feed.append(
                f"{n} "
                + " ".join(repr(float(v)) if isinstance(v, float) else str(int(v)) for v in flat)
            )
            got = getattr(mod, f"f{n}")(*flat)
            if got[0] == "E":
                want.append(f"E{got[1]}")
            else:
                want.append(" ".join(v.hex() if isinstance(v, float) else str(int(v)) for v in got))
    proc = subprocess.run(
        [str(exe)], input="\n".join(feed) + "\n", capture_output=True, text=True, check=True
    )
    rows = proc.stdout.splitlines()
    assert len(rows) == len(want)
    for line, w, g in zip(feed, want, rows, strict=True):
        gv = " ".join(float.fromhex(x).hex() if ("p" in x) else x for x in g.split())
        assert gv == w, f"inputs {line}: C {gv}, Python {w}"
    errors = sum(w.startswith("E") for w in want)
    assert 0 < errors < len(want) // 4  # the error paths were exercised, not only them
