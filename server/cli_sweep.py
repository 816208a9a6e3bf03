"""`dualflow sweep`: a robustness sweep from the command line (docs/sweeps.md).

    dualflow sweep SWEEP.json [--engine local|ray] [--address ADDR] [--workers N] --out DIR
                   [--csv] [--quiet]

Writes into DIR the results table (`results.parquet`, or `results.csv` without pyarrow or
with --csv), `summary.json`, `summary.txt`, `success_map.png`, `success_map.svg` and
`meta.json` (what was run: program revision, generator version, seeds), and prints the
summary. A progress bar (tqdm) shows runs done, rate and time left. Ctrl-C cancels: the
workers are stopped, what was done is written, exit status 130.

Exit status: 0 every run done; 1 some run did not end `done`; 2 usage (an unreadable or
invalid sweep, program or scenario: the message names the field); 130 cancelled.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import blocks
from codegen import CheckFailed, CodegenError
from codegen.sweeps import (
    Sweep,
    SweepError,
    base_scenario,
    check,
    engine,
    run_sweep,
    summary_text,
    write_all,
)

EXIT_DONE, EXIT_FAILED, EXIT_USAGE, EXIT_CANCELLED = 0, 1, 2, 130
MAX_WORKERS = 256


def load_sweep(path: Path) -> Sweep:
    """Read and validate a sweep file; SweepError names the field."""
    from pydantic import ValidationError

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SweepError("(file)", f"{path}: cannot read: {exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SweepError("(file)", f"{path}: not valid JSON: {exc}") from None
    try:
        return Sweep.model_validate(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(p) for p in e["loc"]) or "(root)"
        raise SweepError(where, e["msg"].removeprefix("Value error, ")) from None


def revision_of(path: Path) -> str:
    """A program file's revision in the results: the digest of its bytes."""
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def _sweep(args: argparse.Namespace) -> int:
    path = Path(args.sweep)
    try:
        sweep = load_sweep(path)
        check(sweep)
        if sweep.program.file is None:
            raise SweepError("program", "the command line runs a program file (program.file)")
        prog = (path.parent / sweep.program.file).resolve()
        try:
            doc = blocks.load(prog)
        except OSError as exc:
            raise SweepError("program.file", f"{prog}: cannot read: {exc.strerror}") from None
        except blocks.DocumentError as exc:
            raise SweepError("program.file", f"{prog}: {exc.message}") from None
        base = base_scenario(sweep.scenario, path.parent)
        if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
            raise SweepError("--workers", f"takes 1 to {MAX_WORKERS}, got {args.workers}")
        eng = engine(args.engine, workers=args.workers, address=args.address)
    except (SweepError, ValueError) as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return EXIT_USAGE
    cancel = threading.Event()
    bar: Any = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=sweep.size(), unit="run", desc=sweep.name, file=sys.stderr)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.update(done - bar.n)

    def interrupt(signum: int, frame: Any) -> None:
        cancel.set()  # the engine stops its workers; the parent writes what was done

    old = signal.signal(signal.SIGINT, interrupt)
    try:
        result = run_sweep(
            sweep, doc, base, eng, revision=revision_of(prog), progress=progress, cancel=cancel
        )
    except SweepError as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except CheckFailed as exc:
        for d in exc.diagnostics:
            print(d.format(), file=sys.stderr)
        print(f"sweep: {exc.message}", file=sys.stderr)
        return EXIT_USAGE
    except (CodegenError, RuntimeError, OSError) as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        signal.signal(signal.SIGINT, old)
        if bar is not None:
            bar.close()
    out = Path(args.out)
    written = write_all(sweep, result.rows, result.meta, out, parquet=False if args.csv else None)
    print(summary_text(sweep, written["summary"]), end="")
    print(f"wrote {written['table']} and the success map to {out}")
    if result.cancelled:
        print(f"sweep: cancelled after {len(result.rows)} of {sweep.size()} runs", file=sys.stderr)
        return EXIT_CANCELLED
    return EXIT_DONE if written["summary"]["done"] == len(result.rows) else EXIT_FAILED


def register(sub: Any) -> None:
    s = sub.add_parser(
        "sweep",
        help="run a program over many variations of a scenario (docs/sweeps.md)",
        description="Run a sweep document: every run's outcome into a table, a summary and a "
        "success map.",
        epilog="exit status: 0 every run done; 1 some run did not end done; 2 an invalid sweep, "
        "program or scenario; 130 cancelled (Ctrl-C).",
    )
    s.add_argument("sweep", metavar="SWEEP.json")
    s.add_argument("--engine", choices=("local", "ray"), default="local")
    s.add_argument(
        "--address", help="the Ray cluster (ray.init's address, e.g. auto or ray://HOST:10001)"
    )
    s.add_argument(
        "--workers", type=int, help="local: processes (default: one per core); ray: CPUs"
    )
    s.add_argument("--out", required=True, help="directory of the results")
    s.add_argument("--csv", action="store_true", help="the table as CSV even with pyarrow")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_sweep)
