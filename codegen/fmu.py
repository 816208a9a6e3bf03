"""`dualflow fmu`: a program → a co-simulation FMU (FMI 2.0 or 3.0) of its controller,
the C back end's third output (docs/fmu.md).

    build_fmu(doc, out, mapping="sequential", fmi=2, overrides=None) -> FmuBuild

The program goes through the pass driver as for `dualflow gen --lang c`; the FMU's
files come from the back end (`codegen.backends.c.fmu`), its parameters (the program's
attributes) from the resolved program: compiled with `tunable=True`, those a primitive
reads unchanged live in the instance's state and are settable before initialisation,
the others (periods, folds, expressions) stay folded and fixed (docs/fmu.md,
"Parameters"); the shared library is compiled by gcc
in a **separate process** with the limits of a run (RLIMIT_AS, RLIMIT_CPU, a wall-clock
timeout), then everything is zipped into the .fmu.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from blocks import Document, LibraryLoader, package_libraries

from ._common import CodegenError
from .backends.c.fmu import (
    FMI_HEADERS,
    FmuParameter,
    binary_dir,
    cfun_commands,
    compile_command,
    fmu_files,
    model_identifier,
    variables,
)
from .doc2res import doc2res
from .passes import compile_program
from .runs import child_limits

BUILD_TIMEOUT_S = 120.0
BUILD_MEMORY_BYTES = 2 << 30


class FmuBuildError(CodegenError):
    """gcc rejected the FMU's sources, or the build ran out of time or memory."""


@dataclass
class FmuBuild:
    path: Path
    fmi: int
    model_identifier: str
    variables: list[str] = field(default_factory=list)
    parameters: list[FmuParameter] = field(default_factory=list)
    build_s: float = 0.0


_UNIT = re.compile(r"\(([^()]*(?:\([^()]*\))?[^()]*)\)")


def _unit(doc: str) -> str:
    """The unit a declaration's doc gives at its end, `(m/s)`, as an FMI unit name."""
    for m in _UNIT.finditer(doc):
        u = m.group(1).strip().replace("²", "2").replace("·", ".")
        if re.fullmatch(r"[A-Za-z0-9/().^ ]{1,20}", u) and any(c.isalpha() for c in u):
            return u
    return ""


def _attribute_docs(doc: Document, loader: LibraryLoader) -> dict[str, dict[str, str]]:
    """Declaration (`std.Servo`, or a type of the program) → attribute name → its doc."""
    out: dict[str, dict[str, str]] = {}

    def add(prefix: str, d: Document) -> None:
        for decl in [*d.functions, *d.device_types]:
            out[prefix + decl.name] = {a.name: a.doc for a in decl.attributes}

    add("", doc)
    add(doc.name + ".", doc)
    for imp in doc.imports:
        lib = loader(imp.library, imp.version)
        if lib is not None:
            add(imp.library + ".", lib)
    out[""] = {a.name: a.doc for a in doc.attributes}
    return out


def parameters(
    doc: Document, overrides: dict[str, str] | None, loader: LibraryLoader
) -> list[FmuParameter]:
    """The FMU's parameters: `tick`, the program's own attributes and those of the parts
    its diagram draws (`xAxis.Kp`, as `--attr` names them), with their compiled values;
    HAL channels (`channel`) are the inputs' and outputs' own and left out."""
    res = doc2res(doc, loader, overrides)
    docs = _attribute_docs(doc, loader)
    root = res.root
    out = [FmuParameter("tick", "Real", res.tick, "s", "the base tick (s): the communication step")]
    seen = {"tick"}

    def add(name: str, value: object, scalar: object, text: str) -> None:
        if name in seen or isinstance(value, bool) or not isinstance(value, int | float):
            return
        seen.add(name)
        vtype = "Integer" if isinstance(value, int) else "Real"
        out.append(
            FmuParameter(name, vtype, float(value), _unit(text) if vtype == "Real" else "", text)
        )

    for name, (value, scalar) in root.attrs.items():
        add(name, value, scalar, docs.get("", {}).get(name, ""))
    for part in res.parts.values():
        if part.parent != root.path:
            continue
        for name, (value, scalar) in sorted(part.attrs.items()):
            if name in ("channel", "tick"):
                continue
            add(f"{part.name}.{name}", value, scalar, docs.get(part.decl, {}).get(name, ""))
    return out


