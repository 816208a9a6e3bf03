"""Run a generated C program against the simulated machine, the whole loop in C.

    python -m dualflow_c.runner --scenario SCENARIO.json [--program program.c]
                                [--trace OUT.npz] [--outcome OUT.json] [--ticks N]
                                [--measure]

(In the generated directory this file is `dualflow_c/runner.py`; in Dualflow it is
`codegen/backends/c/_runner.py`.) It builds the program, its runtime and the C plant into a
shared library with the strict flags (a new file name per build: dlopen caches by
path), writes the plant's parameters for the scenario, and makes **one call** into C
that runs every tick, the trace going into preallocated numpy buffers. The trace (.npz)
has the same channels as the Python back end's; the last line printed is the outcome as
one JSON object (`sim_s` is the C loop alone).
"""

from __future__ import annotations

import ctypes
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

try:  # in the generated directory
    from dualflow_c.build import compile_c  # type: ignore[import-not-found]
    from dualflow_c.plant_params import write_plant_params  # type: ignore[import-not-found]
    from dualflow_c.runner_cli import clean, runner_main, safe_stop  # type: ignore[import-not-found]
except ImportError:  # in Dualflow
    from codegen.backends.c._build import compile_c
    from codegen.backends.runner_cli import clean, runner_main, safe_stop
    from machine import write_plant_params

SOURCES = ("df_sim_all.c",)  # one translation unit: program, runtime, HAL, plant, runner
DEPENDS = ("program.c", "dualflow_rt.c", "df_sim.c", "df_hal_sim.c", "df_plant.c")
KINDS = {0: "REAL", 1: "INTEGER", 2: "INTEGER", 3: "BOOLEAN", 4: "CHAR"}
INTERNAL = {1: "queue_overflow", 2: "hal", 3: "unchecked", 4: "threads"}


def _load_scenario(path: Path) -> Any:
    try:
        from dualflow_sim import load_scenario  # type: ignore[import-not-found]
    except ImportError:
        from machine import load_scenario
    return load_scenario(path)


def _cfun_objects(directory: Path) -> list[Path]:
    """The objects of the imported C functions (csrc/dfc_*.c), with their own flags."""
    wrappers = sorted((directory / "csrc").glob("dfc_*.c"))
    if not wrappers:
        return []
    try:
        from dualflow_c.cfun_build import object_file  # type: ignore[import-not-found]
    except ImportError:
        from codegen.backends.cfun_build import object_file
    return [object_file(w) for w in wrappers]


def build(directory: Path) -> Path:
    b = compile_c(
        [directory / s for s in SOURCES] + _cfun_objects(directory),
        directory / "build",
        depends=[directory / s for s in DEPENDS],
        stem="libdualflow-sim",
        shared=True,
        include=[directory],
    )
    return b.path


class Sim:
    """The simulation library, through ctypes."""

    def __init__(self, lib_path: Path) -> None:
        lib = ctypes.CDLL(str(lib_path))
        self.lib = lib
        c_char_p, c_int, c_long = ctypes.c_char_p, ctypes.c_int, ctypes.c_long
        lib.df_sim_open.argtypes = [c_char_p, c_char_p, c_int]
        lib.df_sim_run.argtypes = [
            c_long,
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.c_void_p,
            c_long,
        ]
        lib.df_sim_run.restype = c_long
        lib.df_sim_column_name.restype = c_char_p
        lib.df_sim_loop_seconds.restype = ctypes.c_double
        lib.df_sim_events.restype = c_long
        lib.df_sim_outcome.restype = c_char_p
        lib.df_sim_error_code.restype = c_char_p
        lib.df_sim_error_element.restype = c_char_p
        lib.df_sim_native_id.restype = c_long
        lib.df_sim_task_name.restype = c_char_p
        lib.df_sim_task_thread.restype = c_long
        lib.df_sim_set_hold.argtypes = [c_long]
        lib.df_sim_halt.restype = c_long

    def open(self, params: Path) -> None:
        err = ctypes.create_string_buffer(256)
        if self.lib.df_sim_open(str(params).encode(), err, 256) != 0:
            raise SystemExit(err.value.decode("utf-8", "replace"))

    def columns(self) -> list[tuple[str, str]]:
        lib = self.lib
        n = lib.df_sim_columns()
        return [
            (
                lib.df_sim_column_name(i).decode("utf-8"),
                KINDS.get(lib.df_sim_column_kind(i), "REAL"),
            )
            for i in range(n)
        ]


# progress(k, t, names, values) after each chunk of CHUNK ticks: the last tick run k, its
# time t_k, the plant's channel names and values at that tick (empty without a trace).
# Set by the server's job wrapper; None: one call into C for the whole run.
ProgressHook = Callable[[int, float, list[str], list[float]], None]
# rows(names, values): the plant's channels of the ticks run, in order, a chunk of up to
# CHUNK ticks a call (values[k, j]: channel names[j] at the chunk's k-th tick), before the
# outcome is returned: a sweep's metrics without a trace (codegen/sweeps/worker.py).
RowsHook = Callable[[list[str], Any], None]
progress_hook: ProgressHook | None = None
CHUNK = 250


