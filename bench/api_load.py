"""API load benchmark (not a test): a real `dualflow serve` process on a temporary SQLite
database, measured from outside over HTTP.

    .venv/bin/python bench/api_load.py [--blocks 100000] [--small 2000]
                                       [--batches 1000 10000] [--writers 8]
                                       [--storm-s 10] [--generates 20] [--quick] [--json]

Before the server starts, two generated programs (bench/_big.py) are stored in its
database through the storage interface: `Big` (--blocks data-flow blocks) and `Small`
(--small blocks); PickAndPlace is seeded from examples/ as usual. Then, in order:

1. batches: one `POST …/operations` of N operations (set_box, update_variable, rename
   on variables in turn) on Small, for each N of --batches: time and time per operation
   (the ratio of the two per-operation costs is 1.0 when the cost is linear);
2. edits on Big, one operation each (set_box and update_variable in turn), answered as a
   diff (`answer: "diff"`, docs/api.md "Large documents"): the first, which reads the
   document into the server's cache, then --big-edits more: their times (median, max)
   against the target, their answers' size and the server's RSS after them;
3. `GET …/Big/drawing.svg`: time and size, or the refusal (status, rule);
4. write storm: --writers threads each reading the latest revision of PickAndPlace and
   committing one edit on it (set_box) for --storm-s seconds, 409 answers retried:
   accepted edits per second, and the 409/429/503 answers;
5. `GET /api/programs` latency (p50, p95, against an idle baseline measured first) while
   --generates `POST …/PickAndPlace/generate` and a batch of max(--batches) operations
   on Small run beside it; their statuses (429/503 counted: the server may refuse work
   it has no room for);
6. the server's peak RSS (VmHWM in /proc/PID/status), also after each step (`hwm_mb`),
   and the load average.

Prints the figures, then with --json the figures as one JSON line. --quick: small sizes
(tests/test_bench_smoke.py). Every request has a --timeout (s); one that times out is
reported as such.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from _big import big_program, edit_batch  # noqa: E402

from blocks import dumps  # noqa: E402
from server.storage import NewRevision, SqliteStorage  # noqa: E402

TARGET_EDIT_S = 0.2
TARGET_P95_S = 0.1
TARGET_RSS_MB = 600


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rss_mb(pid: int, field: str = "VmHWM") -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


class Server:
    """`python -m server.cli_serve serve` on a free port and `db`, until `stop`."""

    def __init__(self, db: Path, env: dict[str, str]) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = open(db.with_suffix(".log"), "w")  # noqa: SIM115 - closed in stop
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "server.cli_serve",
                "serve",
                "--port",
                str(self.port),
                "--view3d-port",
                "0",
                "--db",
                str(db),
            ],
            cwd=ROOT,
            env={**os.environ, **env},
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise SystemExit(f"the server exited: see {self.log.name}")
            try:
                if httpx.get(self.url + "/api/programs", timeout=5).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.3)
        self.stop()
        raise SystemExit("the server did not answer within 120 s")

    def peak_rss_mb(self) -> float:
        return rss_mb(self.proc.pid)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


def timed(client: httpx.Client, method: str, url: str, **kw: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    try:
        r = client.request(method, url, **kw)
    except httpx.TimeoutException:
        return {"status": "timeout", "s": time.perf_counter() - t0, "bytes": 0}
    out: dict[str, Any] = {"status": r.status_code, "s": time.perf_counter() - t0}
    out["bytes"] = len(r.content)
    if r.status_code >= 400:
        try:
            err = r.json()["error"]
            out["code"], out["rule"] = err.get("code"), err.get("rule")
            out["message"] = err.get("message", "")[:300]
        except (ValueError, KeyError, TypeError):
            out["message"] = r.text[:300]
    else:
        out["json"] = r.json() if "json" in r.headers.get("content-type", "") else None
    return out


def latest(client: httpx.Client, name: str) -> int:
    revs = client.get(f"/api/programs/{name}/revisions").json()
    return int(revs[-1]["revision"])


def batch(
    client: httpx.Client, name: str, ops: list[dict[str, Any]], **extra: Any
) -> dict[str, Any]:
    body = {"base_revision": latest(client, name), "operations": ops, "author": "bench", **extra}
    out = timed(client, "POST", f"/api/programs/{name}/operations", json=body)
    out["diagnostics_status"] = (out.pop("json", None) or {}).get("diagnostics_status")
    out["ops"] = len(ops)
    out["per_op_ms"] = out["s"] / len(ops) * 1e3
    return out


def storm(url: str, writers: int, seconds: float, timeout: float) -> dict[str, Any]:
    counts: dict[str, int] = {}
    lock = threading.Lock()
    stop_at = time.monotonic() + seconds

    def writer(k: int) -> None:
        with httpx.Client(base_url=url, timeout=timeout) as c:
            i = 0
            while time.monotonic() < stop_at:
                i += 1
                try:
                    base = latest(c, "PickAndPlace")
                    doc = c.get("/api/programs/PickAndPlace").json()["document"]
                    view = doc["body"]["dataflow"]["id"]
                    element = doc["body"]["dataflow"]["nodes"][k % 3]["id"]
                    op = {
                        "op": "set_box",
                        "view": view,
                        "element": element,
                        "box": {"x": float(i), "y": float(k)},
                    }
                    r = c.post(
                        "/api/programs/PickAndPlace/operations",
                        json={"base_revision": base, "operations": [op], "author": f"w{k}"},
                    )
                    key = str(r.status_code)
                except httpx.TimeoutException:
                    key = "timeout"
                with lock:
                    counts[key] = counts.get(key, 0) + 1

    t0 = time.perf_counter()
    with ThreadPoolExecutor(writers) as pool:
        list(pool.map(writer, range(writers)))
    elapsed = time.perf_counter() - t0
    accepted = counts.get("200", 0)
    return {
        "writers": writers,
        "s": elapsed,
        "accepted": accepted,
        "edits_per_s": accepted / elapsed,
        "answers": counts,
    }


def percentile(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, round(q * (len(xs) - 1)))]


def reads_beside(
    url: str, generates: int, batch_ops: list[dict[str, Any]], timeout: float, idle_s: float
) -> dict[str, Any]:
    def sample(stop: threading.Event | None, seconds: float) -> list[float]:
        times: list[float] = []
        end = time.monotonic() + seconds
        with httpx.Client(base_url=url, timeout=timeout) as c:
            while (stop is None and time.monotonic() < end) or (stop and not stop.is_set()):
                t0 = time.perf_counter()
                try:
                    c.get("/api/programs")
                    times.append(time.perf_counter() - t0)
                except httpx.TimeoutException:
                    times.append(timeout)
                time.sleep(0.02)
        return times

    idle = sample(None, idle_s)
    statuses: dict[str, int] = {}
    lock = threading.Lock()

    def generate(_: int) -> None:
        with httpx.Client(base_url=url, timeout=timeout) as c:
            r = timed(
                c,
                "POST",
                "/api/programs/PickAndPlace/generate",
                json={"language": "python", "mapping": "sequential"},
            )
            with lock:
                statuses[str(r["status"])] = statuses.get(str(r["status"]), 0) + 1

    batch_result: dict[str, Any] = {}

    def run_batch() -> None:
        with httpx.Client(base_url=url, timeout=timeout) as c:
            batch_result.update(batch(c, "Small", batch_ops))

    stop = threading.Event()
    with ThreadPoolExecutor(1) as reader, ThreadPoolExecutor(generates + 1) as work:
        busy = reader.submit(sample, stop, 0)
        jobs = [work.submit(generate, k) for k in range(generates)]
        jobs.append(work.submit(run_batch))
        t0 = time.perf_counter()
        for j in jobs:
            j.result()
        busy_s = time.perf_counter() - t0
        stop.set()
        loaded = busy.result()
    return {
        "idle": {"n": len(idle), "p50_s": percentile(idle, 0.5), "p95_s": percentile(idle, 0.95)},
        "loaded": {
            "n": len(loaded),
            "p50_s": percentile(loaded, 0.5),
            "p95_s": percentile(loaded, 0.95),
            "max_s": max(loaded, default=float("nan")),
        },
        "work_s": busy_s,
        "generate_answers": statuses,
        "batch": {k: v for k, v in batch_result.items() if k != "message"}
        | ({"message": batch_result["message"]} if "message" in batch_result else {}),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--small", type=int, default=2_000)
    ap.add_argument("--batches", type=int, nargs="+", default=[1_000, 10_000])
    ap.add_argument("--writers", type=int, default=8)
    ap.add_argument("--storm-s", type=float, default=10.0)
    ap.add_argument("--generates", type=int, default=20)
    ap.add_argument("--big-edits", type=int, default=10, help="edits on Big after the first")
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--quick", action="store_true", help="small sizes (the smoke test)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.blocks, args.small, args.batches = 200, 40, [20, 60]
        args.writers, args.storm_s, args.generates, args.big_edits = 2, 1.0, 2, 2

    report: dict[str, Any] = {"load_average_start": load_average(), "quick": args.quick}
    with tempfile.TemporaryDirectory(prefix="dualflow-bench-") as tmp:
        db = Path(tmp) / "bench.db"
        t0 = time.perf_counter()
        big, small = big_program(args.blocks, "Big"), big_program(args.small, "Small")
        big_text = dumps(big)
        store = SqliteStorage(db)
        store.create("program", "Big", NewRevision(big_text, "import", author="bench"))
        store.create("program", "Small", NewRevision(dumps(small), "import", author="bench"))
        store.close()
        report["setup"] = {
            "blocks": args.blocks,
            "big_json_bytes": len(big_text),
            "small_blocks": args.small,
            "s": time.perf_counter() - t0,
        }
        print(
            f"programs stored: Big {args.blocks} blocks ({len(big_text) / 1e6:.1f} MB"
            f" of JSON), Small {args.small} blocks ({report['setup']['s']:.1f} s)",
            flush=True,
        )
        server = Server(db, {"DUALFLOW_EXAMPLES": str(ROOT / "examples")})
        start_hwm = server.peak_rss_mb()
        try:
            with httpx.Client(base_url=server.url, timeout=args.timeout) as c:
                # 1. batches
                rows = []
                for n in args.batches:
                    r = batch(c, "Small", edit_batch(small, n, salt=n))
                    rows.append(r)
                    print(
                        f"batch of {n} ops on {args.small} blocks: {r['status']}"
                        f" in {r['s']:.2f} s ({r['per_op_ms']:.2f} ms/op)",
                        flush=True,
                    )
                first = rows[0]["per_op_ms"]
                for r in rows:
                    r["growth"] = r["per_op_ms"] / first
                report["batches"] = rows
                report["hwm_mb"] = {"start": start_hwm, "batches": server.peak_rss_mb()}
                # 2. edits on Big, answered as diffs: the first reads it into the cache
                df = big.body.dataflow
                edits = []
                for k in range(1 + args.big_edits):
                    node = df.nodes[(2 * k + 1) % len(df.nodes)].id
                    op: dict[str, Any] = (
                        {"op": "set_box", "view": df.id, "element": node, "box": {"x": k, "y": 2.0}}
                        if k % 2 == 0
                        else {"op": "update_variable", "view": df.id, "node": node, "initial": k}
                    )
                    edits.append(batch(c, "Big", [op], answer="diff"))
                    if k == 0:
                        report["hwm_mb"]["first_big_edit"] = server.peak_rss_mb()
                report["hwm_mb"]["big_edits"] = server.peak_rss_mb()
                warm = sorted(e["s"] for e in edits[1:]) or [edits[0]["s"]]
                report["big_edit"] = {
                    "first": edits[0],
                    "warm_median_s": warm[len(warm) // 2],
                    "warm_max_s": warm[-1],
                    "statuses": [e["status"] for e in edits],
                    "answer_bytes": max(e["bytes"] for e in edits),
                    "diagnostics_status": edits[-1]["diagnostics_status"],
                    "rss_after_mb": rss_mb(server.proc.pid, "VmRSS"),
                }
                be = report["big_edit"]
                print(
                    f"edits on {args.blocks} blocks (one operation, answered as a diff):"
                    f" first {edits[0]['s']:.2f} s (reads it into the cache), then"
                    f" {args.big_edits} more: median {be['warm_median_s'] * 1e3:.0f} ms, max"
                    f" {be['warm_max_s'] * 1e3:.0f} ms (target <= {TARGET_EDIT_S * 1e3:.0f} ms);"
                    f" statuses {sorted(set(be['statuses']))}, answers <= {be['answer_bytes']}"
                    f" B, diagnostics {be['diagnostics_status']}; server RSS"
                    f" {be['rss_after_mb']:.0f} MB",
                    flush=True,
                )
                # 3. drawing.svg of Big
                r = timed(c, "GET", "/api/programs/Big/drawing.svg")
                r.pop("json", None)
                report["big_drawing"] = r
                report["hwm_mb"]["drawing"] = server.peak_rss_mb()
                what = (
                    f"refused {r['status']} {r.get('code')} (rule {r.get('rule')})"
                    if r["status"] != 200
                    else f"{r['bytes'] / 1e6:.1f} MB"
                )
                print(f"drawing.svg of {args.blocks} blocks: {what} in {r['s']:.2f} s", flush=True)
            # 4. write storm
            s = storm(server.url, args.writers, args.storm_s, args.timeout)
            report["storm"] = s
            report["hwm_mb"]["storm"] = server.peak_rss_mb()
            print(
                f"write storm, {s['writers']} writers: {s['edits_per_s']:.1f} accepted"
                f" edits/s, answers {s['answers']}",
                flush=True,
            )
            # 5. reads beside generate + batch
            b = reads_beside(
                server.url,
                args.generates,
                edit_batch(small, max(args.batches), salt=7),
                args.timeout,
                idle_s=min(5.0, args.storm_s),
            )
            report["reads"] = b
            print(
                f"GET /api/programs idle p50 {b['idle']['p50_s'] * 1e3:.1f} ms,"
                f" p95 {b['idle']['p95_s'] * 1e3:.1f} ms; beside {args.generates} generates"
                f" and a {max(args.batches)}-op batch: p50 {b['loaded']['p50_s'] * 1e3:.1f}"
                f" ms, p95 {b['loaded']['p95_s'] * 1e3:.1f} ms (ratio p95"
                f" {b['loaded']['p95_s'] / b['idle']['p95_s']:.1f}; target <="
                f" {TARGET_P95_S * 1e3:.0f} ms); generate answers {b['generate_answers']},"
                f" batch {b['batch'].get('status')} in {b['batch'].get('s', 0):.1f} s",
                flush=True,
            )
            report["peak_rss_mb"] = server.peak_rss_mb()
            report["hwm_mb"]["reads_beside"] = report["peak_rss_mb"]
        finally:
            server.stop()
    report["load_average_end"] = load_average()
    refused = sum(
        n
        for answers in (report["storm"]["answers"], report["reads"]["generate_answers"])
        for k, n in answers.items()
        if k in ("429", "503")
    )
    report["refused_429_503"] = refused
    print(
        f"server peak RSS {report['peak_rss_mb']:.0f} MB (target <= {TARGET_RSS_MB} MB);"
        f" 429/503 answers: {refused}; load average {report['load_average_start']} ->"
        f" {report['load_average_end']}; peak RSS after each step (MB): {report['hwm_mb']}",
        flush=True,
    )
    if args.json:
        print(json.dumps(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
