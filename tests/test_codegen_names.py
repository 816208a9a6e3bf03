"""User names never collide with the generated code's own (docs/codegen.md §6,
"identifiers"): a program whose every name is drawn from the naming rule
(docs/diagnostics/decls.md N011) — biased toward the tick `k`, keywords and builtins of C
and Python, and the names of the back ends' runtime helpers and generated identifiers —
builds and runs in both back ends, with the very same trace."""

from __future__ import annotations

import json
import os
import re
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import blocks
from blocks.build import Drawing, program
from blocks.model import EnumTypeDecl, RecordField, RecordTypeDecl
from codegen import run

pytestmark = [
    pytest.mark.usefixtures("c_toolchain"),
    pytest.mark.slow,  # each example builds the C program with gcc (docs/testing.md)
]

# The naming rule (docs/diagnostics/decls.md N011): a letter or `_`, then letters, digits
# or `_`, at most 64 characters, and not a keyword of the language.
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
KEYWORDS = {"AND", "ARRAY", "DIV", "FALSE", "MOD", "NOT", "OF", "OR", "TRUE"}
TYPES = {"REAL", "INTEGER", "BOOLEAN", "CHAR", "STRING"}  # a record type must not redeclare one

# Names the generated code or its languages have a use for.
_HOSTILE = """
    k K _ __ main
    int char double float void bool _Bool true false NULL return if else for while do
    switch case default goto break continue static const struct union enum typedef sizeof
    extern register volatile auto signed unsigned long short inline restrict
    int32_t int64_t uint8_t INT64_C INT32_MIN INFINITY NAN errno printf
    None True False lambda def class pass yield import from global nonlocal not and or is in
    try except finally raise with as assert del async await match print len range min max
    abs str list dict object type id self
    S Q P R0 L0 E0 TB0 TABLES SLOTS INIT NAME TICK NEVER ROOT NOW DFError math core
    _idiv _imod _rdiv _ck _i32 _range _sqrt _ln _exp _sin _limit _trunc _x _p1 _p1_e
    r e q q0 ev c mode pc st st0 u0 rp wa rec step recording barrier build simulate
    react_S0 react_T0 start_T0 arm_S0 abort_S0 task0 f_react_S0 v_r v_ev a_mode a_k t0 t1
    H1 A1 D1 df_prog df_log df_event df_request df_unchecked df_tables DF_PROGRAM hal tick_fn
"""
HOSTILE = _HOSTILE.split()

_free = st.from_regex(NAME, fullmatch=True)
names = st.one_of(st.sampled_from(HOSTILE), _free).filter(lambda n: n not in KEYWORDS)

# The roles of the names in the program, all different from each other.
_ROLES = """program record f1 f2 counter rv attr inc inc_in inc_out pack pack_n pack_k
    pack_real pack_int device mover enum e1 e2 ev"""
ROLES = _ROLES.split()


def names_program(n: dict[str, str]) -> blocks.Document:
    """Every 10 ms `inc` counts `counter` up, `pack` turns it into the record `rv`
    (with a constant and the attribute `attr`); meanwhile `mover` moves the fingers'
    servo `device`; once it has, the program ends when the counter has reached 30. The
    variable `ev` of the enumeration `enum` (`e1`, `e2`) holds `e2`."""
    p = Drawing()
    p.attr(n["attr"], "INTEGER", "2")
    counter = p.var(n["counter"], "INTEGER")
    rv = p.var(n["rv"], n["record"])
    p.var(n["ev"], n["enum"], n["e2"])  # held: a slot with its initial value
    three = p.const("INTEGER", 3)
    inc = p.expr(
        n["inc"],
        [(n["inc_in"], "INTEGER")],
        [(n["inc_out"], "INTEGER", f"{n['inc_in']} + 1")],
    )
    pack = p.expr(
        n["pack"],
        [(n["pack_n"], "INTEGER"), (n["pack_k"], "INTEGER")],
        [
            (n["pack_real"], "REAL", f"FLOAT({n['pack_n']}) / 2.0"),
            (n["pack_int"], "INTEGER", f"{n['pack_k']} * {n['attr']}"),
        ],
    )
    p.conn((counter,), (inc, n["inc_in"]))
    p.conn((inc, n["inc_out"]), (counter,), (pack, n["pack_n"]))
    p.conn((three,), (pack, n["pack_k"]))
    p.conn((pack, n["pack_real"]), (rv, n["f1"]))
    p.conn((pack, n["pack_int"]), (rv, n["f2"]))
    device = p.device(n["device"], "std.Servo", channel="2")
    mover = p.inst(n["mover"], "std.Move")
    p.conn((p.const("ARRAY 1 OF REAL", [0.06]),), (mover, "goal"))
    p.conn((mover, "pos", 0), (device, "pos"))
    w, (reached,) = p.wait(f"{n['counter']} >= 30")
    move = p.action(mover)
    p.flow(p.start(), "out", move)
    p.flow(move, "done", w)
    p.flow(w, reached, p.terminal("done"))
    p.flow(p.timer("0.01"), "event", p.action(inc, pack))
    doc = program(n["program"], p)
    fields = [RecordField(name=n["f1"], type="REAL"), RecordField(name=n["f2"], type="INTEGER")]
    doc.types.append(RecordTypeDecl(id="ty1", name=n["record"], fields=fields))
    doc.types.append(EnumTypeDecl(id="ty2", name=n["enum"], values=[n["e1"], n["e2"]]))
    return doc


