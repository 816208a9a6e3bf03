"""Imported C functions (docs/language.md §13): the mapping rule on prototypes covering
every rule, every refusal of docs/diagnostics/cimport.md by its own example, the source
checks with the real compiler, `dualflow import-c`, and a fault inside a C function as an
error of its action in both back ends."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

import blocks
from blocks import cimport
from blocks.build import Editing
from codegen import run
from codegen.cfun_check import check_source
from server.cli import main as cli_main

ROOT = Path(__file__).resolve().parent.parent
NOMINAL = ROOT / "examples" / "scenarios" / "nominal.json"

RULES_H = """\
#ifndef RULES_H
#define RULES_H
#include <stdint.h>
#include <stdbool.h>
#ifdef __cplusplus
extern "C" {
#endif
typedef enum { Idle, Run, Fault } Mode;
typedef struct { double x; double v; int32_t k; double c[2]; Mode m; } State;

/* Scale n values. */
void scale(const double *u, int32_t n, double g, bool on, double *y /* length: n */);
/* One step of a stateful filter.
   status: 1 = saturated, 2 = diverged */
int step(double u, Mode m, /* inout */ State *s, double *y);
/* return: gain */
double gain(const State *s, const double w[3], /* length: 2 */ const double *p);
int32_t count(int x);
void fixed(double out[2], /* inout */ int32_t acc[2]);
#ifdef __cplusplus
}
#endif
#endif
"""


def _ports(
    decl: blocks.model.FunctionDecl,
) -> tuple[list[tuple[str, str]], list[tuple[str, str, bool]]]:
    return (
        [(p.name, p.type) for p in decl.inputs],
        [(p.name, p.type, p.bidirectional) for p in decl.outputs],
    )


def test_every_rule_of_the_mapping(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    r = cimport.import_library("rules.h", RULES_H, "rules.c", "", library="rules")
    assert r.diagnostics == []
    assert r.document is not None
    fns = {f.name: f for f in r.document.functions}
    assert list(fns) == ["scale", "step", "gain", "count", "fixed"]
    # scalars by value are inputs; `const T *` with its length parameter an open array
    # (the length is no port); `T *` with a length an open-array output
    assert _ports(fns["scale"]) == (
        [("u", "ARRAY OF REAL"), ("g", "REAL"), ("on", "BOOLEAN")],
        [("y", "ARRAY OF REAL", False)],
    )
    # an enum of the header is an enumeration; `/* inout */ T *` a bidirectional output;
    # a struct a RECORD; an int status selects the events
    assert _ports(fns["step"]) == (
        [("u", "REAL"), ("m", "Mode")],
        [("s", "State", True), ("y", "REAL", False)],
    )
    assert fns["step"].events == ["done", "saturated", "diverged"]
    assert fns["step"].doc == "One step of a stateful filter."
    # `const S *` of a struct is a record input; a fixed array parameter and a length
    # annotation give fixed arrays; the return value is an output (named by annotation)
    assert _ports(fns["gain"]) == (
        [("s", "State"), ("w", "ARRAY 3 OF REAL"), ("p", "ARRAY 2 OF REAL")],
        [("gain", "REAL", False)],
    )
    assert _ports(fns["count"]) == ([("x", "INTEGER")], [("result", "INTEGER", False)])
    assert fns["count"].events == ["done"]
    assert _ports(fns["fixed"]) == (
        [],
        [("out", "ARRAY 2 OF REAL", False), ("acc", "ARRAY 2 OF INTEGER", True)],
    )
    types = {t.name: t for t in r.document.types}
    assert types["Mode"].values == ["Idle", "Run", "Fault"]  # type: ignore[union-attr]
    assert [(f.name, f.type) for f in types["State"].fields] == [  # type: ignore[union-attr]
        ("x", "REAL"),
        ("v", "REAL"),
        ("k", "INTEGER"),
        ("c", "ARRAY 2 OF REAL"),
        ("m", "Mode"),
    ]
    symbols = {fn.implementation.symbol for fn in fns.values()}  # type: ignore[union-attr]
    assert symbols == {f"c:{r.digest}:{n}" for n in fns}
    # the library passes the checker, its source found by hash (I001 otherwise)
    assert {d.code for d in blocks.check(r.document)} == {"I001"}
    cimport.write_bundle(tmp_path, "rules.h", RULES_H, "rules.c", "")
    monkeypatch.setenv("DUALFLOW_C_SOURCES", str(tmp_path))
    assert [d.format() for d in blocks.check(r.document)] == []


def test_update_replaces_a_function_and_keeps_the_others() -> None:
    first = cimport.import_library("rules.h", RULES_H, "rules.c", "", library="rules")
    assert first.document is not None
    changed = RULES_H.replace("int32_t count(int x);", "int32_t count(int x, int y);")
    again = cimport.import_library(
        "rules.h", changed, "rules.c", "", library=first.document, function="count"
    )
    assert again.document is not None
    fns = {f.name: f for f in again.document.functions}
    assert [p.name for p in fns["count"].inputs] == ["x", "y"]
    assert fns["step"] == next(f for f in first.document.functions if f.name == "step")
    assert again.digest != first.digest


def _examples() -> Iterator[tuple[str, list[str]]]:
    text = (ROOT / "docs" / "diagnostics" / "cimport.md").read_text()
    for code, body in re.findall(r"^## (CI\d{3})\n(.*?)(?=^## |\Z)", text, re.M | re.S):
        yield code, re.findall(r"```c\n(.*?)```", body, re.S)


EXAMPLES = list(_examples())


def test_every_code_has_an_example() -> None:
    assert [c for c, _b in EXAMPLES] == list(cimport.CODES)


@pytest.mark.parametrize("code,blocks_", EXAMPLES, ids=[c for c, _b in EXAMPLES])
def test_each_refusal_by_its_documented_example(code: str, blocks_: list[str]) -> None:
    if code == "CI024":
        header = "void f(double x, double *y);\n" + " " * cimport.MAX_HEADER
        blocks_ = [header]
    header = blocks_[0]
    name = {"CI020": "count.h", "CI021": "noise.h", "CI022": "twice.h", "CI023": "one.h"}.get(
        code, "t.h"
    )
    function = "g" if code == "CI002" else None
    r = cimport.import_library(name, header, "t.c", "", library="lib", function=function)
    diags = r.diagnostics
    if len(blocks_) > 1:  # a source rule: the header maps, the source is refused
        assert diags == []
        fns = list(cimport.parse_header(header).functions)
        diags = check_source(name, header, "t.c", blocks_[1], fns)
    assert [d.code for d in diags] == [code], [d.format(name) for d in diags]
    assert r.document is None or len(blocks_) > 1


@pytest.mark.parametrize(
    "header,param",
    [
        ("double sum(int32_t n, ...);", "..."),
        ("void apply(double (*g)(double), double x, double *y);", "g"),
        ("typedef union { double d; int32_t i; } U;\nvoid f(U u, double *y);", "u"),
        ("double mean(const double *u);", "u"),
        ("void f(double x, void *p);", "p"),
        ("void f(double **p);", "p"),
        ("void f(float x, double *y);", "x"),
    ],
)
def test_a_refusal_names_the_parameter(header: str, param: str) -> None:
    r = cimport.import_library("t.h", header, "t.c", "", library="lib")
    assert [d.parameter for d in r.diagnostics] == [param]
    assert f"({param})" in r.diagnostics[0].format("t.h")


def test_a_clean_source_passes_the_source_checks() -> None:
    h = "double half(double x);\n"
    src = (
        '#include <math.h>\n#include "t.h"\nstatic const double K = 0.5;\n'
        "static double sq(double x) { return x * x; }\n"
        "double half(double x) { return K * sqrt(sq(x)); }\n"
    )
    assert check_source("t.h", h, "t.c", src, ["half"]) == []


FAULT_H = """\
#include <stdint.h>
/* Clip u to [-lim, lim].
   status: 1 = saturated */
