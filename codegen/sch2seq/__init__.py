"""Pass `lower` (sch2seq): the schedule → the sequential IR (`SeqProgram`).

1. Accesses: which thread reads and writes which leaf (actions run in the thread of their
   scope; copies of composite ports in the caller's thread; conditions in the thread of
   their scope; sensors are written and actuators read by the target, docs/language.md §9.3 steps
   1, 5).
2. Slots: every datum leaf has a committed slot. A leaf touched by two threads or more is
   **shared**: each thread writing it has a shadow slot, reads and writes its shadow (its
   own writes at once), and logs the write; other threads read the committed slot (the
   value of the previous tick). The commit publishes the shadows and detects two writers
   in one tick (write conflict). Thread, activity, timer, block and part control state
   get slots too.
3. Code: per scope instance `react_S<n>(k, mode)` (mode 0 react, 1 entering: no sources,
   2 raise an asynchronous error at the deepest frame), `arm_S<n>(k)` (arm its timers,
   reset its activities) and `abort_S<n>(k)`; per thread `react_T<n>(k)` and
   `start_T<n>(k)`.

The pass is one class, `_Lower`, composed of one mixin per concern over one state
(`state.LowerState`: the attributes, typed, and the helpers allocating slots, sites and
tables); `_Lower.run` calls the parts in order:

    _state.py        LowerState, the constants and helpers every part uses
    _access.py       1. accesses (`collect`)
    _slots.py        2. data slots, reads and writes; 3. control slots and tables
    _threads.py      thread declarations, HAL bindings, `react_T<n>` and `start_T<n>`
    _scopes.py       `react_S<n>`, `arm_S<n>`, `abort_S<n>`; starting sources, aborting nodes
    _transitions.py  errors and transitions (out-ports, unhandled and raised errors, calls)
    _dispatch.py     the dispatch of an activity: entering and resuming its nodes
    _actions.py      actions (instances, data-triggered sets) and conditions
    _expressions.py  `_Compiler`: typed expressions → IR expressions over slots
"""

from __future__ import annotations

from ..ir.res import Loc
from ..ir.sch import SchProgram
from ..ir.seq import SeqProgram
from ._access import Accesses
from ._actions import Actions
from ._dispatch import Dispatching
from ._expressions import _Compiler as _Compiler  # re-exported: tests/test_codegen_c.py
from ._scopes import Scopes
from ._slots import Slots
from ._threads import Threads
from ._transitions import Transitions


def sch2seq(sch: SchProgram) -> SeqProgram:
    return _Lower(sch).run()


class _Lower(Accesses, Slots, Threads, Scopes, Transitions, Dispatching, Actions):
    """The lowering of one schedule: the parts of the pass, in the order `run` calls them."""

    # ---- run -------------------------------------------------------------------------

    def run(self) -> SeqProgram:
        self.collect()
        self.alloc_data()
        self.alloc_control()
        self.alloc_hal_status()
        for ss in self.sch.scopes:
            self.gen_scope(ss.scope)
        for t in self.thr.threads:
            self.gen_thread(t)
        for f in self.functions.values():
            # what no element claimed is the machinery of its function: its scope or thread
            self.at(f.ref, f.body)
        threads = [self.thread_decl(t) for t in self.thr.threads]
        hal = self.gen_hal()
        self.resolve_sensor_guards()
        channels: dict[str, int] = {}
        for d in self.res.datums:
            if d.kind in ("wire",):
                continue
            for i in range(len(d.leaves)):
                channels[d.leaf_name(i)] = self.committed[Loc(d.id, i)]
        prog_pd = self.part_decl[self.res.root.path]
        conflicts: dict[int, int] = {}
        for c in self.commit:
            if c.committed not in conflicts:
                name, ref = self.slots[c.committed].name, self.slots[c.committed].ref
                assert ref is not None  # a data slot: its datum's reference
                conflicts[c.committed] = self.site("write_conflict", name, ref)
        return SeqProgram(
            name=self.res.name,
            document=self.res.document,
            tick=self.res.tick,
            slots=self.slots,
            tables=self.tables,
            functions=self.functions,
            threads=threads,
            blocks=self.blocks,
            parts=self.parts,
            commit=self.commit,
            hal=hal,
            errors=self.errors,
            events=self.events,
            root=self.thr.root_thread,
            program_part=prog_pd.id,
            states=self.states,
            channels=channels,
            conflicts=conflicts,
            params=dict(self.param_slots),
        )