def _ptr(a: Any) -> Any:
    return None if a is None else a.ctypes.data_as(ctypes.c_void_p)


def _run_chunks(
    lib: Any,
    n: int,
    buf: Any,
    ev_tick: Any,
    ev_site: Any,
    ev_cap: int,
    cols: list[tuple[str, str]],
    meta: dict[str, Any],
    hook: ProgressHook | None,
) -> tuple[int, int]:
    """Ticks run (negative: the C error) and events recorded. Without a hook one call;
    with one, chunks of CHUNK (df_sim_run resumes where it stopped; each chunk's trace
    rows and events go after the previous ones): the same trace either way."""
    chunk = n if hook is None else CHUNK
    names: list[str] = list(meta["machine_channels"])
    nprog = len(cols) - len(names)
    ran = nev = 0
    while True:  # at least one call, as the single call of a run without a hook
        want = min(chunk, n - ran)
        et = None if ev_tick is None else ev_tick[nev:]
        got = lib.df_sim_run(
            want,
            None if buf is None else _ptr(buf[ran:]),
            _ptr(et),
            None if ev_site is None else _ptr(ev_site[nev:]),
            max(0, ev_cap - nev) if et is not None else 0,
        )
        if got < 0:
            return got, nev
        nev += lib.df_sim_events()
        ran += got
        if hook is not None:
            values = [] if buf is None or ran == 0 else buf[ran - 1, nprog:].tolist()
            hook(ran - 1, (ran - 1) * meta["tick"], names if values else [], values)
        if got < want or ran >= n:
            return ran, nev


def _run_rows(
    lib: Any, n: int, cols: list[tuple[str, str]], meta: dict[str, Any], rows: Any
) -> int:
    """Ticks run (negative: the C error), CHUNK ticks a call into one reused buffer, each
    chunk's plant channels handed to `rows` in order: no trace of the whole run in memory
    (df_sim_run resumes where it stopped, as in `_run_chunks`)."""
    import numpy as np

    names: list[str] = list(meta["machine_channels"])
    nprog = len(cols) - len(names)
    buf = np.zeros((min(n, CHUNK), len(cols)), dtype=np.float64)
    ran = 0
    while ran < n:
        want = min(CHUNK, n - ran)
        got = lib.df_sim_run(want, _ptr(buf), None, None, 0)
        if got < 0:
            return int(got)
        ran += got
        if got:
            rows(names, buf[:got, nprog:])
        if got < want:
            break
    return ran


