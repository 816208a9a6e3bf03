"""Compiling an imported C function's source (docs/codegen.md §4.6): fixed flags, a cache
by content hash. Copied into every generated directory that calls C functions
(`dualflow_rt/cfun_build.py`, `dualflow_c/cfun_build.py`), so that the Python back end
(through cffi) and the C back end run the very same compiled code.

The source is user text: it is compiled, never trusted with a flag. Nothing of it reaches
a command line (the wrapper `csrc/dfc_<hash>.c` is generated, its name too); the flags
are these, the same in both back ends; the compiler runs in the run's child process
(its time and memory limits) with a timeout of its own.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from pathlib import Path

CC = os.environ.get("DUALFLOW_CC", "gcc")
# -O2 and no contraction into FMA, never -ffast-math: the results are the C back end's
USER_FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-common", "-fPIC", "-w")
TIMEOUT = 120.0


class CFunctionBuildError(RuntimeError):
    pass


def _digest(wrapper: Path, extra: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    h.update(CC.encode() + b"\0" + "\0".join(USER_FLAGS + extra).encode() + b"\0")
    h.update(wrapper.read_bytes())
    bundle = wrapper.parent / wrapper.stem.removeprefix("dfc_")
    for f in sorted(bundle.iterdir()) if bundle.is_dir() else ():
        h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:24]


def cache_dir() -> Path:
    """DUALFLOW_CFUN_CACHE, else DUALFLOW_C_CACHE/cfun, else the user's cache directory:
    never the source tree nor the generated directory's sources."""
    env = os.environ.get("DUALFLOW_CFUN_CACHE")
    if env:
        return Path(env)
    c = os.environ.get("DUALFLOW_C_CACHE")
    if c:
        return Path(c) / "cfun"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dualflow" / "cfun"


def _run(cmd: list[str]) -> None:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT, check=False)
    except subprocess.TimeoutExpired as exc:
        raise CFunctionBuildError(f"{CC} took longer than {TIMEOUT:.0f} s") from exc
    if proc.returncode != 0:
        raise CFunctionBuildError(f"{CC} failed ({proc.returncode}):\n{proc.stdout}{proc.stderr}")


def _build(wrapper: Path, kind: str) -> Path:
    out = cache_dir() / f"{wrapper.stem}-{_digest(wrapper, ())}.{kind}"
    if out.is_file():
        return out  # built once per content hash
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f"{out.name}.tmp{os.getpid()}")
    if kind == "o":
        cmd = [CC, *USER_FLAGS, "-c", str(wrapper), "-o", str(tmp)]
    else:  # the very object the C back end links, as a shared library
        cmd = [CC, "-shared", str(_build(wrapper, "o")), "-o", str(tmp), "-lm"]
    _run(cmd)
    tmp.replace(out)  # atomic: parallel runs share the cache
    return out


def object_file(wrapper: Path) -> Path:
    """The object of `csrc/dfc_<hash>.c` (for the C back end's link)."""
    return _build(wrapper, "o")


def shared_library(wrapper: Path) -> Path:
    """A shared library of the same source and flags (for cffi in the Python back end)."""
    return _build(wrapper, "so")
