"""The runtime of generated programs: state, the commit of a tick, thread control,
device faults, the outcome; and the worker threads of multi-processor mappings.

The generated module provides the tables and the reaction functions; `Program` holds
the state list `S` and implements docs/language.md §9.3 step 4, the commit:

1. shared writes: each logged write of a thread's shadow is published to the committed
   slot (and copied into the other writers' shadows); two threads writing one slot in the
   same tick is a write conflict (an error for the program's control flow);
2. control requests, in the order of the issuing threads: fork (start a block's paths),
   start, abort (with descendants), forward (an error to a device's user);
3. thread ends, errors first, then terminals, then plain ends (ends of threads aborted
   in this commit are dropped): a path's end joins its block (`first`: the others are
   aborted), a terminal in a path ends its part (its paths aborted), a device's error goes
   to its user, a flow's result becomes its part's result.

Whoever must react to what the commit did is woken for the next tick (a periodic thread
at the next tick of its grid). When the program's own flow ends with an error, `halt`
becomes this tick: from its step 5 on the generated loop holds every actuator at zero,
for `hold` more ticks, whatever the program still does (docs/runtime.md, "The safe stop").
"""

from __future__ import annotations

import contextlib
import threading
import time
from heapq import heappush
from typing import Any

NEVER = 2**62
RUNNING, ENDED, ERROR = 0, -1, -2
# thread status slots: 0 not started, 1 running, 2 ended, 3 aborted
ST_IDLE, ST_RUN, ST_END, ST_ABORT = 0, 1, 2, 3
FORK, START, ABORT, END, FORWARD = 0, 1, 2, 3, 4


