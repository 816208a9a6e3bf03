"""Code generation over HTTP: the generated files, task table and schedulability report
of a stored program revision, and the generated directory as a zip.

    POST /api/programs/{name}/generate      {revision?, language, mapping, scenario?}
    GET  /api/programs/{name}/generate.zip  ?revision&language&mapping&scenario
    GET  /api/programs/{name}/generate.fmu  ?revision&mapping&fmi&scenario   (docs/fmu.md)

Generation writes text only; the generated code is never imported or run by the server
(runs start a child process: server/routers/runs.py; an FMU's library is compiled by gcc
in a child process with time and memory limits, never loaded here).
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from pydantic import BaseModel, ConfigDict, Field

from blocks import Document, LibraryLoader, document_from_json
from codegen import BACKENDS, CheckFailed, CodegenError, Compiled, compile_program

from ..bounds import MAPPING_DESCRIPTION, MAPPING_PATTERN, resolve_mapping
from ..errors import ERROR_RESPONSES, ApiError
from ..genpool import Generated, GeneratePool, generate_here
from ..pool import CpuSlot, busy_responses
from ..settings import DEFAULT_EXAMPLES, Settings
from ..storage import NotFound, Storage
from ._documents import NamePath, RevisionQuery
from .deps import LoaderDep, SettingsDep, StorageDep

router = APIRouter(prefix="/api/programs", tags=["codegen"], responses=ERROR_RESPONSES)

SCENARIO_PATTERN = r"^[A-Za-z0-9_\-]{1,64}$"
# The OpenAPI names the languages; any other is refused by `check_language` (422
# `unknown_language`), in the order the refusals always came.
LANGUAGES: dict[str, Any] = {"enum": sorted(BACKENDS)}
LANGUAGE_HELP = "the back end: " + ", ".join(sorted(BACKENDS))


class GenerateRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    revision: int | None = Field(None, ge=1, le=2**53)
    language: str = Field(
        "python", max_length=32, description=LANGUAGE_HELP, json_schema_extra=LANGUAGES
    )
    mapping: str = Field(
        "sequential", max_length=69, pattern=MAPPING_PATTERN, description=MAPPING_DESCRIPTION
    )
    scenario: str | None = Field(
        None,
        max_length=64,
        pattern=SCENARIO_PATTERN,
        description="fold this scenario's attributes in",
    )


class GeneratedFile(BaseModel):
    path: str
    bytes: int


class GenerateResult(BaseModel):
    program: str
    revision: int
    language: str
    mapping: str
    main: str
    files: list[GeneratedFile]
    tasks: list[dict[str, Any]]
    processors: list[dict[str, Any]]
    passes: list[dict[str, Any]]


# --------------------------------------------------------------------------------------
# Helpers shared with the runs router (no HTTP here beyond ApiError)


def check_failed_error(exc: CheckFailed) -> ApiError:
    """A program that fails its check, as the API answers it: 422 `check_failed` naming
    the first error's element and code, the errors (up to 50) in the details."""
    errors = [d for d in exc.diagnostics if d.severity == "error"]
    return ApiError(
        422,
        "check_failed",
        exc.message,
        element=str(errors[0].ref) if errors else None,
        rule=errors[0].code if errors else None,
        details=[(str(d.ref), d.format()) for d in errors[:50]],
    )


def scenarios_dir(settings: Settings) -> Path:
    return Path(settings.examples_dir or DEFAULT_EXAMPLES) / "scenarios"


def scenario_file(settings: Settings, name: str) -> Path:
    path = scenarios_dir(settings) / f"{name}.json"
    if not path.is_file():
        raise ApiError(
            404, "unknown_scenario", f"no scenario {name!r}", element=name, rule="scenario"
        )
    return path


def check_language(language: str) -> None:
    if language not in BACKENDS:
        raise ApiError(
            422,
            "unknown_language",
            f"no back end for language {language!r} (have: {', '.join(sorted(BACKENDS))})",
            element="language",
            rule="language",
        )


def load_program(storage: Storage, name: str, revision: int | None) -> tuple[Document, int]:
    rev = storage.get_revision("program", name, revision)  # NotFound → 404
    return document_from_json(rev.data), rev.meta.revision


def compile_or_refuse(
    doc: Document,
    *,
    language: str,
    mapping: str,
    overrides: dict[str, str],
    loader: LibraryLoader,
) -> Compiled:
    check_language(language)
    try:
        return compile_program(
            doc, language=language, mapping=mapping, overrides=overrides, loader=loader
        )
    except CheckFailed as exc:
        raise check_failed_error(exc) from None
    except (CodegenError, ValueError, KeyError) as exc:
        text = str(exc)
        code = "invalid_mapping" if "mapping" in text.lower() else "codegen_failed"
        raise ApiError(422, code, text, element="mapping", rule=code) from None


def _overrides(settings: Settings, scenario: str | None) -> dict[str, str]:
    if scenario is None:
        return {}
    from codegen.runs import scenario_overrides

    return scenario_overrides(scenario_file(settings, scenario))[0]


