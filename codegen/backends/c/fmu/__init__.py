"""The FMU output of the C back end (docs/fmu.md): a mapped sequential program → the
files of a co-simulation FMU, FMI 2.0 or 3.0. The program's C is the C back end's own
(`emit_module`: program.c / program.h, the runtime `dualflow_rt`), unchanged; what is
added is a HAL over the FMU's variables and the FMI wrapper (`runtime/`), and the
variables' table and model description drawn from the IR (`_model.py`).

    fmu_files(mapped, fmi, parameters, provenance=True) -> {archive path: text}
    compile_command(sources_dir, out, fmi) -> [argv]   # the shared library, strict flags
    FMI_HEADERS                                        # the official FMI headers (BSD)

Like every back end it reads only the IR (and the parameters its caller computed).
"""

from __future__ import annotations

from pathlib import Path

from ...._common import CodegenError
from ....ir.map import MappedProgram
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
        files["sources/buildDescription.xml"] = build_description(mapped)
    return files


def compile_command(sources: Path, out: Path, fmi: int, headers: Path = FMI_HEADERS) -> list[str]:
    """gcc with the C back end's strict flags (docs/codegen_c.md, "Build"), building the
    FMU's shared library from its `sources/`; the FMI headers as system headers (they
    are the standard's, not ours to warn about)."""
    names = [str(sources / f) for f in source_files(fmi)]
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
    "compile_command",
    "fmu_files",
    "model_identifier",
    "variables",
]
