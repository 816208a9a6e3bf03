"""Task mapping (docs/targets.md): the task tables of sequential, single, multi[:N] and mapping
files, and the schedulability estimate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from codegenlib import PICK

import blocks
from codegen import CodegenError
from codegen.doc2res import doc2res
from codegen.ir.map import load_table, print_map, task_table
from codegen.ir.seq import SeqProgram
from codegen.res2thr import res2thr
from codegen.sch2seq import sch2seq
from codegen.seq2map import seq2map


@pytest.fixture(scope="module")
def seq() -> SeqProgram:
    from codegen.thr2sch import thr2sch

    return sch2seq(thr2sch(res2thr(doc2res(blocks.load(PICK)))))


def threads_of(m, name):  # type: ignore[no-untyped-def]
    t = next(t for t in m.tasks if t.name == name)
    return {m.seq.threads[i].path for i in t.threads}


def test_sequential_is_one_task_every_tick(seq: SeqProgram) -> None:
    m = seq2map(seq, "sequential")
    assert [(t.name, t.period, t.processor) for t in m.tasks] == [("all", 1, 0)]
    assert len(m.tasks[0].threads) == len(seq.threads)


def test_single_is_one_task_per_rate_rate_monotonic(seq: SeqProgram) -> None:
    m = seq2map(seq, "single")
    assert {(t.name, t.period) for t in m.tasks} == {("base", 1), ("every_20", 20)}
    base = next(t for t in m.tasks if t.period == 1)
    slow = next(t for t in m.tasks if t.period == 20)
    assert base.priority > slow.priority
    assert {
        "PickAndPlace/fingers/loop",
        "PickAndPlace/xAxis/loop",
        "PickAndPlace/yAxis/loop",
    } <= threads_of(m, "every_20")
    assert {t.processor for t in m.tasks} == {0}


def test_multi_puts_each_servo_loop_on_its_own_processor(seq: SeqProgram) -> None:
    m = seq2map(seq, "multi")
    assert m.processors == 4
    loops = {t.processor: threads_of(m, t.name) for t in m.tasks if t.processor > 0}
    assert loops == {
        1: {"PickAndPlace/fingers/loop"},
        2: {"PickAndPlace/xAxis/loop"},
        3: {"PickAndPlace/yAxis/loop"},
    }
    m2 = seq2map(seq, "multi:2")
    assert m2.processors == 2 and {t.processor for t in m2.tasks} == {0, 1}


def test_a_mapping_file_assigns_threads_by_path(seq: SeqProgram, tmp_path: Path) -> None:
    f = tmp_path / "two.json"
    f.write_text(
        json.dumps(
            {
                "processors": 2,
                "tasks": [
                    {
                        "name": "servos",
                        "processor": 1,
                        "priority": 5,
                        "threads": ["PickAndPlace/*/loop"],
                    },
                    {"name": "x", "processor": 0, "threads": ["PickAndPlace/xAxis"]},
                ],
            }
        )
    )
    m = seq2map(seq, str(f))
    assert m.kind == "explicit" and m.name == "two"
    assert threads_of(m, "servos") == {
        "PickAndPlace/fingers/loop",
        "PickAndPlace/xAxis/loop",
        "PickAndPlace/yAxis/loop",
    }
    servos = next(t for t in m.tasks if t.name == "servos")
    assert (servos.period, servos.processor, servos.priority) == (20, 1, 5)
    assert threads_of(m, "x") == {"PickAndPlace/xAxis"}
    # what no task names goes to a default task on processor 0
    assert "PickAndPlace" in threads_of(m, "default")
    rows = task_table(m)
    assert {r["task"] for r in rows} == {"servos", "x", "default"}
    assert rows[0]["period_s"] == pytest.approx(0.02)


def test_mapping_errors(seq: SeqProgram, tmp_path: Path) -> None:
    with pytest.raises(CodegenError, match="unknown mapping"):
        seq2map(seq, "fastest")
    f = tmp_path / "bad.json"
    f.write_text(
        json.dumps({"processors": 1, "tasks": [{"name": "a", "processor": 3, "threads": ["*"]}]})
    )
    with pytest.raises(CodegenError, match="processor 3"):
        seq2map(seq, str(f))
    f.write_text(
        json.dumps({"tasks": [{"name": "a", "period": 0.02, "threads": ["PickAndPlace"]}]})
    )
    with pytest.raises(CodegenError, match="cannot run every"):
        seq2map(seq, str(f))


def test_schedulability_report(seq: SeqProgram) -> None:
    m = seq2map(seq, "single")
    loads = load_table(m)
    assert [ld["processor"] for ld in loads] == [0]
    assert loads[0]["schedulable"] and 0 < loads[0]["utilisation"] < 1
    assert loads[0]["times"] == "estimated"
    measured = seq2map(seq, "single", measured={"base": 2000.0, "every_20": 30000.0})
    ld = load_table(measured)[0]
    assert ld["times"] == "measured"
    # the most work released in one tick: both tasks at t = 0, 20 ms, ...
    assert ld["work_per_tick_s"] == pytest.approx(32e-6)
    assert ld["utilisation"] == pytest.approx((2000 + 30000 / 20) / 1e6)
    assert "utilisation" in print_map(measured)


def test_times_measured_in_a_run_feed_the_estimate(tmp_path: Path) -> None:
    from codegenlib import cli, run_json, scenario_file

    sc = scenario_file("nominal", tmp_path)
    outcome = run_json(
        str(PICK), "--mapping", "single", "--scenario", str(sc), "--measure", "--ticks", "2000"
    )
    measured = outcome["measured"]
    assert set(measured) == {"base", "every_20"}
    assert 90 <= measured["every_20"]["releases"] <= 100 and measured["every_20"]["max_ns"] > 0
    out = tmp_path / "outcome.json"
    out.write_text(json.dumps(outcome))
    res = cli(
        "gen",
        str(PICK),
        "--mapping",
        "single",
        "--out",
        str(tmp_path / "g"),
        "--measured",
        str(out),
        "--json",
    )
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout.strip().splitlines()[-1])
    assert report["processors"][0]["times"] == "measured"
    assert {t["task"]: t["measured_ns"] for t in report["tasks"]}["base"] == measured["base"][
        "max_ns"
    ]
