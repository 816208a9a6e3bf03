"""What the importer checks by compiling an imported C source (docs/language.md §13.5):
it compiles (CI023), it keeps no state of its own (CI020: no writable static or global
variable), it defines no external function the header does not declare (CI022), and it
calls nothing outside the C math library (CI021).

The source is user text: it is compiled in a child process with a timeout and a memory
limit, with the fixed flags of codegen/backends/cfun_build.py, in a temporary directory,
under its own file names (checked by blocks.cimport.write_bundle's rule); `nm` reads the
object's symbols.
"""

from __future__ import annotations

import resource
import subprocess
import tempfile
from pathlib import Path

from blocks.cimport import CDiagnostic, write_bundle

from .backends.cfun_build import CC, USER_FLAGS

TIMEOUT = 60.0
MEMORY = 1 << 30  # bytes of address space for the compiler

# what an imported function may call: <math.h>, and what gcc emits for copies
ALLOWED = frozenset(
    """acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1
    log log10 log1p log2 logb frexp ldexp modf scalbn ilogb pow sqrt cbrt hypot erf erfc
    tgamma lgamma ceil floor trunc round lround llround nearbyint rint lrint llrint fmod
    remainder remquo copysign nan nextafter fdim fmax fmin fma fabs memcpy memset memmove
    __isnan __isinf __finite __fpclassify""".split()  # noqa: SIM905
)


def _limits() -> None:  # pragma: no cover - runs in the child
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))
    resource.setrlimit(resource.RLIMIT_CPU, (int(TIMEOUT), int(TIMEOUT)))


def check_source(
    header_name: str, header: str, source_name: str, source: str, functions: list[str]
) -> list[CDiagnostic]:
    """The refusals of the source whose header declares `functions` (every prototype)."""
    with tempfile.TemporaryDirectory(prefix="dualflow-cimport-") as tmp:
        try:
            digest = write_bundle(Path(tmp), header_name, header, source_name, source)
        except ValueError as exc:
            return [CDiagnostic("CI023", str(exc))]
        src = Path(tmp) / digest / source_name
        obj = Path(tmp) / "check.o"
        cmd = [CC, *USER_FLAGS, "-c", str(src), "-o", str(obj)]
        try:
            proc = subprocess.run(
                cmd,
                capture_output=True,
                text=True,
                timeout=TIMEOUT,
                check=False,
                preexec_fn=_limits,
                cwd=tmp,
            )
        except subprocess.TimeoutExpired:
            return [CDiagnostic("CI023", f"the compiler took longer than {TIMEOUT:.0f} s")]
        if proc.returncode != 0:
            text = (proc.stdout + proc.stderr).replace(tmp + "/" + digest + "/", "")
            return [CDiagnostic("CI023", "the source does not compile:\n" + text[:2000])]
        nm = subprocess.run(
            ["nm", "-P", str(obj)], capture_output=True, text=True, timeout=TIMEOUT, check=False
        )
    out: list[CDiagnostic] = []
    for line in nm.stdout.splitlines():
        parts = line.split()
        if len(parts) < 2:
            continue
        name, kind = parts[0], parts[1]
        if kind in "DdBbCGgSsVv" or kind in ("C",):
            where = "global" if kind.isupper() else "static"
            out.append(
                CDiagnostic(
                    "CI020",
                    f"the {where} variable `{name}` is state the diagram cannot see: keep "
                    "state in an `/* inout */` parameter, constants `static const`",
                    parameter=name,
                )
            )
        elif kind == "T" and name not in functions:
            out.append(
                CDiagnostic(
                    "CI022",
                    f"the function `{name}` is external but not in the header: make it "
                    "`static` (or declare it in the header to import it too)",
                    parameter=name,
                )
            )
        elif kind == "U" and name not in ALLOWED:
            out.append(
                CDiagnostic(
                    "CI021",
                    f"the source calls `{name}`: an imported function may call only the C "
                    "math library (no I/O, no allocation, no clock: it must be a function "
                    "of its inputs)",
                    parameter=name,
                )
            )
    return out
