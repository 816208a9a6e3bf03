"""Generate and run a program in C: the C twin of codegen/runs.py's `run`, until the
back-end table and `dualflow run --lang c` call the C back end themselves.

The generated directory is built and run in a **separate process** (`python -m
dualflow_c.runner`, the directory's own runner) with limits on memory (RLIMIT_AS) and
processor time (RLIMIT_CPU), and a wall-clock timeout; the simulation loop runs in C,
one call from Python.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import blocks
from blocks import Document, LibraryLoader, package_libraries

from .._common import CodegenError
from ..doc2res import doc2res
from ..ir.map import MappedProgram
from ..res2thr import res2thr
from ..sch2seq import sch2seq
from ..seq2map import seq2map
from ..thr2sch import thr2sch
from ._output import emit_c

DEFAULT_TIMEOUT_S = 300.0
DEFAULT_MEMORY_BYTES = 4 << 30
RUNNER = "dualflow_c.runner"  # the child's module, in the generated directory


class RunError(Exception):
    def __init__(self, message: str, detail: str = "") -> None:
        super().__init__(f"{message}\n{detail}" if detail else message)
        self.message = message
        self.detail = detail


def compile_c(
    doc: Document,
    mapping: str = "sequential",
    overrides: dict[str, str] | None = None,
    loader: LibraryLoader = package_libraries,
    provenance: bool = True,
    check: bool = True,
) -> tuple[MappedProgram, dict[str, str]]:
    """The passes (codegen/passes.py) with the C back end at the end."""
    if check:
        diags = blocks.check(doc, loader)
        if blocks.has_errors(diags):
            first = next(d for d in diags if d.severity == "error")
            raise CodegenError(f"the program has errors: {first.code} {first.message}", first.ref)
    seq = sch2seq(thr2sch(res2thr(doc2res(doc, loader, overrides))))
    mapped = seq2map(seq, mapping, "c")
    mapped.overrides = dict(overrides or {})
    return mapped, emit_c(mapped.seq, mapped, provenance)


def write_files(files: dict[str, str], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def limits(memory: int, cpu_s: float) -> Any:
    import resource

    def apply() -> None:  # in the child, before exec
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
        cpu = int(cpu_s) + 1
        resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))

    return apply


def run_directory(
    directory: Path,
    scenario: Path,
    *,
    trace: Path | None = None,
    ticks: int | None = None,
    measure: bool = False,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    memory_bytes: int = DEFAULT_MEMORY_BYTES,
) -> dict[str, Any]:
    """Build and run a generated C directory in a child process; its outcome."""
    outcome_file = directory / "outcome.json"
    outcome_file.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", RUNNER, "--program", str(directory / "program.c")]
    cmd += ["--scenario", str(Path(scenario).resolve()), "--outcome", str(outcome_file)]
    if trace is not None:
        cmd += ["--trace", str(Path(trace).resolve())]
    if measure:
        cmd.append("--measure")
    if ticks is not None:
        cmd += ["--ticks", str(ticks)]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(directory) + os.pathsep + str(Path(__file__).resolve().parents[2])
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
            preexec_fn=limits(memory_bytes, timeout_s),
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        raise RunError(f"the run took longer than {timeout_s:g} s and was stopped") from exc
    if proc.returncode != 0 or not outcome_file.is_file():
        raise RunError(
            f"the run failed (exit status {proc.returncode})", (proc.stderr or proc.stdout)[-4000:]
        )
    out: dict[str, Any] = json.loads(outcome_file.read_text(encoding="utf-8"))
    return out


@dataclass
class CRun:
    outcome: dict[str, Any]
    directory: Path | None
    mapped: MappedProgram


def run_c(
    doc: Document,
    scenario: Path,
    *,
    mapping: str = "sequential",
    trace: Path | None = None,
    loader: LibraryLoader = package_libraries,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    memory_bytes: int = DEFAULT_MEMORY_BYTES,
    keep: Path | None = None,
    measure: bool = False,
    ticks: int | None = None,
) -> CRun:
    """`dualflow run --lang c`: generate for the scenario (its attribute overrides
    folded in), build and run in a child process; the outcome with `wall_s`."""
    from machine import load_scenario

    t0 = time.perf_counter()
    sc = load_scenario(scenario)
    work = keep if keep is not None else Path(tempfile.mkdtemp(prefix="dualflow-c-"))
    try:
        mapped, files = compile_c(doc, mapping, dict(sc.attributes), loader)
        if abs(mapped.seq.tick - sc.tick) > 1e-12:
            raise CodegenError(
                f"the scenario's tick ({sc.tick:g} s) differs from the program's "
                f"({mapped.seq.tick:g} s)"
            )
        write_files(files, work)
        out = run_directory(
            work,
            scenario,
            trace=trace,
            ticks=ticks,
            measure=measure,
            timeout_s=timeout_s,
            memory_bytes=memory_bytes,
        )
        out["wall_s"] = time.perf_counter() - t0
        out["language"] = "c"
        return CRun(out, keep, mapped)
    finally:
        if keep is None:
            shutil.rmtree(work, ignore_errors=True)
