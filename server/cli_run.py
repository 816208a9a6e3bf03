"""`dualflow gen` and `dualflow run`: code generation and runs from the command line.

    dualflow gen FILE --lang python --mapping M --out DIR [--scenario S] [--dump PASS]
    dualflow run FILE --lang python --mapping M --scenario S [--trace OUT.npz] [--json]
    dualflow fmu FILE --mapping M [--fmi 2|3] --out Program.fmu      (docs/fmu.md)

`register(subparsers)` adds the three commands to the `dualflow` parser; `python -m
server.cli_run ...` runs them alone.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import blocks
from codegen import BACKENDS, PASS_NAMES, CheckFailed, CodegenError, RunError, generate, run
from codegen.ir.map import load_table, print_map, task_table

MAPPING_HELP = "sequential, single, multi[:N] or a mapping file (docs/targets.md)"


def _load(path: str) -> tuple[blocks.Document | None, str | None]:
    try:
        return blocks.load(path), None
    except OSError as exc:
        return None, f"IO001 error {path}: cannot read: {exc.strerror or exc}"
    except blocks.DocumentError as exc:
        return None, f"IO002 error {path}: {exc.message}"


def _overrides(args: argparse.Namespace) -> dict[str, str]:
    out: dict[str, str] = {}
    if getattr(args, "scenario", None):
        from codegen.runs import scenario_overrides

        out.update(scenario_overrides(Path(args.scenario))[0])
    for item in getattr(args, "attr", None) or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise CodegenError(f"--attr takes NAME=EXPRESSION, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def _measured(path: str | None) -> dict[str, float] | None:
    if not path:
        return None
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    m = data.get("measured") or {}
    return {name: float(v["max_ns"]) for name, v in m.items()}


# `dualflow run`'s exit status (README.md, "Running a program")
EXIT_DONE, EXIT_ERROR, EXIT_USAGE = 0, 1, 2


def _fail(
    args: argparse.Namespace, code: str, message: str, t0: float, status: int = EXIT_ERROR
) -> int:
    print(message, file=sys.stderr if args.json else sys.stdout)
    if getattr(args, "json", False):
        print(
            json.dumps(
                {
                    "event": "error",
                    "error": {"code": code, "element": None, "tick": None, "message": message},
                    "ticks": 0,
                    "object": None,
                    "fingers": None,
                    "actuators": None,
                    "max_push": None,
                    "wall_s": time.perf_counter() - t0,
                    "sim_s": 0.0,
                }
            )
        )
    return status


def _mapping_problem(mapping: str) -> str | None:
    """What is wrong with a --mapping argument, before anything is generated."""
    if mapping in ("sequential", "single", "multi"):
        return None
    if mapping.startswith("multi:"):
        n = mapping.split(":", 1)[1]
        if n.isdigit() and int(n) >= 1:
            return None
        return f"multi:N needs a number of processors >= 1, got {mapping!r}"
    if Path(mapping).is_file():
        return None
    return f"unknown mapping {mapping!r}: use {MAPPING_HELP}"


def _meets(expect: Any, outcome: dict[str, Any]) -> bool:
    """Whether an outcome is what the scenario's `expect` says (docs/machine.md §8): the
    event, and the error's code and the element (one step of its path) when given."""
    if expect is None:
        return True
    if outcome.get("event") != expect.event:
        return False
    err = outcome.get("error") or {}
    if expect.code is not None and err.get("code") != expect.code:
        return False
    return expect.element is None or expect.element in str(err.get("element") or "").split("/")


def run_status(outcome: dict[str, Any], expect: Any) -> int:
    """`dualflow run`'s exit status: 0 when the outcome is `done` (or a run cut short by
    --ticks) as the scenario expects, 1 when it ends in an error or differs from the
    scenario's `expect`."""
    if not _meets(expect, outcome):
        return EXIT_ERROR
    return EXIT_DONE if outcome.get("event") in ("done", "stopped") else EXIT_ERROR


