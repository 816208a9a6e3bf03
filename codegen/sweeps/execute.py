"""Running a sweep (docs/sweeps.md): expand it into runs, generate each distinct program
(one per attribute override) once, split the runs into batches, hand them to an engine,
gather the rows in run order and say what was run (`meta`: program revision, generator
version, the generated code's digests, seeds)."""

from __future__ import annotations

import math
import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from blocks import Document, LibraryLoader, package_libraries

from .._common import CodegenError
from ..passes import compile_program
from .engines import Cancelled, Engine, Task
from .spec import Point, Sweep, SweepError, expand
from .worker import Code, adopt, forget

MAX_BATCH = 50  # runs in one task: small enough for a steady progress bar and cancel
SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "examples" / "scenarios"

Progress = Callable[[int, int], None]


def generator_version() -> str:
    try:
        return metadata.version("dualflow")
    except metadata.PackageNotFoundError:  # pragma: no cover - a source tree
        return "0+unknown"


def base_scenario(value: str | dict[str, Any], relative_to: Path | None = None) -> dict[str, Any]:
    """The base scenario written out in full: a shipped scenario's name, a file (relative
    to `relative_to`; None: no files, as on the server) or the scenario itself."""
    from machine import ScenarioError, load_scenario, scenario_from_json

    try:
        if isinstance(value, dict):
            sc = scenario_from_json(value, default_name="base")
        elif (SCENARIOS_DIR / f"{value}.json").is_file() and "/" not in value:
            sc = load_scenario(SCENARIOS_DIR / f"{value}.json")
        elif relative_to is not None:
            sc = load_scenario(relative_to / value)
        else:
            raise SweepError("scenario", f"no shipped scenario is called {value!r}")
    except ScenarioError as exc:
        raise SweepError("scenario", exc.message) from None
    return sc.model_dump(mode="json")


@dataclass
class SweepResult:
    sweep: Sweep
    rows: list[dict[str, Any]]
    meta: dict[str, Any]
    cancelled: bool = False
    points: list[Point] = field(default_factory=list)


def batches(
    points: list[Point],
    digests: dict[tuple[tuple[str, str], ...], str],
    workers: int,
    metrics: bool = True,
) -> list[Task]:
    """The runs in tasks of one program each, about four tasks per worker."""
    size = max(1, min(MAX_BATCH, math.ceil(len(points) / max(1, 4 * workers))))
    groups: dict[str, list[tuple[int, dict[str, Any]]]] = {}
    for p in points:
        groups.setdefault(digests[p.attributes], []).append((p.index, p.scenario))
    tasks = []
    for d, items in groups.items():
        for i in range(0, len(items), size):
            tasks.append(Task(d, items[i : i + size], metrics))
    return tasks


@dataclass
class Prepared:
    """A sweep expanded, its programs generated (and, for C, built) once each: ready to
    run on an engine. `close` removes the generated directories."""

    sweep: Sweep
    points: list[Point]
    codes: dict[str, tuple[Code, Path]]
    digests: dict[tuple[tuple[str, str], ...], str]
    programs: list[dict[str, Any]]
    work: Path
    program_name: str
    revision: str
    base: dict[str, Any]
    generate_s: float

    def close(self) -> None:
        for dg in self.codes:
            forget(dg)
        shutil.rmtree(self.work, ignore_errors=True)


