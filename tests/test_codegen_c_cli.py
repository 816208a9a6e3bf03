"""`dualflow gen/run --lang c` with the C back end registered as docs/codegen_c.md says
(one entry in codegen/backends' table; the run child is the directory's own runner,
`dualflow_c.runner`). Until both lines are in, this test registers them itself."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest

from codegen.backends import BACKENDS, Backend
from codegen.backends.c import output_files

ROOT = Path(__file__).resolve().parent.parent
PP = ROOT / "examples" / "pick_and_place.json"
SCEN = ROOT / "examples" / "scenarios"

pytestmark = pytest.mark.usefixtures("c_toolchain")


@pytest.fixture
def c_registered(monkeypatch: pytest.MonkeyPatch) -> None:
    if "c" not in BACKENDS:
        monkeypatch.setitem(BACKENDS, "c", Backend("c", "map2c", output_files, "program.c"))
    import codegen.runs as runs

    real = subprocess.run

    def run(cmd: list[str], *a: Any, **kw: Any) -> Any:
        if "--program" in cmd and str(cmd[cmd.index("--program") + 1]).endswith(".c"):
            cmd = [("dualflow_c.runner" if x == "dualflow_rt.runner" else x) for x in cmd]
        return real(cmd, *a, **kw)

    monkeypatch.setattr(runs.subprocess, "run", run)


def main(argv: list[str]) -> int:
    """`dualflow` with its gen and run commands (server/cli_run.py)."""
    import argparse

    from server import cli_run

    parser = argparse.ArgumentParser(prog="dualflow")
    cli_run.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


def test_gen_and_run_with_lang_c(c_registered: None, tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "gen"
    assert main(["gen", str(PP), "--lang", "c", "--mapping", "multi", "--out", str(out)]) == 0
    assert (out / "program.c").is_file() and (out / "Makefile").is_file()
    assert (out / "README.md").read_text().count("make") >= 2
    capsys.readouterr()
    trace = tmp_path / "t.npz"
    rc = main(
        [
            "run",
            str(PP),
            "--lang",
            "c",
            "--mapping",
            "single",
            "--scenario",
            str(SCEN / "no_object.json"),
            "--trace",
            str(trace),
            "--json",
        ]
    )
    assert rc == 1  # the run ends in an error (README.md, "Exit status of dualflow run")
    outcome = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert outcome["event"] == "error" and outcome["error"]["code"] == "missed"
    for key in ("ticks", "object", "fingers", "actuators", "max_push", "wall_s", "sim_s"):
        assert key in outcome
    assert outcome["actuators"] == [0.0, 0.0, 0.0]
    assert trace.is_file()