def _gen(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    doc, err = _load(args.file)
    if doc is None:
        return _fail(args, "io", err or "", t0)
    try:
        compiled = generate(
            doc,
            Path(args.out),
            language=args.lang,
            mapping=args.mapping,
            overrides=_overrides(args),
            provenance=not args.no_provenance,
            measured=_measured(args.measured),
            dump=args.dump,
        )
    except CheckFailed as exc:
        for d in exc.diagnostics:
            print(d.format())
        return _fail(args, "check", exc.message, t0)
    except (CodegenError, OSError, ValueError) as exc:
        return _fail(args, "codegen", str(exc), t0)
    for name in args.dump or []:
        stage = _stage_of(name)
        text = compiled.dumps.get(stage)
        if text:
            print(f"==== after {name} ====")
            print(text)
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(Path(args.out)),
                    "files": sorted(compiled.files),
                    "tasks": task_table(compiled.mapped),
                    "processors": load_table(compiled.mapped),
                    "passes": [{"pass": n, "s": s} for n, s in compiled.timings],
                }
            )
        )
    else:
        print(print_map(compiled.mapped), end="")
        print(f"wrote {len(compiled.files)} files to {args.out} (see its README.md)")
    return 0


def _fmu(args: argparse.Namespace) -> int:
    from codegen.fmu import build_fmu

    t0 = time.perf_counter()
    doc, err = _load(args.file)
    if doc is None:
        return _fail(args, "io", err or "", t0, EXIT_USAGE)
    problem = _mapping_problem(args.mapping)
    if problem:
        return _fail(args, "usage", problem, t0, EXIT_USAGE)
    try:
        built = build_fmu(
            doc,
            Path(args.out),
            mapping=args.mapping,
            fmi=args.fmi,
            overrides=_overrides(args),
            timeout_s=args.timeout,
        )
    except CheckFailed as exc:
        for d in exc.diagnostics:
            print(d.format())
        return _fail(args, "check", exc.message, t0)
    except (CodegenError, OSError, ValueError) as exc:
        return _fail(args, "codegen", str(exc), t0)
    if args.json:
        print(
            json.dumps(
                {
                    "out": str(built.path),
                    "fmi": built.fmi,
                    "model_identifier": built.model_identifier,
                    "variables": built.variables,
                    "build_s": built.build_s,
                }
            )
        )
    else:
        print(
            f"wrote {built.path}: FMI {built.fmi}.0 co-simulation, {len(built.variables)} "
            f"variables, built in {built.build_s:.1f} s (docs/fmu.md)"
        )
    return 0


def _stage_of(name: str) -> str:
    from codegen.passes import stage_of

    return stage_of(name)


def _run(args: argparse.Namespace) -> int:
    from machine import ScenarioError, load_scenario

    t0 = time.perf_counter()
    doc, err = _load(args.file)
    if doc is None:
        return _fail(args, "io", err or "", t0, EXIT_USAGE)
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as exc:
        return _fail(args, "scenario", exc.message, t0, EXIT_USAGE)
    problem = _mapping_problem(args.mapping)
    if problem is not None:
        return _fail(args, "usage", problem, t0, EXIT_USAGE)
    try:
        result = run(
            doc,
            Path(args.scenario),
            language=args.lang,
            mapping=args.mapping,
            trace=Path(args.trace) if args.trace else None,
            timeout_s=args.timeout,
            memory_bytes=int(args.memory * (1 << 20)),
            keep=Path(args.keep) if args.keep else None,
            measure=args.measure,
            ticks=args.ticks,
            dump=args.dump,
        )
    except CheckFailed as exc:
        for d in exc.diagnostics:
            print(d.format(), file=sys.stderr if args.json else sys.stdout)
        return _fail(args, "check", exc.message, t0)
    except RunError as exc:
        detail = f"\n{exc.detail}" if exc.detail else ""
        return _fail(args, "run_failed", exc.message + detail, t0)
    except (CodegenError, OSError, ValueError) as exc:
        return _fail(args, "codegen", str(exc), t0)
    outcome: dict[str, Any] = result.outcome
    outcome["wall_s"] = time.perf_counter() - t0
    for name in args.dump or []:
        text = result.compiled.dumps.get(_stage_of(name))
        if text:
            print(f"==== after {name} ====", file=sys.stderr if args.json else sys.stdout)
            print(text, file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(outcome))
    else:
        err_text = ""
        if outcome.get("error"):
            e = outcome["error"]
            err_text = f" {e.get('code')} at {e.get('element')} (tick {e.get('tick')})"
        obj = outcome.get("object")
        where = "no object" if obj is None else f"object at ({obj['x']:.4f}, {obj['y']:.4f}) m"
        print(
            f"{outcome['event']}{err_text}: {outcome['ticks']} ticks, {where}, fingers "
            f"{outcome['fingers']:.4f} m, max push {outcome['max_push'] * 1000:.3f} mm, "
            f"sim {outcome['sim_s']:.3f} s, wall {outcome['wall_s']:.2f} s"
        )
        stop = outcome.get("safe_stop")
        if stop:
            print(
                f"safe stop: every actuator at zero from tick {stop['tick']}, "
                f"held {stop['hold']:.3f} s"
            )
    status = run_status(outcome, scenario.expect)
    if not _meets(scenario.expect, outcome):
        assert scenario.expect is not None
        e = scenario.expect
        print(
            f"differs from the scenario's expect: {e.event} {e.code or ''} {e.element or ''}",
            file=sys.stderr,
        )
    return status


