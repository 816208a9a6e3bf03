"""Bounds on what one request may ask of the server (docs/api.md "Bounds").

    JsonGuard                  ASGI middleware: every JSON request body is read once more
                               before the app sees it and refused with 422 when a number is
                               not finite (NaN, Infinity, 1e400), a string holds a lone
                               surrogate (not Unicode text), the nesting is deeper
                               than `max_json_depth` or it holds more than `max_json_values`
                               values; the refusal names the field (`body/...`)
    resolve_mapping(s, m)      the mapping a generate or run request names, checked against
                               `max_processors` and `mappings_dir` (422/404 otherwise): what
                               `codegen.compile_program` is given
    check_duration(s, d)       a scenario's duration is finite and at most
                               `max_run_duration_s` (422 otherwise)

The checks cost time proportional to the request, never to a number inside it.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from starlette.types import ASGIApp, Receive, Scope, Send

from .errors import ApiError, ErrorDetail, ErrorInfo, error_response, replaying
from .settings import Settings

# The mapping names a request may give: the built-in ones, `multi:N`, or a mapping file's
# name (looked up in `mappings_dir`). The number's size is checked against the setting.
MAPPING_PATTERN = r"^(sequential|single|multi(:[0-9]{1,9})?|[A-Za-z0-9_\-]{1,64}(\.json)?)$"
MAPPING_DESCRIPTION = (
    "sequential, single, multi (one processor per device and one more), multi:N (N from 1 to"
    " the server's max_processors, 64 by default) or the name of a mapping file in the"
    " server's mappings_dir (NAME or NAME.json; docs/api.md, Bounds)"
)
_MULTI = re.compile(r"^multi:([0-9]{1,9})$")
_FILE = re.compile(r"^([A-Za-z0-9_\-]{1,64})(\.json)?$")
# A mapping file is small: a list of tasks, each a few patterns.
MAX_MAPPING_FILE_BYTES = 1024 * 1024


def _refuse_mapping(message: str, rule: str, status: int = 422) -> ApiError:
    code = "unknown_mapping" if status == 404 else "invalid_mapping"
    return ApiError(status, code, message, element="mapping", rule=rule)


def resolve_mapping(settings: Settings, mapping: str) -> str:
    """The mapping to compile with: a built-in name as it is, a file's absolute path."""
    if mapping in ("sequential", "single", "multi"):
        return mapping
    multi = _MULTI.match(mapping)
    if multi:
        n = int(multi.group(1))
        if not 1 <= n <= settings.max_processors:
            raise _refuse_mapping(
                f"multi:N takes from 1 to {settings.max_processors} processors"
                f" (max_processors), not {n}",
                "max_processors",
            )
        return mapping
    file = _FILE.match(mapping)
    if not file:
        raise _refuse_mapping(
            f"unknown mapping {mapping[:80]!r}: use sequential, single, multi[:N] or the name"
            " of a mapping file",
            "mapping_name",
        )
    if settings.mappings_dir is None:
        raise _refuse_mapping(
            f"no mapping file {mapping!r}: this server reads no mapping files (mappings_dir"
            " is not set); use sequential, single or multi[:N]",
            "mappings_dir",
            404,
        )
    path = (Path(settings.mappings_dir) / f"{file.group(1)}.json").resolve()
    if not path.is_file():
        raise _refuse_mapping(f"no mapping file {mapping!r} in mappings_dir", "mappings_dir", 404)
    if path.stat().st_size > MAX_MAPPING_FILE_BYTES:
        raise _refuse_mapping(
            f"the mapping file {mapping!r} is larger than {MAX_MAPPING_FILE_BYTES} bytes",
            "mapping_file",
        )
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise _refuse_mapping(
            f"cannot read the mapping file {mapping!r}: {exc}", "mapping_file"
        ) from None
    processors = data.get("processors", 1) if isinstance(data, dict) else 1
    if not isinstance(processors, int) or not 1 <= processors <= settings.max_processors:
        raise _refuse_mapping(
            f"the mapping file {mapping!r} asks for {processors!r} processors; from 1 to"
            f" {settings.max_processors} (max_processors)",
            "max_processors",
        )
    return str(path)