def build_fmu(
    doc: Document,
    out: Path,
    *,
    mapping: str = "sequential",
    fmi: int = 2,
    overrides: dict[str, str] | None = None,
    loader: LibraryLoader = package_libraries,
    timeout_s: float = BUILD_TIMEOUT_S,
    memory_bytes: int = BUILD_MEMORY_BYTES,
) -> FmuBuild:
    """Generate, compile and pack the FMU of a checked program into `out` (.fmu)."""
    if fmi not in (2, 3):
        raise CodegenError(f"--fmi takes 2 or 3, got {fmi}")
    t0 = time.perf_counter()
    compiled = compile_program(
        doc, language="c", mapping=mapping, overrides=overrides, loader=loader, tunable=True
    )
    params = parameters(doc, overrides, loader)
    files = fmu_files(compiled.mapped, fmi, params)
    ident = model_identifier(compiled.mapped.seq.name)
    with tempfile.TemporaryDirectory(prefix="dualflow-fmu-") as tmp:
        work = Path(tmp)
        for name, text in files.items():
            path = work / name
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
        lib = work / binary_dir(fmi) / f"{ident}.so"
        lib.parent.mkdir(parents=True, exist_ok=True)
        cmd = compile_command(work / "sources", lib, fmi)
        pre = cfun_commands(work / "sources")  # imported C functions, compiled apart
        cached = _cached(files, [*(a for c in pre for a in c), *cmd], work, ident)
        if cached is not None and cached.is_file():
            shutil.copy2(cached, lib)  # the same sources and flags: the same library
        else:
            for c in [*pre, cmd]:
                _compile(c, work, timeout_s, memory_bytes)
            if cached is not None:
                cached.parent.mkdir(parents=True, exist_ok=True)
                tmp_copy = cached.with_name(f"{cached.name}.tmp{os.getpid()}")
                shutil.copy2(lib, tmp_copy)
                tmp_copy.replace(cached)  # atomic: parallel test workers share the cache
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        part = out.with_name(out.name + ".part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            for name in sorted(files):
                z.write(work / name, name)
            z.write(lib, f"{binary_dir(fmi)}/{ident}.so")
        part.replace(out)
    names = [v.name for v in variables(compiled.mapped, params)]
    return FmuBuild(out, fmi, ident, names, params, time.perf_counter() - t0)


def _cached(files: dict[str, str], cmd: list[str], work: Path, ident: str) -> Path | None:
    """Where an earlier build of the same sources with the same command would be, in
    DUALFLOW_C_CACHE (the C back end's build cache, docs/codegen_c.md "Build"), or None."""
    value = os.environ.get("DUALFLOW_C_CACHE")
    if not value:
        return None
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    for arg in cmd:  # the command without its temporary directory
        h.update(arg.replace(str(work), "").encode() + b"\0")
    for header in sorted(FMI_HEADERS.glob("*.h")):
        h.update(header.read_bytes())
    return Path(value) / f"fmu-{ident}-{h.hexdigest()[:16]}.so"


def _compile(cmd: list[str], work: Path, timeout_s: float, memory_bytes: int) -> None:
    """gcc in a child process with an address-space and a CPU-time limit and a timeout."""
    try:
        proc = subprocess.run(
            cmd,
            cwd=work,
            capture_output=True,
            text=True,
            timeout=timeout_s,
            preexec_fn=child_limits(memory_bytes, timeout_s),
            check=False,
        )
    except subprocess.TimeoutExpired as exc:
        raise FmuBuildError(f"the FMU's build took longer than {timeout_s:g} s") from exc
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout)[-4000:]
        raise FmuBuildError(f"gcc failed ({proc.returncode}):\n{tail}")