def prepare(
    sweep: Sweep,
    doc: Document,
    base: dict[str, Any],
    *,
    revision: str,
    loader: LibraryLoader = package_libraries,
) -> Prepared:
    """Expand the sweep and generate each distinct program once. Raises `SweepError`
    (naming the field), `CheckFailed`, `CodegenError`."""
    t0 = time.perf_counter()
    points = expand(sweep, base)
    groups = sorted({p.attributes for p in points})
    work = Path(tempfile.mkdtemp(prefix="dualflow-sweep-"))
    prep = Prepared(sweep, points, {}, {}, [], work, doc.name, revision, base, 0.0)
    try:
        for attrs in groups:
            compiled = compile_program(
                doc,
                language=sweep.language,
                mapping=sweep.mapping,
                overrides=dict(attrs),
                loader=loader,
            )
            if abs(compiled.mapped.seq.tick - float(base["tick"])) > 1e-12:
                raise CodegenError(
                    f"the scenario's tick ({base['tick']:g} s) differs from the program's "
                    f"({compiled.mapped.seq.tick:g} s)"
                )
            code = Code.of(sweep.language, compiled.files)
            d = work / code.digest
            for name, text in code.files.items():
                (d / name).parent.mkdir(parents=True, exist_ok=True)
                (d / name).write_text(text, encoding="utf-8")
            adopt(code.digest, code.language, d)  # builds the C library once, here
            prep.codes[code.digest] = (code, d)
            prep.digests[attrs] = code.digest
            prep.programs.append({"attributes": dict(attrs), "code_digest": code.digest})
    except BaseException:
        prep.close()
        raise
    prep.generate_s = time.perf_counter() - t0
    return prep


def execute(
    prep: Prepared,
    engine: Engine,
    *,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
) -> SweepResult:
    """Run a prepared sweep on an engine; the rows in run order. Cancelled (`cancel`
    set, or Ctrl-C): the rows done so far, `cancelled` true."""
    t0 = time.perf_counter()
    sweep, points = prep.sweep, prep.points
    cancel = cancel or threading.Event()
    tasks = batches(points, prep.digests, engine.workers(), sweep.metrics)
    got: dict[int, dict[str, Any]] = {}
    values = {p.index: p.values for p in points}

    def take(rows: list[dict[str, Any]]) -> None:
        for r in rows:
            for a, v in zip(sweep.axes, values[r["index"]], strict=True):
                r[f"axis:{a.path}"] = v
            got[r["index"]] = r
        if on_rows is not None:
            on_rows(rows)
        if progress is not None:
            progress(len(got), len(points))

    cancelled = False
    try:
        engine.run(prep.codes, tasks, take, cancel)
    except (Cancelled, KeyboardInterrupt):
        cancelled = True
    rows = [_ordered(sweep, got[i]) for i in sorted(got)]
    meta = {
        "sweep": sweep.model_dump(mode="json"),
        "program": {"name": prep.program_name, "revision": prep.revision},
        "generator": {"name": "dualflow", "version": generator_version()},
        "programs": prep.programs,
        "seeds": {
            "samples": sweep.samples.seed if sweep.samples is not None else None,
            "scenario_seed": prep.base.get("seed"),
            "per_run": "the table's column seed",
        },
        "language": sweep.language,
        "mapping": sweep.mapping,
        "engine": engine.name,
        "workers": engine.workers(),
        "runs": len(points),
        "runs_done": len(rows),
        "cancelled": cancelled,
        "generate_s": prep.generate_s,
        "run_s": time.perf_counter() - t0,
    }
    return SweepResult(sweep, rows, meta, cancelled, points)


def run_sweep(
    sweep: Sweep,
    doc: Document,
    base: dict[str, Any],
    engine: Engine,
    *,
    revision: str,
    loader: LibraryLoader = package_libraries,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
) -> SweepResult:
    """`prepare` and `execute` in one: the sweep of `doc` (named `revision` in the
    results) over `base` on `engine`."""
    prep = prepare(sweep, doc, base, revision=revision, loader=loader)
    try:
        return execute(prep, engine, progress=progress, cancel=cancel, on_rows=on_rows)
    finally:
        prep.close()


def _ordered(sweep: Sweep, row: dict[str, Any]) -> dict[str, Any]:
    first = ["index", *(f"axis:{a.path}" for a in sweep.axes)]
    return {**{k: row[k] for k in first}, **{k: v for k, v in row.items() if k not in first}}