def check_duration(settings: Settings, duration: float) -> None:
    if not math.isfinite(duration) or not 0 < duration <= settings.max_run_duration_s:
        raise ApiError(
            422,
            "invalid_scenario",
            f"a run simulates from 0 to {settings.max_run_duration_s:g} s"
            f" (max_run_duration_s), not {duration:g} s",
            element="scenario/duration",
            rule="max_run_duration_s",
        )


# --------------------------------------------------------------------------------------
# Request bodies


class _NotFinite(float):
    """A number the JSON text holds that is not a finite float (NaN, Infinity, 1e400)."""

    text: str

    def __new__(cls, text: str) -> _NotFinite:
        self = super().__new__(cls, "nan")
        self.text = text
        return self


def _parse_float(text: str) -> float:
    value = float(text)
    return value if math.isfinite(value) else _NotFinite(text)


def _parse_int(text: str) -> int | float:
    if len(text) > 4000:  # Python refuses longer ones (int_max_str_digits) with ValueError
        return _NotFinite(text[:20] + "…")
    return int(text)


class BodyRefused(Exception):
    def __init__(self, location: str, rule: str, message: str) -> None:
        super().__init__(message)
        self.location = location
        self.rule = rule
        self.message = message


def _text_problem(text: str) -> str | None:
    if text.isascii():
        return None
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return "a lone surrogate (not a Unicode character)"
    return None


def check_json(data: Any, *, max_depth: int, max_values: int) -> None:
    """Raise BodyRefused for the first thing a body may not hold (iteratively: a deep
    body cannot exhaust the stack here)."""
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(data, ())]
    values = 0
    while stack:
        value, path = stack.pop()
        values += 1
        if values > max_values:
            raise BodyRefused(
                "body", "max_json_values", f"the body holds more than {max_values} values"
            )
        if len(path) > max_depth:
            raise BodyRefused(
                _where(path),
                "max_json_depth",
                f"arrays and objects nest deeper than {max_depth} levels (max_json_depth)",
            )
        if isinstance(value, dict):
            for key, item in value.items():
                problem = _text_problem(key)
                if problem:
                    raise BodyRefused(_where(path), "text", f"a member name holds {problem}")
                stack.append((item, (*path, key)))
        elif isinstance(value, list):
            stack.extend((item, (*path, i)) for i, item in enumerate(value))
        elif isinstance(value, _NotFinite):
            raise BodyRefused(
                _where(path),
                "finite_number",
                f"numbers are finite (no NaN, Infinity or overflow): {value.text[:40]}",
            )
        elif isinstance(value, str):
            problem = _text_problem(value)
            if problem:
                raise BodyRefused(_where(path), "text", f"the text holds {problem}")


def _where(path: tuple[str | int, ...]) -> str:
    return "/".join(["body", *(str(p) for p in path)])


def parse_guarded(body: bytes, *, max_depth: int, max_values: int) -> None:
    """Check a JSON body (BodyRefused); a body that is not JSON is left to the app."""
    try:
        data = json.loads(
            body,
            parse_float=_parse_float,
            parse_int=_parse_int,
            parse_constant=_NotFinite,
        )
    except RecursionError:
        raise BodyRefused(
            "body", "max_json_depth", f"arrays and objects nest deeper than {max_depth} levels"
        ) from None
    except ValueError:
        return  # not JSON (or not UTF-8): FastAPI answers 400/422 as usual
    check_json(data, max_depth=max_depth, max_values=max_values)


class JsonGuard:
    """Refuse JSON request bodies that `check_json` refuses (422 `invalid_value`). Sits
    inside `errors.BodySizeLimit`, so the body it reads is already bounded in size."""

    def __init__(self, app: ASGIApp, max_depth: int, max_values: int) -> None:
        self.app = app
        self.max_depth = max_depth
        self.max_values = max_values

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        chunks: list[bytes] = []
        while True:
            message = await receive()
            if message["type"] != "http.request":
                return
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        if body:
            try:
                parse_guarded(body, max_depth=self.max_depth, max_values=self.max_values)
            except BodyRefused as exc:
                info = ErrorInfo(
                    code="invalid_value",
                    message=f"invalid request at {exc.location}: {exc.message}",
                    element=exc.location,
                    rule=exc.rule,
                    details=[ErrorDetail(location=exc.location, message=exc.message)],
                )
                await error_response(422, info)(scope, receive, send)
                return
        await self.app(scope, replaying(body, receive), send)
