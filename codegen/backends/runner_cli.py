"""The command line of a generated directory's runner, the same for every back end:

    python -m dualflow_rt.runner | dualflow_c.runner  --scenario SCENARIO.json
        [--program FILE] [--trace OUT.npz] [--outcome OUT.json] [--ticks N] [--measure]

The back ends copy this file into their output beside their runner (`dualflow_rt/`,
`dualflow_c/`), so it uses the standard library only. The last line printed is the
outcome as one JSON object (non-finite numbers as null)."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

Run = Callable[[Path, Path, Path | None, int | None, bool], dict[str, Any]]


def clean(v: Any) -> Any:
    """The outcome as strict JSON: NaN and infinities become null."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [clean(x) for x in v]
    return v


def safe_stop(halt: int, ran: int, tick: float) -> dict[str, Any]:
    """The outcome's `safe_stop` (docs/runtime.md): the tick in which the error ended the
    program's flow (from its step 5 on every command is zero) and the hold run after it."""
    return {"tick": halt, "hold_ticks": ran - 1 - halt, "hold": (ran - 1 - halt) * tick}


def runner_main(
    argv: list[str] | None, *, prog: str, description: str, program: str, default: Path, run: Run
) -> int:
    """Parse the runner's arguments, `run(program, scenario, trace, ticks, measure)` and
    print (and with --outcome write) its outcome. `default`: the program file when
    --program is not given."""
    ap = argparse.ArgumentParser(prog=prog, description=description)
    ap.add_argument(
        "--program",
        default=None,
        help=f"the generated {program} (default: {default.name} beside this package)",
    )
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--trace", default=None, help="write the trace here (.npz)")
    ap.add_argument("--outcome", default=None, help="write the outcome here (.json)")
    ap.add_argument("--ticks", type=int, default=None, help="run at most this many ticks")
    ap.add_argument("--measure", action="store_true", help="measure the tasks' execution times")
    args = ap.parse_args(argv)
    result = run(
        Path(args.program) if args.program else default,
        Path(args.scenario),
        Path(args.trace) if args.trace else None,
        args.ticks,
        args.measure,
    )
    text = json.dumps(result)
    if args.outcome:
        Path(args.outcome).write_text(text + "\n", encoding="utf-8")
    print(text)
    return 0
