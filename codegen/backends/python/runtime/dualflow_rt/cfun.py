"""The imported C functions of this program, through cffi (ABI mode): `csrc/` beside
program.py holds their sources, the generated wrapper and `dfc_decls.h` (the cdef). The
shared library is the C back end's object of the same source and flags, built once per
content hash into a cache outside this directory (`cfun_build.cache_dir`)."""

from __future__ import annotations

from pathlib import Path

import cffi

try:
    from .cfun_build import shared_library
except ImportError:  # pragma: no cover - in Dualflow's tree
    from codegen.backends.cfun_build import shared_library  # type: ignore[no-redef]

CSRC = Path(__file__).resolve().parent.parent / "csrc"

ffi = cffi.FFI()
ffi.cdef(
    "\n".join(
        ln for ln in (CSRC / "dfc_decls.h").read_text().splitlines() if not ln.startswith("/*")
    )
)


class _Lib:
    """The functions of every wrapper, by their generated names."""

    def __init__(self) -> None:
        self._libs = [ffi.dlopen(str(shared_library(w))) for w in sorted(CSRC.glob("dfc_*.c"))]

    def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
        for lib in self._libs:
            try:
                fn = getattr(lib, name)
            except AttributeError:
                continue
            setattr(self, name, fn)
            return fn
        raise AttributeError(name)


lib = _Lib()
