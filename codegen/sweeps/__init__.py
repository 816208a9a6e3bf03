"""Robustness sweeps (docs/sweeps.md): many runs of one program over variations of a
scenario and of global attributes, on this machine (`LocalEngine`) or a Ray cluster
(`RayEngine`), with a table of outcomes, a summary and a success map.

    spec.py     the sweep document (pydantic; its JSON Schema is in the server's OpenAPI)
    execute.py  expand, generate once per program, batch, run on an engine, gather
    engines.py  the engines behind one interface
    worker.py   the task function both engines run: a batch of scenarios in one process
    results.py  the table (Parquet or CSV), the summary, the success map (PNG, SVG)
"""

from .engines import Cancelled, Engine, LocalEngine, RayEngine, Task, cores, engine
from .execute import (
    Prepared,
    SweepResult,
    base_scenario,
    execute,
    generator_version,
    prepare,
    run_sweep,
)
from .results import read_table, success_map, summary, summary_text, write_all, write_table
from .spec import (
    MAX_AXES,
    MAX_PROGRAMS,
    MAX_RUNS,
    MAX_VALUES_PER_AXIS,
    Axis,
    Point,
    Sweep,
    SweepError,
    check,
    expand,
)
from .worker import Code, run_batch

__all__ = [
    "MAX_AXES",
    "MAX_PROGRAMS",
    "MAX_RUNS",
    "MAX_VALUES_PER_AXIS",
    "Axis",
    "Cancelled",
    "Code",
    "Engine",
    "LocalEngine",
    "Point",
    "Prepared",
    "RayEngine",
    "Sweep",
    "SweepError",
    "SweepResult",
    "Task",
    "base_scenario",
    "check",
    "cores",
    "engine",
    "execute",
    "expand",
    "generator_version",
    "prepare",
    "read_table",
    "run_batch",
    "run_sweep",
    "success_map",
    "summary",
    "summary_text",
    "write_all",
    "write_table",
]
