"""Dualflow's Python runtime: what generated programs need to run, standalone.

- `ops`: checked arithmetic with the semantics of the language (blocks._expr.evaluate);
- `core`: the commit of a tick (docs/language.md §9.3 step 4), thread start/abort, errors,
  the task loops of every mapping (sequential, single, multi with one OS thread per
  processor);
- `trace`: the per-tick trace and its .npz file;
- `runner`: run a generated program against the simulated machine (`python -m
  dualflow_rt.runner --help`).

This package is copied next to every generated module (`dualflow gen`), so a generated
directory runs without Dualflow installed.
"""

__all__ = ["core", "ops", "trace"]