def _generate(
    storage: Storage,
    settings: Settings,
    pool: GeneratePool | None,
    name: str,
    req: GenerateRequest,
) -> Generated:
    # In a child process when the app has a generate pool (`dualflow serve`,
    # server/genpool.py), so that reads are not held up by this work; else here. The
    # refusals come in the order they always did: the program, the mapping, the
    # scenario, the language, the check.
    latest = storage.latest_revision("program", name)  # NotFound → 404
    if req.revision is not None and req.revision > latest:  # numbered without gaps
        raise NotFound("program", name, req.revision)
    kw: dict[str, Any] = {
        "language": req.language,
        "mapping": resolve_mapping(settings, req.mapping),
        "overrides": _overrides(settings, req.scenario),
    }
    check_language(req.language)
    if pool is None:
        return generate_here(storage, name, req.revision, **kw)
    return pool.generate(name, req.revision, **kw)


def _pool(request: Request) -> GeneratePool | None:
    pool: GeneratePool | None = getattr(request.app.state, "generate_pool", None)
    return pool


# --------------------------------------------------------------------------------------
# Routes


@router.post(
    "/{name}/generate",
    operation_id="generateProgram",
    summary="Generate code for a program revision",
    responses=busy_responses(),
)
def generate_program(
    name: NamePath,
    body: GenerateRequest,
    storage: StorageDep,
    settings: SettingsDep,
    request: Request,
    _cpu: CpuSlot,
) -> GenerateResult:
    generated = _generate(storage, settings, _pool(request), name, body)
    return GenerateResult(
        program=name,
        revision=generated.revision,
        language=body.language,
        mapping=body.mapping,
        main=BACKENDS[body.language].main,
        files=[
            GeneratedFile(path=p, bytes=len(t.encode("utf-8")))
            for p, t in sorted(generated.files.items())
        ],
        tasks=generated.tasks,
        processors=generated.processors,
        passes=[{"pass": n, "s": s} for n, s in generated.timings],
    )


@router.get(
    "/{name}/generate.zip",
    operation_id="generateProgramZip",
    summary="The generated directory as a zip",
    response_class=Response,
    responses={200: {"content": {"application/zip": {}}}, **busy_responses()},
)
def generate_program_zip(
    name: NamePath,
    storage: StorageDep,
    settings: SettingsDep,
    request: Request,
    _cpu: CpuSlot,
    revision: RevisionQuery = None,
    language: Annotated[
        str, Query(max_length=32, description=LANGUAGE_HELP, json_schema_extra=LANGUAGES)
    ] = "python",
    mapping: Annotated[
        str, Query(max_length=69, pattern=MAPPING_PATTERN, description=MAPPING_DESCRIPTION)
    ] = "sequential",
    scenario: Annotated[str | None, Query(max_length=64, pattern=SCENARIO_PATTERN)] = None,
) -> Response:
    req = GenerateRequest(revision=revision, language=language, mapping=mapping, scenario=scenario)
    generated = _generate(storage, settings, _pool(request), name, req)
    top = f"{name}-r{generated.revision}-{language}"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for path, text in sorted(generated.files.items()):
            zf.writestr(f"{top}/{path}", text)
    return Response(
        buf.getvalue(),
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="{top}.zip"'},
    )


@router.get(
    "/{name}/generate.fmu",
    operation_id="generateProgramFmu",
    summary="The program's controller as a co-simulation FMU (FMI 2.0 or 3.0)",
    description="The C back end's FMU (docs/fmu.md): the generated C and an FMI wrapper in "
    "`sources/`, a Linux x86-64 shared library compiled by gcc in a child process with time "
    "and memory limits, `modelDescription.xml`. A program with errors is refused (422 "
    "`check_failed`).",
    response_class=Response,
    responses={200: {"content": {"application/octet-stream": {}}}, **busy_responses()},
)
def generate_program_fmu(
    name: NamePath,
    storage: StorageDep,
    settings: SettingsDep,
    loader: LoaderDep,
    _cpu: CpuSlot,
    revision: RevisionQuery = None,
    mapping: Annotated[
        str, Query(max_length=69, pattern=MAPPING_PATTERN, description=MAPPING_DESCRIPTION)
    ] = "sequential",
    fmi: Annotated[int, Query(ge=2, le=3, description="FMI version: 2 or 3")] = 2,
    scenario: Annotated[str | None, Query(max_length=64, pattern=SCENARIO_PATTERN)] = None,
) -> Response:
    import tempfile

    from codegen.fmu import FmuBuildError, build_fmu

    doc, rev = load_program(storage, name, revision)
    overrides = _overrides(settings, scenario)
    resolved = resolve_mapping(settings, mapping)
    with tempfile.TemporaryDirectory(prefix="dualflow-fmu-api-") as tmp:
        out = Path(tmp) / "program.fmu"
        try:
            build_fmu(doc, out, mapping=resolved, fmi=fmi, overrides=overrides, loader=loader)
        except CheckFailed as exc:
            raise check_failed_error(exc) from None
        except FmuBuildError as exc:  # gcc refused generated code: ours, not the request's
            raise ApiError(500, "fmu_build_failed", str(exc)[:2000], rule="fmu") from None
        except (CodegenError, ValueError, KeyError) as exc:
            text = str(exc)
            code = "invalid_mapping" if "mapping" in text.lower() else "codegen_failed"
            raise ApiError(422, code, text, element="mapping", rule=code) from None
        data = out.read_bytes()
    top = f"{name}-r{rev}-fmi{fmi}"
    return Response(
        data,
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="{top}.fmu"'},
    )
