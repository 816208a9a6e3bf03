"""The trace of a run: one row per tick, written as an .npz (one array per channel, one
value per tick) with the same channel names for every language:

- `t`: t_k, seconds;
- the machine's channels (`x.pos`, `fingers.u`, `object.x`, `touch.left`, ...) at t_k,
  before the plant step;
- the program's data by path (`PickAndPlace/xAxis.pos`, `PickAndPlace/xAxis/act.u`),
  committed at the end of tick k;
- `thread:<path>`: each thread's status (0 not started, 1 running, 2 ended, 3 aborted);
- `pc:<scope>.<activity>`: each activity's state (0 idle; labels in `meta`);
- `events.tick`, `events.site` (a control-flow transition taken), `meta` (JSON: channel
  kinds, event and error sites, state labels, errors, the outcome).
"""

from __future__ import annotations

import json
import operator
from typing import Any


class Recorder:
    def __init__(self, prog: Any, machine: Any) -> None:
        mod = prog.mod
        self.prog = prog
        self.machine = machine
        names: list[str] = []
        slots: list[int] = []
        kinds = {i: s[1] for i, s in enumerate(mod.SLOTS)}
        self.kinds: dict[str, str] = {}
        for name, slot in mod.CHANNELS.items():
            if kinds[slot] == "STRING":
                continue
            names.append(name)
            slots.append(slot)
            self.kinds[name] = kinds[slot]
        for t in mod.THREADS:
            names.append(f"thread:{t['path']}")
            slots.append(t["status"])
            self.kinds[names[-1]] = "INTEGER"
        for pc in sorted({p for t in mod.THREADS for p in t["pcs"]}):
            names.append(f"pc:{mod.SLOTS[pc][0]}")
            slots.append(pc)
            self.kinds[names[-1]] = "INTEGER"
        self.names = names
        self.slots = slots
        self.get = operator.itemgetter(*slots) if len(slots) > 1 else (lambda S: (S[slots[0]],))
        self.rows: list[tuple[Any, ...]] = []
        self.mrows: list[list[float]] = []
        self.values = machine.channel_values
        self.S = prog.S

    def __call__(self, k: int) -> None:
        self.rows.append(self.get(self.S))
        self.mrows.append(self.values())

    def arrays(self) -> dict[str, Any]:
        import numpy as np

        n = len(self.rows)
        out: dict[str, Any] = {}
        out["t"] = np.arange(n, dtype=np.float64) * self.prog.mod.TICK
        mnames = self.machine.channel_names()
        if n:
            m = np.array(self.mrows, dtype=np.float64)
            for j, name in enumerate(mnames):
                out[name] = m[:, j].copy()
            cols = list(zip(*self.rows, strict=True))
        else:
            for name in mnames:
                out[name] = np.zeros(0)
            cols = [() for _ in self.names]
        dtypes = {
            "REAL": np.float64,
            "INTEGER": np.int64,
            "BOOLEAN": np.bool_,
            "CHAR": np.int64,
            "ENUM": np.int64,
        }
        for name, col in zip(self.names, cols, strict=True):
            out[name] = np.array(col, dtype=dtypes.get(self.kinds[name], np.float64))
        ev = self.prog.events
        out["events.tick"] = np.array([e[0] for e in ev], dtype=np.int64)
        out["events.site"] = np.array([e[1] for e in ev], dtype=np.int64)
        return out

    def save(self, path: str, outcome: dict[str, Any] | None = None) -> None:
        import numpy as np

        mod = self.prog.mod
        arrays = self.arrays()
        meta = {
            "program": mod.NAME,
            "mapping": mod.MAPPING,
            "tick": mod.TICK,
            "kinds": self.kinds,
            "machine_channels": self.machine.channel_names(),
            "events": [f"{el}.{port}" for el, port, _t in mod.EVENTS],
            "errors_sites": [list(e) for e in mod.ERRORS],
            "states": {mod.SLOTS[k][0]: v for k, v in mod.STATES.items()},
            "errors": self.prog.errors,
            "outcome": outcome,
        }
        arrays["meta"] = np.array(json.dumps(meta))
        np.savez_compressed(path, **arrays)