def register(sub: Any) -> None:
    """Add `gen` and `run` to the `dualflow` command's subparsers."""
    langs = sorted(BACKENDS)
    g = sub.add_parser(
        "gen",
        help="generate code for a program",
        description="Generate a self-contained directory (code, runtime, simulator, README) "
        "and print the task table and the schedulability estimate.",
    )
    g.add_argument("file")
    g.add_argument("--lang", default="python", choices=langs)
    g.add_argument("--mapping", default="sequential", help=MAPPING_HELP)
    g.add_argument("--out", required=True, help="output directory")
    g.add_argument("--scenario", help="fold this scenario's attribute overrides in")
    g.add_argument(
        "--attr",
        action="append",
        metavar="NAME=EXPR",
        help="override an attribute (repeatable; path.NAME for one instance)",
    )
    g.add_argument(
        "--dump",
        action="append",
        metavar="PASS",
        help=f"print the IR after a pass ({', '.join(PASS_NAMES)})",
    )
    g.add_argument(
        "--no-provenance", action="store_true", help="no comments naming the diagram elements"
    )
    g.add_argument(
        "--measured",
        metavar="OUTCOME.json",
        help="execution times measured by `dualflow run --measure`",
    )
    g.add_argument("--json", action="store_true", help="print the result as one JSON object")
    g.set_defaults(func=_gen)
    r = sub.add_parser(
        "run",
        help="generate a program and run it against the simulated machine",
        description="Generate the program with the scenario's attributes, run it in a separate "
        "process with time and memory limits, print the outcome (with --json, the last line is "
        "one JSON object).",
        epilog="exit status: 0 when the outcome is `done` (or `stopped` by --ticks) and agrees "
        "with the scenario's `expect`; 1 when the run ends in an error (also an expected one), "
        "the program fails the checker or the run fails, or the outcome differs from the "
        "scenario's `expect`; 2 for usage errors (bad arguments, an unreadable program, an "
        "invalid scenario file, an unknown mapping).",
    )
    r.add_argument("file")
    r.add_argument("--lang", default="python", choices=langs)
    r.add_argument("--mapping", default="sequential", help=MAPPING_HELP)
    r.add_argument("--scenario", required=True)
    r.add_argument("--trace", help="write the trace (.npz)")
    r.add_argument("--json", action="store_true")
    r.add_argument("--timeout", type=float, default=300.0, help="wall-clock limit, s")
    r.add_argument("--memory", type=float, default=4096.0, help="memory limit of the run, MiB")
    r.add_argument("--keep", metavar="DIR", help="keep the generated directory here")
    r.add_argument("--measure", action="store_true", help="measure the tasks' execution times")
    r.add_argument("--ticks", type=int, help="run at most this many ticks")
    r.add_argument(
        "--dump",
        action="append",
        metavar="PASS",
        help="print the IR after a pass (to stderr with --json)",
    )
    r.set_defaults(func=_run)
    f = sub.add_parser(
        "fmu",
        help="export the program's controller as a co-simulation FMU (FMI 2.0 or 3.0)",
        description="Generate the program's C, compile it with an FMI wrapper into a shared "
        "library (gcc, strict warnings, in a separate process with time and memory limits) and "
        "pack sources, library and modelDescription.xml into an .fmu (docs/fmu.md).",
    )
    f.add_argument("file")
    f.add_argument("--mapping", default="sequential", help=MAPPING_HELP)
    f.add_argument("--fmi", type=int, default=2, choices=[2, 3], help="FMI version (default 2)")
    f.add_argument("--out", required=True, help="the .fmu file to write")
    f.add_argument("--scenario", help="fold this scenario's attribute overrides in")
    f.add_argument(
        "--attr",
        action="append",
        metavar="NAME=EXPR",
        help="override an attribute (repeatable; path.NAME for one instance)",
    )
    f.add_argument("--timeout", type=float, default=120.0, help="wall-clock limit of the build, s")
    f.add_argument("--json", action="store_true", help="print the result as one JSON object")
    f.set_defaults(func=_fmu)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dualflow", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
