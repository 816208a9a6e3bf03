"""The FMU output of the C back end (docs/fmu.md): a mapped sequential program → the
files of a co-simulation FMU, FMI 2.0 or 3.0. The program's C is the C back end's own
(`emit_module`: program.c / program.h, the runtime `dualflow_rt`), unchanged; what is
added is a HAL over the FMU's variables and the FMI wrapper (`runtime/`), and the
variables' table and model description drawn from the IR (`_model.py`).

    fmu_files(mapped, fmi, parameters, provenance=True) -> {archive path: text}
    cfun_commands(sources_dir) -> [[argv]]             # imported C functions, run first
    compile_command(sources_dir, out, fmi) -> [argv]   # the shared library, strict flags
    FMI_HEADERS                                        # the official FMI headers (BSD)

Like every back end it reads only the IR (and the parameters its caller computed).
"""

from __future__ import annotations

from pathlib import Path

from ...._common import CodegenError
from ....ir.map import MappedProgram
from ... import cfun, cfun_build
from .. import _build
from .._emit import CEmitter, emit_module
from ._model import (
    FIXED_NOTE,
    TUNABLE_NOTE,
    FmuParameter,
    FmuVar,
    build_description,
    c_model,
    guid,
    model_description_2,
    model_description_3,
    model_identifier,
    source_files,
    variables,
)

HERE = Path(__file__).resolve().parent
FMI_HEADERS = HERE / "fmi"  # fmi2*.h, fmi3*.h and their licence (LICENSE.txt)
RUNTIME = HERE / "runtime"
C_RUNTIME = HERE.parent / "runtime"

# the generated program's files, as the C back end writes them
PROGRAM_FILES = ("dualflow_rt.h", "dualflow_rt.c", "dualflow_hal.h")
FMU_FILES = ("df_fmu.h", "df_fmu.c")


def binary_dir(fmi: int) -> str:
    return "binaries/linux64" if fmi == 2 else "binaries/x86_64-linux"


def fmu_files(
    mapped: MappedProgram,
    fmi: int,
    parameters: list[FmuParameter],
    provenance: bool = True,
) -> dict[str, str]:
    """The FMU's text files by archive path: `modelDescription.xml` and `sources/` (the
    program, its runtime, the FMU core and wrapper, `buildDescription.xml` for FMI 3);
    the shared library is compiled from `sources/` (`compile_command`)."""
    if fmi not in (2, 3):
        raise CodegenError(f"FMI version {fmi} is not 2 or 3")
    header, source = emit_module(CEmitter(mapped.seq, mapped, provenance))
    src: dict[str, str] = {"program.h": header, "program.c": source}
    uses = cfun.used(mapped.seq)
    if uses:  # imported C functions: their sources, compiled apart (`cfun_commands`)
        src.update(cfun.files(uses))
        src["program.c"] = source.replace(
            '#include "program.h"\n', '#include "program.h"\n#include "csrc/dfc_decls.h"\n', 1
        )
    for name in PROGRAM_FILES:
        src[name] = (C_RUNTIME / name).read_text(encoding="utf-8")
    for name in (*FMU_FILES, "df_fmi2.c" if fmi == 2 else "df_fmi3.c"):
        src[name] = (RUNTIME / name).read_text(encoding="utf-8")
    vs = variables(mapped, parameters)
    token = guid(mapped, vs, src, fmi)
    src.update(c_model(mapped, vs, token, fmi))
    files = {f"sources/{k}": v for k, v in src.items()}
    if fmi == 2:
        files["modelDescription.xml"] = model_description_2(mapped, vs, token)
    else:
        files["modelDescription.xml"] = model_description_3(mapped, vs, token)
        files["sources/buildDescription.xml"] = build_description(
            mapped, sorted(n for n in src if _is_wrapper(n))
        )
    return files


def _is_wrapper(name: str) -> bool:
    """An imported C function's generated wrapper (`csrc/dfc_<digest>.c`), the unit its
    source is compiled as (codegen/backends/cfun.py)."""
    return name.startswith(f"csrc/{cfun.PREFIX}") and name.endswith(".c")


def _wrappers(sources: Path) -> list[Path]:
    csrc = sources / "csrc"
    return sorted(csrc.glob(f"{cfun.PREFIX}*.c")) if csrc.is_dir() else []


def cfun_commands(sources: Path) -> list[list[str]]:
    """The commands compiling the imported C functions of an FMU's `sources/` (none for
    most programs), each apart with the fixed flags of imported sources
    (codegen/backends/cfun_build.py, as `dualflow gen`'s Makefile does), into the objects
    `compile_command` links; run them first."""
    return [
        [cfun_build.CC, *cfun_build.USER_FLAGS, "-c", str(w), "-o", str(w.with_suffix(".o"))]
        for w in _wrappers(sources)
    ]


def compile_command(sources: Path, out: Path, fmi: int, headers: Path = FMI_HEADERS) -> list[str]:
    """gcc with the C back end's strict flags (docs/codegen_c.md, "Build"), building the
    FMU's shared library from its `sources/`; the FMI headers as system headers (they
    are the standard's, not ours to warn about). The objects of imported C functions
    (`cfun_commands`, run before) are linked in."""
    names = [str(sources / f) for f in source_files(fmi)]
    names += [str(w.with_suffix(".o")) for w in _wrappers(sources)]
    return [
        _build.CC,
        *_build.STRICT,
        *_build.OPT,
        *_build.POSIX,
        "-fPIC",
        "-shared",
        f"-I{sources}",
        "-isystem",
        str(headers),
        *names,
        "-o",
        str(out),
        *_build.LIBS,
    ]


__all__ = [
    "FIXED_NOTE",
    "FMI_HEADERS",
    "TUNABLE_NOTE",
    "FmuParameter",
    "FmuVar",
    "binary_dir",
    "cfun_commands",
    "compile_command",
    "fmu_files",
    "model_identifier",
    "variables",
]
