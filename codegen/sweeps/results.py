"""A sweep's results (docs/sweeps.md "Results"): the table (a row per run, Parquet via
pyarrow or CSV without it), the summary (success rate, worst cases, first failing value
per axis) and the success map (PNG and SVG, matplotlib): the outcome over two axes, a
colour per event and error, the boundary between `done` and the rest marked."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from .spec import Sweep, axis_label

# The columns of a row besides the axes, in order (worker.outcome_row).
TIMING = ("sim_s", "wall_s")  # measured, so not the same in two runs of one sweep


def outcome_key(row: dict[str, Any]) -> str:
    """The class a run falls in on the map: `done`, or the error's code."""
    if row["event"] == "done":
        return "done"
    return str(row.get("error_code") or row["event"])


def columns(sweep: Sweep, rows: list[dict[str, Any]]) -> list[str]:
    first = ["index", *(f"axis:{a.path}" for a in sweep.axes)]
    rest = [k for k in (rows[0] if rows else {}) if k not in first]
    return first + rest


def write_table(
    sweep: Sweep, rows: list[dict[str, Any]], out: Path, *, parquet: bool | None = None
) -> Path:
    """`out/results.parquet` (pyarrow) or `out/results.csv`; its path. `parquet=None`:
    Parquet when pyarrow is installed."""
    cols = columns(sweep, rows)
    if parquet is None:
        try:
            import pyarrow  # noqa: F401

            parquet = True
        except ImportError:
            parquet = False
    if parquet:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({c: [r.get(c) for r in rows] for c in cols})
        path = out / "results.parquet"
        pq.write_table(table, path)
        return path
    path = out / "results.csv"
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({c: "" if r.get(c) is None else r.get(c) for c in cols})
    return path


def read_table(path: Path) -> list[dict[str, Any]]:
    """The rows of a results file (Parquet or CSV; CSV values as text)."""
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return list(pq.read_table(path).to_pylist())
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


