"""Check + generate benchmark (not a test): generated programs of 1,000 to 20,000
function instances, from the document to the generated files in memory, and the editor's
live check of a 2,000-block program over HTTP.

    .venv/bin/python bench/check_generate.py [--sizes 1000 5000 10000 20000] [--lang python]
                                             [--repeat 1] [--timeout 600]
                                             [--check-blocks 2000] [--json]

Each program is a chain of N expression evaluators `E_k: y := x + 1.0` with a variable
between each pair (e_k.y → v_k → e_k+1.x, a constant into e_0), run one after the other
by the control flow (start → a_0 → … → a_N-1 → terminal done): N instances, 2N + 1
data-flow nodes, N + 2 control-flow nodes. The documents are built directly as models
(parsing them is not timed). Timed: `codegen.compile_program` — the checker and every
pass down to the back end's files (nothing is written to disk); the best of --repeat,
wall-clock and the process's CPU time (the CPU time is the steadier figure on a loaded
machine).

Each size runs in its own child process, stopped after --timeout seconds (reported as
"did not finish" with the time it had run, the child's start-up included). Prints per
size the total, the checker's share, the CPU time, time per instance, the growth ratio
(time per instance against the smallest size: 1.0 is linear; > 1 is worse than linear)
and the load average when the size ran, against the targets: 10,000 instances under
3 s, growth no worse than linear.

--check-blocks N (0: skip): the program of N data-flow blocks of bench/_big.py (the one
bench/editor_bench.py draws) stored in a temporary database of a real `dualflow serve`
process, and `GET /api/programs/Big/check` timed over HTTP, the median of 3 after one
warm-up request.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from blocks import loads  # noqa: E402
from codegen import compile_program  # noqa: E402

TARGET_10K_S = 3.0
TARGET_N = 10_000


def program(n: int) -> dict[str, Any]:
    """A chain of n expression-evaluator instances (see the module doc)."""
    nodes: list[dict[str, Any]] = []
    conns: list[dict[str, Any]] = []
    flow_nodes: list[dict[str, Any]] = [{"id": "s1", "kind": "start"}]
    flows: list[dict[str, Any]] = []
    for k in range(n):
        e, v = f"e{k}", f"v{k}"
        nodes.append(
            {
                "id": e,
                "kind": "instance",
                "name": f"E{k}",
                "function": "std.Expr",
                "generic": {
                    "inputs": [{"id": f"gx{k}", "name": "x", "type": "REAL"}],
                    "outputs": [
                        {
                            "port": {"id": f"gy{k}", "name": "y", "type": "REAL"},
                            "formula": "x + 1.0",
                        }
                    ],
                },
            }
        )
        nodes.append({"id": v, "kind": "variable", "name": f"v{k}", "type": "REAL"})
        conns.append({"id": f"c{k}", "source": {"node": e, "path": ["y"]}, "sinks": [{"node": v}]})
        if k + 1 < n:
            conns.append(
                {
                    "id": f"d{k}",
                    "source": {"node": v},
                    "sinks": [{"node": f"e{k + 1}", "path": ["x"]}],
                }
            )
        flow_nodes.append({"id": f"a{k}", "kind": "action", "instances": [e]})
        prev = ("s1", "out") if k == 0 else (f"a{k - 1}", "done")
        flows.append(
            {"id": f"f{k}", "source": {"node": prev[0], "port": prev[1]}, "target": f"a{k}"}
        )
    nodes.append({"id": "k0", "kind": "constant", "type": "REAL", "value": 0.0})
    conns.append({"id": "ck", "source": {"node": "k0"}, "sinks": [{"node": "e0", "path": ["x"]}]})
    flow_nodes.append({"id": "t1", "kind": "terminal", "event": "done"})
    flows.append({"id": "fend", "source": {"node": f"a{n - 1}", "port": "done"}, "target": "t1"})
    return {
        "format": "dualflow",
        "format_version": 1,
        "kind": "program",
        "id": "doc",
        "name": f"Chain{n}",
        "next_id": 1,
        "imports": [{"library": "std", "version": "1.0"}],
        "body": {
            "dataflow": {"id": "df", "nodes": nodes, "connections": conns},
            "controlflow": {"id": "cf", "nodes": flow_nodes, "connections": flows, "uses": []},
        },
        "layout": {},
    }


def measure(n: int, lang: str, repeat: int) -> dict[str, Any]:
    doc = loads(json.dumps(program(n)))
    best: dict[str, Any] | None = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        compiled = compile_program(doc, language=lang, mapping="sequential")
        total, cpu = time.perf_counter() - t0, time.process_time() - c0
        if best is None or total < best["total_s"]:
            passes = dict(compiled.timings)
            best = {
                "instances": n,
                "total_s": total,
                "cpu_s": cpu,
                "load_average": load_average(),
                "check_s": passes.get("doc2doc", 0.0),
                "passes_s": passes,
                "files": len(compiled.files),
                "bytes": sum(len(t) for t in compiled.files.values()),
            }
    assert best is not None
    best["per_instance_us"] = best["total_s"] / n * 1e6
    return best


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def server_check(blocks: int, timeout: float) -> dict[str, Any]:
    """`GET /api/programs/Big/check` on a real server holding bench/_big.py's program."""
    import httpx
    from _big import big_program
    from api_load import Server

    from blocks import dumps
    from server.storage import NewRevision, SqliteStorage

    with tempfile.TemporaryDirectory(prefix="dualflow-bench-") as tmp:
        db = Path(tmp) / "bench.db"
        store = SqliteStorage(db)
        store.create(
            "program", "Big", NewRevision(dumps(big_program(blocks)), "import", author="bench")
        )
        store.close()
        server = Server(db, {"DUALFLOW_EXAMPLES": str(ROOT / "examples")})
        try:
            with httpx.Client(base_url=server.url, timeout=timeout) as c:
                times, diagnostics = [], 0
                for k in range(4):
                    t0 = time.perf_counter()
                    r = c.get("/api/programs/Big/check")
                    r.raise_for_status()
                    if k:  # the first request warms the server up (imports, caches)
                        times.append(time.perf_counter() - t0)
                    diagnostics = len(r.json()["diagnostics"])
        finally:
            server.stop()
    return {
        "blocks": blocks,
        "median_s": statistics.median(times),
        "runs_s": times,
        "diagnostics": diagnostics,
        "load_average": load_average(),
    }


