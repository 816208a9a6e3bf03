"""The back ends, in one table shared by the CLI and the server: each turns a mapped
sequential program (`codegen.ir.map.MappedProgram`) into the files of a self-contained output
directory. Back ends see only the IR, never the document."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..ir.map import MappedProgram


@dataclass(frozen=True)
class Backend:
    name: str  # the --lang value
    src2dst: str  # its pass name (map2py)
    files: Callable[[MappedProgram, bool], dict[str, str]]  # (program, provenance) → path → text
    main: str  # the generated program's file in the output
    runner: str = "dualflow_rt.runner"  # the output's runner module (same arguments)


def _python(m: MappedProgram, provenance: bool) -> dict[str, str]:
    from .python import output_files

    return output_files(m, provenance)


def _c(m: MappedProgram, provenance: bool) -> dict[str, str]:
    from .c import output_files

    return output_files(m, provenance)


BACKENDS: dict[str, Backend] = {
    "python": Backend("python", "map2py", _python, "program.py"),
    "c": Backend("c", "map2c", _c, "program.c", runner="dualflow_c.runner"),
}


def backend(name: str) -> Backend:
    got = BACKENDS.get(name)
    if got is None:
        raise KeyError(f"no back end for language {name!r} (have: {', '.join(sorted(BACKENDS))})")
    return got
