"""The write storm of issue 16 on each database: two `dualflow serve` processes on one
database, 4 writers on each (8 in all) adding one variable per operation to one program,
retrying on 409, an editor's event stream on each process; then every check of
tests/stormlib.py (nothing acknowledged lost, gap-free revisions, every change streamed
once and in order on both processes). Prints the throughput (accepted operations per
second) and the 409 count per database (docs/performance.md, "Write storm on two
processes").

    .venv/bin/python bench/write_storm_db.py [--ops 500] [--db sqlite|postgresql|both]
                                             [--kill] [--pg-url postgresql://…] [--json]

Without --pg-url a throwaway PostgreSQL cluster is started (tests/pglib.py, with fsync and
synchronous commit on, as in production) and removed.
--ops is per writer: 500, the default, is the issue's acceptance (4000 operations).
--kill adds the acceptance's second storm on the same two processes: A gets SIGKILL once
half the operations were acknowledged; nothing acknowledged may be lost and B's writers
must all finish. A violated check ends the command with a traceback (exit status 1).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from stormlib import start_servers, storm, verify  # noqa: E402

WRITERS_EACH = 4


def run_one(db: str | Path, logs: Path, ops: int, *, kill: bool) -> dict[str, Any]:
    """The storm on two fresh processes; with `kill`, a second storm on the same two in
    which A gets SIGKILL half-way. Every check of tests/stormlib.py raises on a violation."""
    servers = start_servers(db, logs)
    load = [os.getloadavg()[0]]
    try:
        result = storm(servers, WRITERS_EACH, ops, program="Storm")
        load.append(os.getloadavg()[0])
        expected = 2 * WRITERS_EACH * ops
        if len(result.acked) != expected or result.unacked:
            raise AssertionError(f"{len(result.acked)} of {expected} acknowledged")
        final = verify(result, servers["B"].url)
        if final != result.start_revision + expected:
            raise AssertionError(f"final revision {final}, expected {expected} after the start")
        out: dict[str, Any] = {
            "operations": len(result.acked),
            "stale_409": result.stale,
            "seconds": round(result.elapsed_s, 2),
            "accepted_per_s": round(result.ops_per_s, 1),
            "final_revision": final,
            "events_per_process": {k: len(s.events) for k, s in result.subscribers.items()},
            "load_average": [round(x, 1) for x in load],
        }
        if kill:
            half = WRITERS_EACH * ops
            killed = storm(servers, WRITERS_EACH, ops, program="Killed", kill=("A", half))
            if servers["A"].proc.returncode != -9:
                raise AssertionError("A was not killed")
            on_b = [n for n, _ in killed.acked.values() if int(n[1:].split("_")[0]) >= 4]
            if len(on_b) != WRITERS_EACH * ops:
                raise AssertionError(f"B acknowledged {len(on_b)} of {WRITERS_EACH * ops}")
            verify(killed, servers["B"].url, dead="A")
            out["killed"] = {
                "acknowledged": len(killed.acked),
                "unacknowledged": len(killed.unacked),
                "seconds": round(killed.elapsed_s, 2),
                "accepted_per_s": round(killed.ops_per_s, 1),
            }
    finally:
        for s in servers.values():
            s.stop()
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ops", type=int, default=500, help="operations per writer (500: issue 16)")
    ap.add_argument("--kill", action="store_true", help="then a storm with A killed half-way")
    ap.add_argument("--db", choices=["sqlite", "postgresql", "both"], default="both")
    ap.add_argument("--pg-url", default=None, help="an empty PostgreSQL database to use")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    report: dict[str, Any] = {"writers": 2 * WRITERS_EACH, "ops_per_writer": args.ops}
    with tempfile.TemporaryDirectory(prefix="dualflow-storm-") as tmp:
        work = Path(tmp)
        if args.db in ("sqlite", "both"):
            report["sqlite"] = run_one(work / "storm.db", work, args.ops, kill=args.kill)
            print(f"sqlite: {report['sqlite']}", flush=True)
        if args.db in ("postgresql", "both"):
            cluster = None
            url = args.pg_url
            if url is None:
                from pglib import Cluster

                root = Path(tempfile.mkdtemp(prefix="dualflow-pg-"))
                cluster = Cluster.start(root, durable=True)  # fsync on, as SQLite's FULL
                url = cluster.new_database()
            try:
                report["postgresql"] = run_one(url, work, args.ops, kill=args.kill)
            finally:
                if cluster is not None:
                    cluster.stop()
            print(f"postgresql: {report['postgresql']}", flush=True)
    if args.json:
        print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