def in_child(n: int, lang: str, repeat: int, timeout: float) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--one", str(n), "--lang", lang, "--repeat", str(repeat)]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True)
    except subprocess.TimeoutExpired:
        ran = time.perf_counter() - t0
        return {"instances": n, "unfinished": True, "total_s": ran, "timeout_s": timeout}
    except subprocess.CalledProcessError as exc:
        raise SystemExit(f"size {n} failed:\n{exc.stderr[-3000:]}") from exc
    row: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 5000, 10000, 20000])
    ap.add_argument("--lang", default="python")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=600.0, help="per size (s)")
    ap.add_argument(
        "--check-blocks", type=int, default=2000, help="GET …/check of this program (0: skip)"
    )
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON line")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)  # the child: one size
    args = ap.parse_args(argv)
    if args.one is not None:
        print(json.dumps(measure(args.one, args.lang, args.repeat)))
        return 0
    rows = [in_child(n, args.lang, args.repeat, args.timeout) for n in sorted(args.sizes)]
    base = rows[0].get("per_instance_us")
    print(f"check + generate ({args.lang}, mapping sequential), best of {args.repeat}")
    print(
        f"{'instances':>10} {'total s':>9} {'check s':>9} {'cpu s':>9} {'µs/inst':>9} "
        f"{'growth':>7}  load average (1, 5, 15 min)"
    )
    for r in rows:
        if r.get("unfinished"):
            lower = r["total_s"] / r["instances"] * 1e6
            r["growth_at_least"] = lower / base if base else None
            print(
                f"{r['instances']:>10,}  did not finish in {r['timeout_s']:g} s "
                f"(≥ {lower:.0f} µs/inst, growth ≥ {r['growth_at_least']:.2f})"
            )
            continue
        r["growth"] = r["per_instance_us"] / base if base else None
        load = ", ".join(f"{x:g}" for x in r["load_average"])
        print(
            f"{r['instances']:>10,} {r['total_s']:>9.3f} {r['check_s']:>9.3f} "
            f"{r['cpu_s']:>9.3f} {r['per_instance_us']:>9.1f} {r['growth']:>7.2f}  {load}"
        )
    big = rows[-1]
    at = next((r for r in rows if r["instances"] == TARGET_N), None)
    if at is None:
        print(
            f"target: {TARGET_N:,} instances under {TARGET_10K_S:g} s: not measured (no size "
            f"{TARGET_N})"
        )
    else:
        verdict = "met" if not at.get("unfinished") and at["total_s"] < TARGET_10K_S else "NOT met"
        shown = (">" if at.get("unfinished") else "") + f"{at['total_s']:.2f} s"
        print(
            f"target: {TARGET_N:,} instances under {TARGET_10K_S:g} s: {verdict} "
            f"({shown}, {at['total_s'] / TARGET_10K_S:.2f}x the target)"
        )
    big["growth"] = big.get("growth") or big.get("growth_at_least")
    linear = all((r.get("growth") or 0.0) <= 1.25 for r in rows)
    print(
        "target: growth no worse than linear (time per instance ≤ 1.25x the smallest's): "
        + ("met" if linear else "NOT met")
        + f" (largest/smallest time per instance {big['growth']:.2f})"
    )
    report: dict[str, Any] = {"lang": args.lang, "rows": rows}
    if args.check_blocks > 0:
        chk = server_check(args.check_blocks, args.timeout)
        report["server_check"] = chk
        print(
            f"GET …/check of the {args.check_blocks:,}-block program (bench/_big.py): "
            f"{chk['median_s']:.3f} s (median of 3; {chk['diagnostics']} diagnostics; "
            f"load average {', '.join(f'{x:g}' for x in chk['load_average'])})"
        )
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