int clip(double u, double lim, double *y);
/* The square root (NaN below 0). */
double root(double u);
"""
FAULT_C = """\
#include <math.h>
#include "fault.h"
int clip(double u, double lim, double *y)
{
    if (u > 100.0) return 7; /* a code the header does not list: an error */
    if (u > lim) { *y = lim; return 1; }
    if (u < -lim) { *y = -lim; return 1; }
    *y = u;
    return 0;
}
double root(double u) { return sqrt(u); }
"""


@pytest.fixture(scope="module")
def fault_lib(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    d = tmp_path_factory.mktemp("libs")
    code = cli_main(
        ["import-c", *_write(d, "fault", FAULT_H, FAULT_C), "--library", str(d / "faults.json")]
    )
    assert code == 0
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DUALFLOW_LIBRARIES", str(d))
        yield d


def _write(d: Path, stem: str, header: str, source: str) -> list[str]:
    (d / f"{stem}.h").write_text(header)
    (d / f"{stem}.c").write_text(source)
    return [str(d / f"{stem}.h"), str(d / f"{stem}.c")]


def _program(function: str, inputs: dict[str, float], events: dict[str, str]) -> blocks.Document:
    """start → [F] with each event to a terminal (events: event → terminal event)."""
    b = Editing("Faulty")
    df, cf = b.df, b.cf
    b.gesture({"op": "add_import", "library": "faults", "version": "1.0"})
    inst, action = b.gesture(
        {"op": "add_instance", "view": df, "function": f"faults.{function}", "name": "F"}
    )
    for port, value in inputs.items():
        (k,) = b.gesture({"op": "add_constant", "view": df, "type": "REAL", "value": value})
        b.gesture(
            {
                "op": "connect",
                "view": df,
                "source": {"node": k, "path": []},
                "sinks": [{"node": inst, "path": [port]}],
            }
        )
    b.gesture(
        {
            "op": "connect_flow",
            "view": cf,
            "source": {"node": b.start, "port": "out"},
            "target": action,
        }
    )
    for ev, terminal in events.items():
        (t,) = b.gesture(
            {"op": "add_flow_node", "view": cf, "node": {"kind": "terminal", "event": terminal}}
        )
        b.gesture(
            {"op": "connect_flow", "view": cf, "source": {"node": action, "port": ev}, "target": t}
        )
    return b.doc


def test_cli_import_writes_the_library_and_the_source_by_hash(fault_lib: Path) -> None:
    doc = blocks.load(fault_lib / "faults.json")
    (digest,) = {fn.implementation.symbol.split(":")[1] for fn in doc.functions}  # type: ignore[union-attr]
    assert sorted(p.name for p in (fault_lib / "csrc" / digest).iterdir()) == ["fault.c", "fault.h"]
    assert cimport.find_bundle(digest, [fault_lib / "csrc"]) is not None


def test_cli_import_refuses_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    files = _write(
        tmp_path,
        "bad",
        "double mean(const double *u);\n",
        "double mean(const double *u) { return u[0]; }\n",
    )
    code = cli_main(["import-c", *files, "--library", str(tmp_path / "bad.json")])
    out = capsys.readouterr().out
    assert code == 1
    assert out.startswith("CI013 error bad.h:mean(u): a `const T *` needs a length")
    assert not (tmp_path / "bad.json").exists() and not (tmp_path / "csrc").exists()


@pytest.mark.parametrize("language", ["python", "c"])
@pytest.mark.parametrize(
    "function,inputs,events,expect",
    [
        # status 1 selects the event `saturated` (done would end with an error)
        ("clip", {"u": 5.0, "lim": 1.0}, {"done": "error", "saturated": "done"}, ("done", None)),
        # a code the header does not list: an error of the action, naming the instance
        (
            "clip",
            {"u": 500.0, "lim": 1.0},
            {"done": "done", "saturated": "done"},
            ("error", "primitive"),
        ),
        # a NaN output: the action's `domain` error
        ("root", {"u": -1.0}, {"done": "done"}, ("error", "domain")),
    ],
    ids=["saturated", "status-error", "nan"],
)
def test_a_status_selects_the_event_and_a_fault_is_the_actions_error(
    fault_lib: Path,
    language: str,
    function: str,
    inputs: dict[str, float],
    events: dict[str, str],
    expect: tuple[str, str | None],
) -> None:
    doc = _program(function, inputs, events)
    assert [d.format() for d in blocks.check(doc)] == []
    outcome = run(doc, NOMINAL, language=language, ticks=50).outcome
    assert (outcome["event"], (outcome["error"] or {}).get("code")) == expect, json.dumps(outcome)
    if expect[0] == "error":
        assert outcome["error"]["element"] == "Faulty/F"
