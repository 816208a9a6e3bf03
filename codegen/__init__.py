"""Dualflow's code generation: the pass pipeline from a checked document to one
sequential IR (threads, schedules, shared data with the commit, error propagation), task
mapping, the back ends, and runs against the simulated machine.

    check → resolve (doc2res) → threads (res2thr) → schedule (thr2sch)
          → lower (sch2seq) → map (seq2map) → emit (map2<lang>)

The public API is this module's `__all__` (compile, generate and run a program; the
back-end and pass tables; the sequential IR with its slots' `Scalar` and the printers) and
the modules without a leading underscore: the passes, the IRs, the pass driver (`passes`),
runs (`runs`), the back-end table (`backends`) and the C back end (`c`, through its
`__init__`). `_common.py` and the modules of `c/` with a leading underscore are private to
this package (tests/test_architecture.py).

docs/codegen.md describes the passes and every IR; docs/runtime.md the Python runtime;
docs/targets.md the mappings.
"""

from ._common import CodegenError, Scalar
from .backends import BACKENDS, Backend, backend
from .ir.map import MappedProgram, print_map
from .ir.seq import SeqProgram, print_seq
from .passes import PASS_NAMES, PASSES, CheckFailed, Compiled, compile_program
from .runs import RunError, RunResult, generate, run

__all__ = [
    "BACKENDS",
    "PASSES",
    "PASS_NAMES",
    "Backend",
    "CheckFailed",
    "CodegenError",
    "Compiled",
    "MappedProgram",
    "RunError",
    "RunResult",
    "Scalar",
    "SeqProgram",
    "backend",
    "compile_program",
    "generate",
    "print_map",
    "print_seq",
    "run",
]