class Program:
    """One generated program with its state, ready to be stepped."""

    def __init__(self, module: Any, measure: bool = False) -> None:
        self.mod = module
        self.S: list[Any] = list(module.INIT)
        self.Q: list[tuple[list[Any], list[int], list[int]]] = [([], [], []) for _ in module.TASKS]
        # release heaps (docs/codegen.md, "Release heaps"): per task, (wake tick, thread)
        # for every finite wake-up tick set; D[task]: the threads released and not yet run
        self.H: list[list[tuple[int, int]]] = [[] for _ in module.TASKS]
        self.D: list[set[int]] = [set() for _ in module.TASKS]
        funcs = module.build(self.S, self.Q, self.H, self.D)
        for t in module.THREADS:  # a thread with a wake-up tick from the start
            if self.S[t["wake"]] < NEVER:
                heappush(self.H[t["task"]], (self.S[t["wake"]], t["id"]))
        self.react = funcs["react"]
        self.start = funcs["start"]
        self.tasks = list(funcs["tasks"])
        self.release = funcs["release"]
        self.threads = module.THREADS
        self.blocks = module.BLOCKS
        self.parts = module.PARTS
        self.commit_table = module.COMMIT
        self.errors_table = module.ERRORS
        self.events_table = module.EVENTS
        self.task_of = [t["task"] for t in module.THREADS]
        self.task_wake = [t["wake"] for t in module.TASKS]
        self.events: list[tuple[int, int]] = []  # (tick, event site)
        self.errors: list[dict[str, Any]] = []  # every error seen, in order
        self._seen_errors: set[tuple[int, int]] = set()
        self.program_end: tuple[int, int] | None = None  # (tick, result code)
        # the safe stop (docs/runtime.md): the tick whose step 5 writes zero to every
        # actuator, the one in which the program's flow ended with an error; the run ends
        # `hold` ticks after it
        self.halt = NEVER
        self.hold = 0
        self.program_error: tuple[int, int, int] | None = None
        self.k = 0
        self.barrier: threading.Barrier | None = None
        self.workers: list[threading.Thread] = []
        self.native_ids: dict[str, int] = {}
        self._stop = False
        self.measure = measure
        self.task_ns: list[list[int]] = [[] for _ in module.TASKS]
        if measure:
            self.tasks = [self._timed(i, f) for i, f in enumerate(self.tasks)]

    def _timed(self, i: int, f: Any) -> Any:
        samples = self.task_ns[i]
        clock = time.perf_counter_ns

        def timed(k: int) -> None:
            t0 = clock()
            f(k)
            samples.append(clock() - t0)

        return timed

    # ---- wake-ups ----------------------------------------------------------------

    def wake(self, t: int, k: int) -> None:
        """Thread t reacts at the next tick of its grid after k."""
        th = self.threads[t]
        p, ph = th["rate"]
        nxt = k + 1
        if p > 1:
            nxt = ph if nxt <= ph else ph + -(-(nxt - ph) // p) * p
        S = self.S
        task = self.task_of[t]
        if nxt < S[th["wake"]]:
            S[th["wake"]] = nxt
            heappush(self.H[task], (nxt, t))
        tw = self.task_wake[task]
        if nxt < S[tw]:
            S[tw] = nxt

    def _wake_now(self, t: int, k: int) -> None:
        """A fault published at step 1 of tick k: the user reacts in this tick."""
        th = self.threads[t]
        S = self.S
        if th["rate"][0] > 1:
            self.wake(t, k - 1)
            return
        task = self.task_of[t]
        if k < S[th["wake"]]:
            S[th["wake"]] = k
            heappush(self.H[task], (k, t))
        tw = self.task_wake[task]
        if k < S[tw]:
            S[tw] = k

    # ---- threads -----------------------------------------------------------------

    def start_thread(self, t: int, k: int) -> None:
        th = self.threads[t]
        S = self.S
        S[th["status"]] = ST_RUN
        S[th["err"][0]] = -1
        self.start[t](k)
        w = S[th["wake"]]
        p, ph = th["rate"]
        if p > 1 and w < NEVER and (w - ph) % p:
            w = ph + -(-(w - ph) // p) * p
            S[th["wake"]] = w
        task = self.task_of[t]
        if w < NEVER:
            heappush(self.H[task], (w, t))
        tw = self.task_wake[task]
        if w < S[tw]:
            S[tw] = w

    def abort_thread(self, t: int) -> None:
        S = self.S
        for x in (t, *self.threads[t]["descendants"]):
            th = self.threads[x]
            if S[th["status"]] == ST_RUN:
                S[th["status"]] = ST_ABORT
                S[th["wake"]] = NEVER
                if S[th["mail"][0]] >= 0:
                    self._late(th["mail"], x)
                    S[th["mail"][0]] = -1

    def _late(self, slots: list[int], t: int) -> None:
        """An error that can no longer be handled (its thread was stopped)."""
        S = self.S
        self.note_error(S[slots[0]], S[slots[1]], S[slots[2]], t, handled=False)

    # ---- errors ------------------------------------------------------------------

    def note_error(
        self,
        site: int,
        tick: int,
        via: int,
        thread: int,
        handled: bool = True,
        code: str | None = None,
    ) -> None:
        key = (site, tick)
        if site < 0 or key in self._seen_errors:
            return
        self._seen_errors.add(key)
        self.errors.append(
            self.describe_error(site, tick, via, code)
            | {"thread": self.threads[thread]["path"] if thread >= 0 else None}
        )

    def describe_error(
        self, site: int, tick: int, via: int, code: str | None = None
    ) -> dict[str, Any]:
        c, element, ref = self.errors_table[site]
        out: dict[str, Any] = {"code": code or c, "element": element, "tick": tick, "ref": ref}
        if via >= 0:
            el, port, _t = self.events_table[via]
            out["via"] = f"{el}.{port}"
        return out

    def deliver(self, user: int, site: int, tick: int, via: int, k: int, now: bool = False) -> None:
        """An asynchronous error for thread `user`: in its mailbox, raised at its next
        reaction (at its start if it has not started yet)."""
        S = self.S
        th = self.threads[user]
        mail = th["mail"]
        self.note_error(site, tick, via, user)
        if S[th["status"]] in (ST_END, ST_ABORT):
            self.note_error(site, tick, via, user, handled=False)
            self.late_errors.append((site, tick, via))
            return
        if S[mail[0]] >= 0:
            return  # one pending error at a time: the first one wins
        S[mail[0]] = site
        S[mail[1]] = tick
        S[mail[2]] = via
        if S[th["status"]] == ST_RUN:
            if now:
                self._wake_now(user, k)
            else:
                self.wake(user, k)

    late_errors: list[tuple[int, int, int]]

    def fault(self, k: int, binding: int, status: int) -> None:
        """A device fault seen by the HAL at step 1 of tick k."""
        h = self.mod.HAL[binding]
        site = h["sites"].get(status, h["site"])
        self.deliver(h["user"], site, k, -1, k, now=True)

    # ---- the commit ----------------------------------------------------------------

    def commit(self, k: int) -> None:
        S = self.S
        Q = self.Q
        # 1. shared writes
        table = self.commit_table
        if len(Q) == 1:  # one task: its threads ran in thread order
            L = Q[0][1]
            writes = L[:]
            L.clear()
        else:
            writes = []
            for _r, L, _e in Q:
                if L:
                    writes += L
                    L.clear()
            writes.sort(key=lambda e: table[e][0])  # by thread: the same whatever the mapping
        if len(writes) == 1:
            _t, shadow, committed, others = table[writes[0]]
            v = S[shadow]
            S[committed] = v
            for o in others:
                S[o] = v
        elif writes:
            writer: dict[int, int] = {}
            for e in writes:
                thread, shadow, committed, others = table[e]
                w = writer.get(committed)
                if w is not None and w != thread:
                    self.conflict(k, committed, w, thread)
                    continue
                writer[committed] = thread
                v = S[shadow]
                S[committed] = v
                for o in others:
                    S[o] = v
        # events, for the trace
        evs: list[int] = []
        for _r, _l, E in Q:
            if E:
                evs += E
                E.clear()
        if evs:
            et = self.events_table
            evs.sort(key=lambda e: et[e][2])
            self.events += [(k, e) for e in evs]
        # 2. control requests
        reqs: list[tuple[Any, ...]] = []
        for R, _l, _e in Q:
            if R:
                reqs += R
                R.clear()
        if not reqs:
            return
        reqs.sort(key=lambda r: r[0])
        ends: list[tuple[int, int]] = []
        for req in reqs:
            kind = req[1]
            if kind == END:
                ends.append((req[2], req[3]))
            elif kind == FORK:
                b = self.blocks[req[2]]
                S[b["status"]] = 0
                S[b["count"]] = 0
                for p in b["paths"]:
                    self.start_thread(p, k)
            elif kind == START:
                self.start_thread(req[2], k)
            elif kind == ABORT:
                self.abort_thread(req[2])
            elif kind == FORWARD:
                src, user = req[2], req[3]
                err = self.threads[src]["err"]
                self.deliver(user, S[err[0]], S[err[1]], S[err[2]], k)
        # 3. ends: errors, then terminals, then plain ends
        ends.sort(key=lambda e: (0 if e[1] == ERROR else 1 if e[1] > 0 else 2, e[0]))
        for t, code in ends:
            th = self.threads[t]
            if S[th["status"]] != ST_RUN:
                continue
            S[th["status"]] = ST_END
            S[th["wake"]] = NEVER
            err = th["err"]
            if code == ERROR:
                self.note_error(S[err[0]], S[err[1]], S[err[2]], t)
            kind = th["kind"]
            if kind == "path":
                if code > 0:
                    part = self.parts[th["part"]]
                    if S[part["result"]] == 0:
                        S[part["result"]] = code
                        for i in range(3):
                            S[part["err"][i]] = S[err[i]]
                        for x in part["threads"]:
                            if x != t:
                                self.abort_thread(x)
                        self.wake(part["waiter"], k)
                    continue
                b = self.blocks[th["block"]]
                if S[b["status"]] != 0:
                    continue
                if code == ERROR:
                    S[b["status"]] = 2
                    for i in range(3):
                        S[b["err"][i]] = S[err[i]]
                else:
                    S[b["count"]] += 1
                    if b["join"] == "first" or S[b["count"]] == len(b["paths"]):
                        S[b["status"]] = 1
                if S[b["status"]] != 0:
                    for p in b["paths"]:
                        if p != t:
                            self.abort_thread(p)
                    self.wake(b["owner"], k)
            elif kind == "device":
                for x in th["descendants"]:
                    self.abort_thread(x)
                if code == ERROR and th["user"] >= 0:
                    self.deliver(th["user"], S[err[0]], S[err[1]], S[err[2]], k)
                if th["starter"] >= 0:
                    self.wake(th["starter"], k)
            else:  # the own control flow of a part
                part = self.parts[th["flow_part"]]
                S[part["result"]] = code
                for i in range(3):
                    S[part["err"][i]] = S[err[i]]
                for x in th["descendants"]:
                    self.abort_thread(x)
                if th["flow_part"] == self.mod.PROGRAM_PART:
                    self.program_end = (k, code)
                    if code != 1 and self.halt == NEVER:
                        self.halt = k  # an error no node handled: the safe stop, at step 5
                    if code == ERROR:
                        self.program_error = (S[err[0]], S[err[1]], S[err[2]])
                if th["starter"] >= 0:
                    self.wake(th["starter"], k)

    def conflict(self, k: int, committed: int, first: int, second: int) -> None:
        """Two threads wrote one datum in tick k: an error for the program's control flow."""
        site = self.conflict_sites.get(committed)
        if site is None:
            return
        user = self._program_flow()
        self.deliver(user, site, k, -1, k)

    conflict_sites: dict[int, int] = {}

    def _program_flow(self) -> int:
        for t in self.threads:
            if t["kind"] == "flow" and t["flow_part"] == self.mod.PROGRAM_PART:
                return int(t["id"])
        return int(self.mod.ROOT)

    # ---- multi-processor mappings -------------------------------------------------

    def barrier_for(self, machine: Any) -> threading.Barrier:
        self.start_workers(machine)
        assert self.barrier is not None
        return self.barrier

    def finish(self) -> None:
        """The end of a simulation: stop the worker threads, if any."""
        if self.workers:
            self.stop_workers()

    def start_workers(self, machine: Any) -> None:
        """One OS thread per processor but 0 (which is the caller), each running its
        tasks between two barriers per tick."""
        procs = self.mod.PROCESSORS
        self.barrier = threading.Barrier(procs)
        self._stop = False
        self.native_ids = {"processor 0": threading.get_native_id()}
        for p in range(1, procs):
            mine = [
                (t["wake"], self.tasks[t["id"]], t["period"], t["phase"])
                for t in self.mod.TASKS
                if t["processor"] == p
            ]
            w = threading.Thread(
                target=self._worker, args=(p, mine), name=f"dualflow-p{p}", daemon=True
            )
            self.workers.append(w)
            w.start()

    def _worker(self, p: int, mine: list[tuple[int, Any, int, int]]) -> None:
        self.native_ids[f"processor {p}"] = threading.get_native_id()
        barrier = self.barrier
        assert barrier is not None
        S = self.S
        try:
            while True:
                barrier.wait()
                if self._stop:
                    return
                k = self.k
                for wake, task, period, phase in mine:
                    if k >= S[wake] and (period == 1 or k % period == phase % period):
                        task(k)
                barrier.wait()
        except threading.BrokenBarrierError:
            return

    def stop_workers(self) -> None:
        self._stop = True
        if self.barrier is not None:
            with contextlib.suppress(threading.BrokenBarrierError):
                self.barrier.wait(timeout=5)
            self.barrier.abort()
        for w in self.workers:
            w.join(timeout=5)
        self.workers = []

    # ---- the outcome ----------------------------------------------------------------

    def outcome(self) -> dict[str, Any]:
        """The program's end: `done`, or `error` with the error that ended it."""
        if self.program_end is not None:
            k, code = self.program_end
            if code == ERROR and self.program_error is not None:
                site, tick, via = self.program_error
                return {
                    "event": "error",
                    "error": self.describe_error(site, tick, via),
                    "end_tick": k,
                }
            if code == 1:
                late = self.late_errors[0] if self.late_errors else None
                if late is not None:
                    return {"event": "error", "error": self.describe_error(*late), "end_tick": k}
                return {"event": "done", "error": None, "end_tick": k}
            return {
                "event": "error",
                "error": {"code": "terminal", "element": self.mod.NAME, "tick": k},
                "end_tick": k,
            }
        if self.errors:
            first = dict(self.errors[0])
            first.pop("thread", None)
            return {"event": "error", "error": first, "end_tick": None}
        return {
            "event": "error",
            "error": {"code": "timeout", "element": self.mod.NAME, "tick": None},
            "end_tick": None,
        }


def load(module: Any, measure: bool = False) -> Program:
    prog = Program(module, measure=measure)
    prog.late_errors = []
    prog.start_thread(int(module.ROOT), -1)  # the program's first thread starts at tick 0
    # write conflicts: one site per committed shared slot
    prog.conflict_sites = {int(k): int(v) for k, v in getattr(module, "CONFLICTS", {}).items()}
    return prog