def run(
    directory: Path,
    scenario_path: Path,
    trace: Path | None = None,
    ticks: int | None = None,
    measure: bool = False,
    progress: ProgressHook | None = None,
    rows: RowsHook | None = None,
) -> dict[str, Any]:
    import numpy as np

    t_start = time.perf_counter()
    meta = json.loads((directory / "program.json").read_text(encoding="utf-8"))
    scenario = _load_scenario(scenario_path)
    if abs(scenario.tick - meta["tick"]) > 1e-12:
        raise SystemExit(
            f"the scenario's tick ({scenario.tick} s) differs from the program's ({meta['tick']} s)"
        )
    lib_path = build(directory)
    params = write_plant_params(scenario, directory / "build" / f"{scenario.name}.params")
    sim = Sim(lib_path)
    sim.open(params)
    lib = sim.lib
    lib.df_sim_set_hold(scenario.hold_ticks)
    lib.df_sim_set_measure(1 if measure else 0)
    n = scenario.ticks if ticks is None else ticks
    cols = sim.columns()
    buf = np.empty((n, len(cols)), dtype=np.float64) if trace is not None else None
    if buf is not None:
        buf.fill(0.0)  # touch every page now, not inside the timed loop
    ev_cap = max(4096, 64 * n) if trace is not None else 0
    ev_tick = np.zeros(ev_cap, dtype=np.int64) if ev_cap else None
    ev_site = np.zeros(ev_cap, dtype=np.int32) if ev_cap else None

    hook = progress if progress is not None else progress_hook
    if rows is not None and trace is None and hook is None:
        ran, nev = _run_rows(lib, n, cols, meta, rows), 0
    else:
        ran, nev = _run_chunks(lib, n, buf, ev_tick, ev_site, ev_cap, cols, meta, hook)
    sim_s = lib.df_sim_loop_seconds()
    if ran < 0:
        code = INTERNAL.get(lib.df_sim_internal(), "internal")
        raise SystemExit(
            f"the run stopped with an internal error ({code}, site {lib.df_sim_internal_site()})"
        )
    out = (ctypes.c_int64 * 8)()
    code = lib.df_sim_outcome(out).decode()
    errors_table = meta["errors"]

    def describe(site: int, tick: int, via: int) -> dict[str, Any]:
        c, element, ref = errors_table[site]
        d: dict[str, Any] = {"code": c, "element": element, "tick": tick, "ref": ref}
        if via >= 0:
            el, port, _t = meta["events"][via]
            d["via"] = f"{el}.{port}"
        return d

    end_tick = int(out[7]) if out[6] else None
    if out[0]:
        event, error = "done", None
    elif out[1]:
        event, error = "error", describe(int(out[2]), int(out[3]), int(out[4]))
    elif code == "timeout" and ticks is not None:
        # the caller's own tick limit cut the run short: not an error of the program
        event, error = "stopped", None
    else:
        event = "error"
        error = {
            "code": code,
            "element": meta["name"],
            "tick": None if code == "timeout" else int(out[3]),
        }
    errors = []
    e4 = (ctypes.c_int64 * 4)()
    for i in range(lib.df_sim_nerrors()):
        lib.df_sim_error(i, e4)
        d = describe(int(e4[0]), int(e4[1]), int(e4[2]))
        d["thread"] = meta["threads"][int(e4[3])] if int(e4[3]) >= 0 else None
        errors.append(d)
    fin = (ctypes.c_double * 8)()
    lib.df_sim_final(fin)
    result: dict[str, Any] = {
        "event": event,
        "error": error,
        "ticks": int(ran),
        "object": {"x": fin[1], "y": fin[2]} if fin[0] else None,
        "fingers": fin[3],
        "actuators": [fin[4], fin[5], fin[6]],
        "max_push": fin[7],
        "sim_s": sim_s,
        "program": meta["name"],
        "mapping": meta["mapping"],
        "scenario": scenario.name,
        "end_tick": end_tick,
        "errors": errors,
        "language": "c",
    }
    halt = lib.df_sim_halt()
    if 0 <= halt < ran:
        result["safe_stop"] = safe_stop(halt, int(ran), scenario.tick)
    procs = lib.df_sim_processors()
    if procs > 1:
        result["native_thread_ids"] = {
            f"processor {p}": lib.df_sim_native_id(p) for p in range(procs)
        }
        result["task_thread_ids"] = {  # recorded by the thread that ran each task
            lib.df_sim_task_name(i).decode(): lib.df_sim_task_thread(i)
            for i in range(lib.df_sim_ntasks())
        }
    if measure:
        t3 = (ctypes.c_int64 * 3)()
        measured = {}
        for i in range(lib.df_sim_ntasks()):
            lib.df_sim_task_times(i, t3)
            measured[lib.df_sim_task_name(i).decode()] = {
                "max_ns": int(t3[0]),
                "mean_ns": (t3[1] / t3[2]) if t3[2] else 0.0,
                "releases": int(t3[2]),
            }
        result["measured"] = measured
    if rows is not None and buf is not None and ran >= 0:
        nprog = len(cols) - len(meta["machine_channels"])
        rows(list(meta["machine_channels"]), buf[:ran, nprog:])
    if trace is not None:
        assert buf is not None and ev_tick is not None and ev_site is not None
        if lib.df_sim_events_overflow():
            raise SystemExit("the run had more control-flow events than the trace buffer holds")
        save_trace(
            trace,
            meta,
            cols,
            buf[:ran],
            ev_tick[:nev],
            ev_site[:nev],
            result,
        )
    result["run_s"] = time.perf_counter() - t_start
    return clean(result)


DTYPES = {"REAL": "float64", "INTEGER": "int64", "BOOLEAN": "bool", "CHAR": "int64"}


def save_trace(
    path: Path,
    meta: dict[str, Any],
    cols: list[tuple[str, str]],
    rows: Any,
    ev_tick: Any,
    ev_site: Any,
    outcome: dict[str, Any],
) -> None:
    """The same arrays as the Python back end's Recorder: `t`, the plant's channels, the
    program's channels with their kinds' dtypes, `events.tick`, `events.site`, `meta`."""
    import numpy as np

    n = len(rows)
    nprog = len(cols) - len(meta["machine_channels"])
    arrays: dict[str, Any] = {"t": np.arange(n, dtype=np.float64) * meta["tick"]}
    for j, name in enumerate(meta["machine_channels"]):
        arrays[name] = rows[:, nprog + j].copy()
    kinds: dict[str, str] = {}
    for j, (name, kind) in enumerate(cols[:nprog]):
        arrays[name] = rows[:, j].astype(DTYPES.get(kind, "float64"))
        kinds[name] = kind
    arrays["events.tick"] = np.asarray(ev_tick, dtype=np.int64).copy()
    arrays["events.site"] = np.asarray(ev_site, dtype=np.int64).copy()
    m = {
        "program": meta["name"],
        "mapping": meta["mapping"],
        "tick": meta["tick"],
        "kinds": kinds,
        "machine_channels": meta["machine_channels"],
        "events": [f"{el}.{port}" for el, port, _t in meta["events"]],
        "errors_sites": meta["errors"],
        "states": meta["states"],
        "errors": outcome["errors"],
        "outcome": outcome,
    }
    arrays["meta"] = np.array(json.dumps(clean(m)))
    np.savez_compressed(path, **arrays)


def main(argv: list[str] | None = None) -> int:
    return runner_main(
        argv,
        prog="python -m dualflow_c.runner",
        description=__doc__.split("\n")[0],
        program="program.c",
        default=Path(__file__).resolve().parent.parent / "program.c",
        run=lambda program, *rest: run(program.resolve().parent, *rest),
    )


if __name__ == "__main__":
    sys.exit(main())
