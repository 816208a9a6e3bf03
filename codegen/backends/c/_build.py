"""Compiling generated C: the strict flags, unique library names, sanitizer builds.

Flags are fixed here; nothing from the program (no name, no user text) ever reaches a
command line: sources are written under generated file names into a build directory
and compiled from there.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

CC = os.environ.get("DUALFLOW_CC", "gcc")

STRICT = (
    "-std=c99",
    "-pedantic",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-Wconversion",
    "-Wshadow",
    "-Wstrict-prototypes",
    "-Wmissing-prototypes",
    "-Wcast-qual",
    "-Wvla",
    "-fno-common",
)
OPT = ("-O2", "-ffp-contract=off")  # never -ffast-math, never -march=native
SANITIZE = (
    "-O1",
    "-g",
    "-ffp-contract=off",
    "-fsanitize=address,undefined",
    "-fno-sanitize-recover=all",
)
TSAN = ("-O1", "-g", "-ffp-contract=off", "-fsanitize=thread")
POSIX = ("-D_POSIX_C_SOURCE=200809L",)  # pthread barriers, clock_nanosleep
LIBS = ("-lm", "-pthread")

RUNTIME_DIR = Path(__file__).resolve().parent / "runtime"


class BuildError(RuntimeError):
    """The C compiler rejected generated code (a bug of the back end: the IR was
    checked). `output` is the compiler's message."""

    def __init__(self, message: str, output: str) -> None:
        super().__init__(f"{message}\n{output}")
        self.output = output


@dataclass(frozen=True)
class Build:
    path: Path  # the executable or shared library
    digest: str


def have_cc() -> bool:
    return shutil.which(CC) is not None


def _digest(files: Sequence[Path], flags: Sequence[str]) -> str:
    h = hashlib.sha256()
    h.update(CC.encode() + b"\0")
    for f in sorted(files):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    h.update("\0".join(flags).encode())
    return h.hexdigest()[:16]


def compile_c(
    sources: Sequence[Path],
    out_dir: Path,
    *,
    stem: str,
    shared: bool = False,
    sanitize: bool | str = False,
    include: Sequence[Path] = (),
    depends: Sequence[Path] = (),
    extra: Sequence[str] = (),
    timeout: float = 300.0,
) -> Build:
    """Compile `sources` into `out_dir/<stem>-<hash>[.so]`; the content hash makes every
    different build a different file, since dlopen caches libraries by path.
    `sanitize`: True for ASan and UBSan, "thread" for TSan."""
    mode = TSAN if sanitize == "thread" else SANITIZE if sanitize else OPT
    flags = [*STRICT, *mode, *POSIX, *extra]
    if shared:
        flags += ["-fPIC", "-shared"]
    incs = [f"-I{p}" for p in include]
    headers = [h for d in include for h in Path(d).glob("*.h")]
    digest = _digest([*sources, *depends, *headers], flags)
    suffix = ".so" if shared else ""
    out = out_dir / f"{stem}-{digest}{suffix}"
    if out.exists():
        return Build(out, digest)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    cached = _cache_dir() / out.name if _cache_dir() is not None else None
    if cached is not None and cached.is_file():
        shutil.copy2(cached, tmp)  # the same sources and flags: the same build
        tmp.replace(out)
        return Build(out, digest)
    cmd = [CC, *flags, *incs, *(str(s) for s in sources), "-o", str(tmp), *LIBS]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    if proc.returncode != 0:
        raise BuildError(f"{CC} failed ({proc.returncode})", proc.stdout + proc.stderr)
    if cached is not None:
        cached.parent.mkdir(parents=True, exist_ok=True)
        part = cached.with_name(f"{cached.name}.tmp{os.getpid()}")
        shutil.copy2(tmp, part)
        part.replace(cached)  # atomic: parallel test workers share the cache
    tmp.replace(out)
    return Build(out, digest)


def _cache_dir() -> Path | None:
    """DUALFLOW_C_CACHE: a directory of earlier builds, looked up by content hash (the
    test suite sets it to var/cache/c: many tests build the same program)."""
    value = os.environ.get("DUALFLOW_C_CACHE")
    return Path(value) if value else None
