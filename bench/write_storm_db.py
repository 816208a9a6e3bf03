"""The write storm of issue 16 on each database: two `dualflow serve` processes on one
database, 4 writers on each (8 in all) adding one variable per operation to one program,
retrying on 409, an editor's event stream on each process; then every check of
tests/stormlib.py (nothing acknowledged lost, gap-free revisions, every change streamed
once and in order on both processes). Prints the throughput (accepted operations per
second) and the 409 count per database (docs/performance.md, "Write storm on two
processes").

    .venv/bin/python bench/write_storm_db.py [--ops 500] [--db sqlite|postgresql|both]
                                             [--pg-url postgresql://…] [--json]

Without --pg-url a throwaway PostgreSQL cluster is started (tests/pglib.py, with fsync and
synchronous commit on, as in production) and removed.
--ops is per writer: 500 is the issue's acceptance (4000 operations).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from stormlib import start_servers, storm, verify  # noqa: E402

WRITERS_EACH = 4


def run_one(db: str | Path, logs: Path, ops: int) -> dict[str, Any]:
    servers = start_servers(db, logs)
    try:
        result = storm(servers, WRITERS_EACH, ops, program="Storm")
        final = verify(result, servers["B"].url)
    finally:
        for s in servers.values():
            s.stop()
    return {
        "operations": len(result.acked),
        "stale_409": result.stale,
        "seconds": round(result.elapsed_s, 2),
        "accepted_per_s": round(result.ops_per_s, 1),
        "final_revision": final,
        "events_per_process": {k: len(s.events) for k, s in result.subscribers.items()},
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ops", type=int, default=50, help="operations per writer (500: issue 16)")
    ap.add_argument("--db", choices=["sqlite", "postgresql", "both"], default="both")
    ap.add_argument("--pg-url", default=None, help="an empty PostgreSQL database to use")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    report: dict[str, Any] = {"writers": 2 * WRITERS_EACH, "ops_per_writer": args.ops}
    with tempfile.TemporaryDirectory(prefix="dualflow-storm-") as tmp:
        work = Path(tmp)
        if args.db in ("sqlite", "both"):
            report["sqlite"] = run_one(work / "storm.db", work, args.ops)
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
                report["postgresql"] = run_one(url, work, args.ops)
            finally:
                if cluster is not None:
                    cluster.stop()
            print(f"postgresql: {report['postgresql']}", flush=True)
    if args.json:
        print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
