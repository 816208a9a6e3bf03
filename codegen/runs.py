"""Runs: program + language + mapping + scenario → outcome and trace.

The generated code is built and run in a **separate process** (never in the caller's):
the child sets its own limits (RLIMIT_AS for memory, RLIMIT_CPU for processor time) and
the parent kills it after a wall-clock timeout. The child (the generated directory's
`dualflow_rt.runner`) writes the trace (.npz) and the outcome (JSON).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from blocks import Document, LibraryLoader, package_libraries

from ._common import CodegenError
from .backends import backend
from .passes import Compiled, compile_program

DEFAULT_TIMEOUT_S = 300.0
DEFAULT_MEMORY_BYTES = 4 << 30


class RunError(Exception):
    """The run could not produce an outcome (the child crashed, timed out, ran out of
    memory). `detail` holds what the child printed."""

    def __init__(self, message: str, detail: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.detail = detail


def write_files(files: dict[str, str], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def generate(
    doc: Document,
    out: Path,
    *,
    language: str = "python",
    mapping: str = "sequential",
    overrides: dict[str, str] | None = None,
    loader: LibraryLoader = package_libraries,
    provenance: bool = True,
    measured: dict[str, float] | None = None,
    dump: list[str] | None = None,
) -> Compiled:
    compiled = compile_program(
        doc,
        language=language,
        mapping=mapping,
        overrides=overrides,
        loader=loader,
        provenance=provenance,
        measured=measured,
        dump=dump,
    )
    write_files(compiled.files, out)
    return compiled


def scenario_overrides(path: Path) -> tuple[dict[str, str], float, int]:
    """The scenario's attribute overrides, tick and number of ticks."""
    from machine import load_scenario

    sc = load_scenario(path)
    return dict(sc.attributes), sc.tick, sc.ticks


def child_limits(memory: int, cpu_s: float) -> Any:
    """A `preexec_fn` that limits a run's child process: address space and CPU time."""

    def apply() -> None:  # runs in the child, before exec
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        cpu = int(cpu_s) + 1
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))

    return apply


def run_directory(
    directory: Path,
    language: str,
    scenario: Path,
    *,
    trace: Path | None = None,
    ticks: int | None = None,
    measure: bool = False,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    memory_bytes: int = DEFAULT_MEMORY_BYTES,
) -> dict[str, Any]:
    """Run a generated directory of either back end on a scenario, in a child process
    (the directory's own runner, `Backend.runner`) with the limits; its outcome. The one
    run harness of every back end."""
    be = backend(language)
    outcome_file = directory / "outcome.json"
    outcome_file.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", be.runner, "--program", str(directory / be.main)]
    cmd += ["--scenario", str(Path(scenario).resolve()), "--outcome", str(outcome_file)]
    if trace is not None:
        cmd += ["--trace", str(Path(trace).resolve())]
    if measure:
        cmd.append("--measure")
    if ticks is not None:
        cmd += ["--ticks", str(ticks)]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(directory) + os.pathsep + str(Path(__file__).resolve().parent.parent)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env.setdefault("OMP_NUM_THREADS", "1")
    try:
        proc = subprocess.run(
            cmd,
            cwd=directory,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            preexec_fn=child_limits(memory_bytes, timeout_s),
        )
    except subprocess.TimeoutExpired as exc:
        raise RunError(f"the run took longer than {timeout_s:g} s and was stopped") from exc
    if proc.returncode != 0 or not outcome_file.is_file():
        tail = (proc.stderr or proc.stdout)[-4000:]
        raise RunError(f"the run failed (exit status {proc.returncode})", tail)
    outcome: dict[str, Any] = json.loads(outcome_file.read_text(encoding="utf-8"))
    return outcome


@dataclass
class RunResult:
    outcome: dict[str, Any]
    directory: Path | None
    compiled: Compiled


def run(
    doc: Document,
    scenario: Path,
    *,
    language: str = "python",
    mapping: str = "sequential",
    trace: Path | None = None,
    loader: LibraryLoader = package_libraries,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    memory_bytes: int = DEFAULT_MEMORY_BYTES,
    keep: Path | None = None,
    measure: bool = False,
    ticks: int | None = None,
    dump: list[str] | None = None,
) -> RunResult:
    """Generate the program for the scenario (its attribute overrides folded in), run it
    in a child process and return the outcome (with `wall_s` for the whole run)."""
    t0 = time.perf_counter()
    overrides, tick, _n = scenario_overrides(scenario)
    work = keep if keep is not None else Path(tempfile.mkdtemp(prefix="dualflow-run-"))
    try:
        compiled = generate(
            doc,
            work,
            language=language,
            mapping=mapping,
            overrides=overrides,
            loader=loader,
            dump=dump,
        )
        if abs(compiled.mapped.seq.tick - tick) > 1e-12:
            raise CodegenError(
                f"the scenario's tick ({tick:g} s) differs from the program's "
                f"({compiled.mapped.seq.tick:g} s)"
            )
        outcome = run_directory(
            work,
            language,
            scenario,
            trace=trace,
            ticks=ticks,
            measure=measure,
            timeout_s=timeout_s,
            memory_bytes=memory_bytes,
        )
        outcome["wall_s"] = time.perf_counter() - t0
        outcome["language"] = language
        return RunResult(outcome, keep, compiled)
    finally:
        if keep is None:
            shutil.rmtree(work, ignore_errors=True)