def _run_both(doc: blocks.Document, tmp: Path) -> dict[str, dict[str, np.ndarray]]:
    scenario = tmp / "scenario.json"
    scenario.write_text(json.dumps({"name": "names", "object": None, "duration": 2.0}))
    traces = {}
    for language in ("python", "c"):
        trace = tmp / f"{language}.npz"
        outcome = run(doc, scenario, language=language, trace=trace).outcome
        assert (outcome["event"], outcome["error"]) == ("done", None), (language, outcome)
        with np.load(trace) as z:
            traces[language] = {k: z[k] for k in z.files if k != "meta"}
    return traces


def _example(**given: str) -> dict[str, str]:
    base = {role: f"{role}_name" for role in ROLES}
    return {**base, **given}


@settings(
    max_examples=int(os.environ.get("DUALFLOW_NAME_EXAMPLES", "6")),
    deadline=timedelta(seconds=240),  # a C build on a loaded machine; far more is a hang
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    print_blob=True,
)
@given(drawn=st.lists(names, min_size=len(ROLES), max_size=len(ROLES), unique=True))
@example(
    drawn=list(
        _example(
            program="k",
            inc="int",
            inc_in="k",
            inc_out="return",
            pack="lambda",
            pack_n="None",
            pack_k="S",
            counter="P",
            device="r",
            mover="pc",
            record="main",
            f1="_idiv",
            f2="v_r",
            attr="NOW",
            rv="DFError",
        ).values()
    )
).via("the issue's names: k, keywords, helpers")
@example(drawn=list(_example(inc="a_b", inc_in="c", pack="a", pack_real="b_c").values())).via(
    "two port leaves whose plain names would be one: a_b.c and a.b_c"
)
def test_any_valid_names_build_and_run_alike_in_both_back_ends(
    drawn: list[str], tmp_path_factory: pytest.TempPathFactory
) -> None:
    n = dict(zip(ROLES, drawn, strict=True))
    for t in ("record", "enum"):
        if n[t] in TYPES:
            n[t] = n[t].lower()  # still a name; `REAL` would redeclare a type
    doc = names_program(n)
    assert [d.format() for d in blocks.check(doc) if d.severity == "error"] == []
    traces = _run_both(doc, tmp_path_factory.mktemp("names"))
    py, c = traces["python"], traces["c"]
    assert sorted(py) == sorted(c)
    for channel in py:
        assert np.array_equal(py[channel], c[channel], equal_nan=True), channel
    # the program did what it says, under whatever names
    prog = n["program"]
    count = py[f"{prog}.{n['counter']}"]
    assert count[-1] >= 30 and np.all(np.diff(count) >= 0)
    assert py[f"{prog}.{n['rv']}.{n['f1']}"][-1] == count[-1] / 2.0
    assert py[f"{prog}.{n['rv']}.{n['f2']}"][-1] == 6
    assert np.all(py[f"{prog}.{n['ev']}"] == 1)  # the enumeration's second value