def summary(sweep: Sweep, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, counts per outcome, the worst cases, and per axis the first value
    (from the axis's base, i.e. the value nearest the middle of its range, outwards) at
    which some run fails."""
    n = len(rows)
    ok = [r for r in rows if r["event"] == "done"]
    counts: dict[str, int] = {}
    for r in rows:
        counts[outcome_key(r)] = counts.get(outcome_key(r), 0) + 1

    def worst(key: str) -> dict[str, Any] | None:
        have = [r for r in rows if isinstance(r.get(key), int | float)]
        if not have:
            return None
        r = max(have, key=lambda r: r[key])
        return {"value": r[key], "index": r["index"]}

    first_fail: dict[str, dict[str, float | None]] = {}
    # along each axis, the other axes at their values nearest the middle of their ranges
    # (a grid's centre line); a random sweep: over all runs
    mids: dict[str, float] = {}
    for a in sweep.axes:
        vals = sorted({r[f"axis:{a.path}"] for r in rows})
        if vals:
            m = 0.5 * (vals[0] + vals[-1])
            mids[a.path] = min(vals, key=lambda v: (abs(v - m), v))
    for a in sweep.axes:
        col = f"axis:{a.path}"
        line = rows
        if sweep.samples is None:
            line = [
                r
                for r in rows
                if all(r[f"axis:{b.path}"] == mids[b.path] for b in sweep.axes if b is not a)
            ]
        vals = sorted({r[col] for r in line})
        if not vals:
            continue
        mid = mids[a.path]
        failing = {r[col] for r in line if r["event"] != "done"}
        below = [v for v in vals if v <= mid and v in failing]
        above = [v for v in vals if v >= mid and v in failing]
        first_fail[a.path] = {
            "low": max(below) if below else None,
            "high": min(above) if above else None,
        }
    return {
        "runs": n,
        "done": len(ok),
        "success_rate": len(ok) / n if n else 0.0,
        "outcomes": dict(sorted(counts.items())),
        "worst": {
            k: worst(k)
            for k in ("max_push", "max_force_x", "max_force_y", "overshoot_x", "overshoot_y")
        },
        "first_failing": first_fail,
    }


def summary_text(sweep: Sweep, s: dict[str, Any]) -> str:
    lines = [
        f"runs {s['runs']}, done {s['done']} ({100 * s['success_rate']:.1f} %)",
        "outcomes: " + ", ".join(f"{k} {v}" for k, v in s["outcomes"].items()),
    ]
    for k, w in s["worst"].items():
        if w is not None:
            lines.append(f"worst {k}: {w['value']:.6g} (run {w['index']})")
    for a in sweep.axes:
        f = s["first_failing"].get(a.path)
        if f is not None:
            low = "none" if f["low"] is None else f"{f['low']:.6g}"
            high = "none" if f["high"] is None else f"{f['high']:.6g}"
            lines.append(f"first failing {axis_label(a)}: below {low}, above {high}")
    return "\n".join(lines) + "\n"


COLOURS = ["#2e7d32", "#c62828", "#ef6c00", "#6a1b9a", "#1565c0", "#795548", "#00838f"]


def map_axes(sweep: Sweep) -> tuple[str, str | None]:
    paths = [a.path for a in sweep.axes]
    x = sweep.map.x or paths[0]
    y = sweep.map.y or (next((p for p in paths if p != x), None))
    return x, y


def success_map(sweep: Sweep, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """`out/success_map.png` and `.svg`: one marker per run at its two axis values,
    coloured by outcome, with the boundary (a line between every two neighbouring grid
    points of which one is `done` and the other not) drawn over it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xp, yp = map_axes(sweep)
    labels = {a.path: axis_label(a) for a in sweep.axes}
    xs = [float(r[f"axis:{xp}"]) for r in rows]
    ys = [float(r[f"axis:{yp}"]) if yp else 0.0 for r in rows]
    keys = [outcome_key(r) for r in rows]
    order = ["done", *sorted({k for k in keys if k != "done"})]
    colour = {k: COLOURS[i % len(COLOURS)] for i, k in enumerate(order)}
    fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=100)
    for k in order:
        pts = [(x, y) for x, y, kk in zip(xs, ys, keys, strict=True) if kk == k]
        if pts:
            ax.scatter(
                [p[0] for p in pts],
                [p[1] for p in pts],
                s=90,
                c=colour[k],
                marker="s",
                label=f"{k} ({len(pts)})",
                edgecolors="none",
            )
    # the boundary: between neighbours on the grid of distinct values
    ux, uy = sorted(set(xs)), sorted(set(ys))
    grid = {(x, y): k == "done" for x, y, k in zip(xs, ys, keys, strict=True)}
    if len(ux) * len(uy) == len(grid) and sweep.samples is None:
        segs = []
        for i, x in enumerate(ux):
            for j, y in enumerate(uy):
                if i + 1 < len(ux) and grid[(x, y)] != grid[(ux[i + 1], y)]:
                    mx = 0.5 * (x + ux[i + 1])
                    y0 = y - 0.5 * (uy[j] - uy[j - 1]) if j > 0 else y - _half(uy, 0)
                    y1 = y + 0.5 * (uy[j + 1] - y) if j + 1 < len(uy) else y + _half(uy, j)
                    segs.append(((mx, mx), (y0, y1)))
                if j + 1 < len(uy) and grid[(x, y)] != grid[(x, uy[j + 1])]:
                    my = 0.5 * (y + uy[j + 1])
                    x0 = x - 0.5 * (x - ux[i - 1]) if i > 0 else x - _half(ux, 0)
                    x1 = x + 0.5 * (ux[i + 1] - x) if i + 1 < len(ux) else x + _half(ux, i)
                    segs.append(((x0, x1), (my, my)))
        for n, (sx, sy) in enumerate(segs):
            ax.plot(sx, sy, color="black", lw=2.0, label="boundary" if n == 0 else None)
    ax.set_xlabel(labels.get(xp, xp))
    ax.set_ylabel(labels.get(yp, yp) if yp else "")
    ax.set_title(f"{sweep.name}: {sum(k == 'done' for k in keys)} of {len(keys)} done")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    paths = [out / "success_map.png", out / "success_map.svg"]
    fig.savefig(paths[0])
    fig.savefig(paths[1], metadata={"Date": None})
    plt.close(fig)
    return paths


def _half(vals: list[float], i: int) -> float:
    if len(vals) < 2:
        return 0.5
    d = vals[1] - vals[0] if i == 0 else vals[-1] - vals[-2]
    return 0.5 * d


def write_all(
    sweep: Sweep,
    rows: list[dict[str, Any]],
    meta: dict[str, Any],
    out: Path,
    *,
    parquet: bool | None = None,
) -> dict[str, Any]:
    """The table, the summary (JSON and text), the map and `meta.json` into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    table = write_table(sweep, rows, out, parquet=parquet)
    s = summary(sweep, rows)
    (out / "summary.json").write_text(json.dumps(_finite(s), indent=2) + "\n", encoding="utf-8")
    (out / "summary.txt").write_text(summary_text(sweep, s), encoding="utf-8")
    maps = success_map(sweep, rows, out) if rows else []
    (out / "meta.json").write_text(json.dumps(_finite(meta), indent=2) + "\n", encoding="utf-8")
    return {"table": str(table), "maps": [str(p) for p in maps], "summary": s}


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    return v
