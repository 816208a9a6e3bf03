"""The corpus of valid programs (tests/programs/, docs/testing.md), beside the bad-document
corpus of test_corpus.py: each `NAME.json` is a small program showing one feature of the
language, `NAME.expect.json` the scenario it runs on and its expected outcome. Every
program checks clean, generates in Python and in C, and runs in both on its scenario
(generated code in a child process, as `dualflow run` runs it) with the expected outcome,
judged from the outcome and the trace; the two languages' traces agree.

An expectation holds:

    doc       why the outcome is what it is (from the language's rules, not from a run)
    covers    the features the program shows
    scenario  the scenario (docs/machine.md §8), inline; its name is the program's file name
    event     the outcome's event: done or error
    error     for error: the code, and the element that raised it where it says one
    end_tick  the tick at which the program's flow ended, where the semantics fixes it
    final     channel → its value at the last tick of the trace: a number or boolean
              (exact), {"near": v, "within": tol} or {"between": [lo, hi]}
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import blocks
from codegen import backend, compile_program, run

PROGRAMS = Path(__file__).parent / "programs"
NAMES = sorted(p.name.removesuffix(".expect.json") for p in PROGRAMS.glob("*.expect.json"))
LANGUAGES = ("python", "c")
KEYS = {"doc", "covers", "scenario", "event", "error", "end_tick", "final"}


def program(name: str) -> blocks.Document:
    return blocks.load(PROGRAMS / f"{name}.json")


def expectation(name: str) -> dict[str, Any]:
    return json.loads((PROGRAMS / f"{name}.expect.json").read_text(encoding="utf-8"))


def test_every_program_has_its_expectation_and_every_expectation_its_program() -> None:
    documents = {p.stem for p in PROGRAMS.glob("*.json") if not p.name.endswith(".expect.json")}
    assert sorted(documents) == NAMES
    assert 8 <= len(NAMES) <= 15
    for name in NAMES:
        exp = expectation(name)
        assert set(exp) <= KEYS and {"doc", "covers", "scenario", "event"} <= set(exp), name
        assert exp["event"] in ("done", "error"), name
        assert ("error" in exp) == (exp["event"] == "error"), name


@pytest.mark.parametrize("name", NAMES)
def test_the_program_checks_clean_and_is_stored_canonically(name: str) -> None:
    doc = program(name)
    assert [d.format() for d in blocks.check(doc)] == []
    assert doc.kind == "program"
    assert (PROGRAMS / f"{name}.json").read_text(encoding="utf-8") == blocks.dumps(doc)


def _kinds(doc: blocks.Document) -> set[str]:
    """What a document uses: its node kinds (sources by trigger), type kinds, and the
    features that are not a kind of their own."""
    out = {f"type:{t.kind}" for t in doc.types}
    for part in blocks.parts(doc):
        for n in part.dataflow.nodes:
            out.add(f"dataflow:{n.kind}")
            if n.kind == "instance" and n.generic is not None:
                out.add("generic instance")
        for n in part.controlflow.nodes:
            out.add(f"controlflow:{n.kind}")
            if n.kind == "source":
                out.add(f"source:{n.trigger.kind}")
            if n.kind == "action" and n.external:
                out.add("external event")
            if n.kind == "action" and len(n.instances) > 1:
                out.add("data-triggered set")
        for c in part.dataflow.connections:
            if any(isinstance(p, int) for e in (c.source, *c.sinks) for p in e.path):
                out.add("array element connection")
        if part.kind == "function":
            out.add("composite function")
    return out


def test_the_corpus_uses_every_kind_of_node_and_type() -> None:
    used = set().union(*(_kinds(program(name)) for name in NAMES))
    wanted = {
        *(f"type:{k}" for k in ("enum", "subrange", "record", "array", "alias")),
        *(f"dataflow:{k}" for k in ("instance", "device", "variable", "constant", "port")),
        *(
            f"controlflow:{k}"
            for k in ("start", "action", "case", "wait", "parallel", "source", "terminal", "end")
        ),
        "source:timer",
        "source:interrupt",
        "generic instance",
        "external event",
        "data-triggered set",
        "array element connection",
        "composite function",
    }
    assert sorted(wanted - used) == []


@pytest.mark.parametrize("language", LANGUAGES)
@pytest.mark.parametrize("name", NAMES)
def test_the_program_generates(name: str, language: str) -> None:
    compiled = compile_program(program(name), language=language)
    assert backend(language).main in compiled.files


# ---------------------------------------------------------------------------- runs

Run = tuple[dict[str, Any], dict[str, np.ndarray]]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory, c_toolchain: None) -> dict[tuple[str, str], Run]:
    """Every program in both languages, run once (two at a time: the C builds are cached
    under var/cache/c, tests/conftest.py)."""
    tmp = tmp_path_factory.mktemp("programs")

    def one(job: tuple[str, str]) -> Run:
        name, language = job
        scenario = tmp / f"{name}.scenario.json"
        trace = tmp / f"{name}.{language}.npz"
        outcome = run(program(name), scenario, language=language, trace=trace).outcome
        with np.load(trace) as z:
            return outcome, {k: z[k] for k in z.files if k != "meta"}

    jobs = [(name, language) for name in NAMES for language in LANGUAGES]
    for name in NAMES:  # written before the threads start
        (tmp / f"{name}.scenario.json").write_text(
            json.dumps({"name": name, **expectation(name)["scenario"]})
        )
    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(jobs, pool.map(one, jobs), strict=True))


def _holds(value: Any, expected: Any) -> bool:
    if isinstance(expected, dict) and "near" in expected:
        return abs(float(value) - expected["near"]) <= expected["within"]
    if isinstance(expected, dict) and "between" in expected:
        lo, hi = expected["between"]
        return lo <= float(value) <= hi
    if isinstance(expected, bool):
        return bool(value) is expected
    return value == expected


@pytest.mark.slow  # every program run in both languages (docs/testing.md)
@pytest.mark.parametrize("language", LANGUAGES)
@pytest.mark.parametrize("name", NAMES)
def test_the_program_runs_to_its_expected_outcome(
    runs: dict[tuple[str, str], Run], name: str, language: str
) -> None:
    exp = expectation(name)
    outcome, trace = runs[(name, language)]
    assert outcome["event"] == exp["event"], outcome["error"]
    if exp["event"] == "done":
        assert outcome["error"] is None and outcome["errors"] == []
    else:
        err, want = outcome["error"], exp["error"]
        assert err["code"] == want["code"], err
        if "element" in want:
            assert err["element"] == want["element"], err
        if want["code"] == "terminal":  # a terminal error of the program itself
            part, node = err["element"].split(":")
            doc = program(name)
            assert part == doc.name and doc.body is not None
            terminal = next(n for n in doc.body.controlflow.nodes if n.id == node)
            assert (terminal.kind, terminal.event) == ("terminal", "error")
    if "end_tick" in exp:
        assert outcome["end_tick"] == exp["end_tick"]
    n = len(trace["t"])
    assert n == outcome["ticks"] and n > outcome["end_tick"]
    for channel, expected in exp.get("final", {}).items():
        assert channel in trace, f"no channel {channel!r} in the trace"
        value = trace[channel][-1].item()
        assert _holds(value, expected), f"{channel} ends at {value!r}, expected {expected}"


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_the_c_trace_equals_the_python_trace(runs: dict[tuple[str, str], Run], name: str) -> None:
    (po, pt), (co, ct) = runs[(name, "python")], runs[(name, "c")]
    assert (co["event"], co["ticks"], co["error"]) == (po["event"], po["ticks"], po["error"])
    assert sorted(ct) == sorted(pt)
    for channel in sorted(pt):
        p, c = pt[channel], ct[channel]
        assert p.shape == c.shape, channel
        if p.dtype.kind == "f" or c.dtype.kind == "f":
            same = np.isclose(p, c, rtol=1e-9, atol=0.0, equal_nan=True)
        else:
            same = p == c
        if not same.all():
            k = int(np.argmin(same))
            pytest.fail(f"{channel} at tick {k}: python {p[k]!r}, c {c[k]!r}")
    assert math.isfinite(po["sim_s"]) and math.isfinite(co["sim_s"])
