"""`dualflow check` as a user runs it: the installed console script, a real file."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PICK = ROOT / "examples" / "pick_and_place.json"


def dualflow(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("dualflow", path=str(Path(sys.executable).parent))
    cmd = [exe] if exe else [sys.executable, "-m", "server.cli"]
    return subprocess.run(
        [*cmd, *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
        env=None if env is None else {**os.environ, **env},
    )


def test_check_pick_and_place_prints_a_summary_and_exits_0() -> None:
    res = dualflow("check", str(PICK))
    assert (res.returncode, res.stdout, res.stderr) == (
        0,
        "PickAndPlace: 0 errors, 0 warnings\n",
        "",
    )


def test_check_quiet_prints_nothing_on_a_clean_program() -> None:
    res = dualflow("check", "--quiet", str(PICK))
    assert (res.returncode, res.stdout, res.stderr) == (0, "", "")


def test_check_broken_document_prints_code_first_and_exits_1(tmp_path: Path) -> None:
    data = json.loads(PICK.read_text())
    # Remove the connection feeding MoveP1's goal: its discrete input is left unconnected.
    body = data["body"]["dataflow"]
    moves = {n["name"]: n["id"] for n in body["nodes"] if n.get("kind") == "instance"}
    body["connections"] = [
        c for c in body["connections"]
        if not any(s["node"] == moves["MoveP1"] and s["path"] == ["goal"] for s in c["sinks"])
    ]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    res = dualflow("check", str(bad))
    assert res.returncode == 1
    *lines, summary = res.stdout.splitlines()
    assert lines and all(line.split()[0][0].isalpha() for line in lines)
    assert any(moves["MoveP1"] in line and "error" in line for line in lines)
    errors = sum(1 for line in lines if line.split()[1] == "error")
    assert summary.startswith(f"PickAndPlace: {errors} error"), summary


def test_export_finds_the_shipped_library(tmp_path: Path) -> None:
    res = dualflow("export", "std", "--library", "--db", str(tmp_path / "none.db"))
    assert res.returncode == 0, res.stderr
    shipped = (ROOT / "blocks" / "stdlib" / "std.json").read_text(encoding="utf-8")
    assert json.loads(res.stdout) == json.loads(shipped)


def test_check_not_json_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    res = dualflow("check", str(bad))
    assert res.returncode == 1
    assert res.stdout.startswith("IO002 error") and "Traceback" not in res.stderr


def test_check_missing_file(tmp_path: Path) -> None:
    res = dualflow("check", str(tmp_path / "nope.json"))
    assert res.returncode == 1 and res.stdout.startswith("IO001 error")


def test_serve_with_a_bad_variable_names_it_and_exits_2(tmp_path: Path) -> None:
    res = dualflow("serve", "--db", str(tmp_path / "d.db"), env={"DUALFLOW_PORT": "http"})
    assert res.returncode == 2
    assert res.stderr.startswith("dualflow serve: invalid settings:"), res.stderr
    assert "DUALFLOW_PORT" in res.stderr and "valid integer" in res.stderr
    assert not (tmp_path / "d.db").exists()


# ---- `dualflow run`'s exit status (README.md, "Exit status") --------------------------

SCEN = ROOT / "examples" / "scenarios"


def _outcome(res: subprocess.CompletedProcess[str]) -> dict[str, object]:
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_run_exits_0_when_the_outcome_is_done() -> None:
    res = dualflow("run", str(PICK), "--scenario", str(SCEN / "nominal.json"), "--json")
    assert res.returncode == 0, res.stderr
    assert _outcome(res)["event"] == "done"


def test_run_exits_1_when_the_run_ends_in_an_error_even_an_expected_one() -> None:
    res = dualflow("run", str(PICK), "--scenario", str(SCEN / "sensor_dead.json"), "--json")
    out = _outcome(res)
    assert (res.returncode, out["event"]) == (1, "error")
    assert out["error"]["code"] == "sensor_dead"  # type: ignore[index]
    assert out["safe_stop"] == {"tick": 1000, "hold_ticks": 500, "hold": 0.5}
    assert "differs" not in res.stderr  # what the scenario expects


def test_run_exits_1_when_the_outcome_differs_from_the_expect(tmp_path: Path) -> None:
    data = json.loads((SCEN / "nominal.json").read_text())
    data["expect"] = {"event": "error", "code": "missed", "element": "Grasp"}
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps(data))
    res = dualflow("run", str(PICK), "--scenario", str(wrong))
    assert res.returncode == 1
    assert res.stdout.startswith("done: ")
    assert "differs from the scenario's expect: error missed Grasp" in res.stderr


def test_run_exits_2_for_usage_errors(tmp_path: Path) -> None:
    nominal = str(SCEN / "nominal.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"durations": 1}')
    cases = {
        "no scenario": ["run", str(PICK)],
        "unknown option": ["run", str(PICK), "--scenario", nominal, "--bogus"],
        "missing program": ["run", str(tmp_path / "none.json"), "--scenario", nominal],
        "missing scenario": ["run", str(PICK), "--scenario", str(tmp_path / "none.json")],
        "invalid scenario": ["run", str(PICK), "--scenario", str(bad)],
        "unknown mapping": ["run", str(PICK), "--scenario", nominal, "--mapping", "many"],
        "multi:0": ["run", str(PICK), "--scenario", nominal, "--mapping", "multi:0"],
    }
    for what, args in cases.items():
        res = dualflow(*args)
        assert res.returncode == 2, (what, res.stdout, res.stderr)
    res = dualflow("run", str(PICK), "--scenario", str(bad), "--json")
    assert res.returncode == 2
    out = _outcome(res)
    assert out["error"]["code"] == "scenario" and "durations" in out["error"]["message"]  # type: ignore[index]


def test_run_help_states_the_exit_status() -> None:
    res = dualflow("run", "--help")
    assert res.returncode == 0
    text = " ".join(res.stdout.split())
    assert "exit status: 0 when the outcome is `done`" in text
    assert "1 when the run ends in an error" in text and "2 for usage errors" in text
