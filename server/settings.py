"""Server settings: strict, immutable, with sensible defaults for one engineer's machine.

    host            127.0.0.1 (never all interfaces unless asked)
    port            8000
    database        var/dualflow.db (relative to the working directory), or a
                    `sqlite:///relative/path` / `sqlite:////absolute/path` URL, or a
                    `postgresql://user@host/db` URL (server/storage_pg.py, docs/deploy.md)
    max_body_bytes  5 MiB
    examples_dir    the project's examples/ (seeded into a fresh database); None = no seeding
    view3d_port     8081: the 3D view's viser server (127.0.0.1; 0 = any free port; a busy
                    port makes viser try the next ones)
    max_event_streams   64: document event streams open at once (GET …/events); more: 429
    max_event_replay    1000: revisions one stream replays on resumption; more: `reset`
    event_poll_s        0.2: how often a stream looks for new revisions in the database
    event_heartbeat_s   15: a comment on an idle stream this often (proxies keep it open)
    max_drawing_blocks  10000: blocks (data-flow and control-flow nodes) of the parts one
                    drawing (drawing.svg / drawing.pdf) may hold; more: 413 (a drawing
                    costs about 0.6-1.8 KB of SVG per block, docs/performance.md)
    allowed_hosts   []: more Host names the server answers to, besides the bound address,
                    localhost, 127.0.0.1 and [::1] (each with the port); `name` or
                    `name:port` (docs/security.md)
    auth            False: user accounts and tokens required on every API route; required
                    when `host` is not a loopback address (docs/security.md)
    session_hours   12: how long a login in the editor lasts
    secure_cookie   False: the session cookie only over https (behind a TLS proxy)
    max_processors      64: the most processors a mapping may ask for (`multi:N`, a file)
    mappings_dir        None: where mapping files are read from, by name (`NAME` or
                        `NAME.json`); None = no mapping files over HTTP
    max_run_duration_s  3600: the longest scenario a run may simulate (simulated seconds)
    max_json_depth      64: nesting of arrays and objects in a request body
    max_json_values     1,000,000: values (numbers, strings, …) in a request body
    cpu_workers         2: requests doing CPU-heavy work (check, generate, drawings,
                        starting a run) at once
    cpu_queue           8: such requests waiting for a worker; more: 503 `server_busy`
    generate_processes  0: child processes generating code for generate requests (POST
                        …/generate, generate.zip; server/genpool.py), 0 = in the server's
                        own process; `dualflow serve` makes it cpu_workers unless
                        DUALFLOW_GENERATE_PROCESSES says otherwise (the database must be
                        one the server opened itself)
    gil_switch_ms       0.1: the interpreter's thread switch interval under `dualflow serve`
                        (`sys.setswitchinterval`; Python's default is 5 ms): how long a
                        request thread waits at most for a CPU-heavy one to let it run
                        (docs/performance.md, "API under load")
    document_cache_bytes    160 MiB: canonical text of the latest revisions kept in memory
                        for edits (server/doccache.py; the trees take about 3x that)
    inline_check_max_bytes  4 MiB: documents up to this size are checked in the answer to
                        an edit; larger ones in the background (server/checks.py)
    background_check_max_bytes  16 MiB: larger documents are checked only on request
                        (GET …/check), never automatically
    max_sweep_runs      10,000: runs of one sweep (POST /api/sweeps; docs/sweeps.md)
    sweep_workers       0: processes of the local engine running a sweep (0: one per core)
    max_sweeps          16: sweeps kept (running or finished); one runs at a time, a second
                        is 429 `sweep_running`

`Settings(...)` is the defaults and what it is given, nothing else. `Settings.from_env`
adds the environment (pydantic-settings): each setting that has a variable names it as its
validation alias, DUALFLOW_HOST, DUALFLOW_PORT, DUALFLOW_DB, DUALFLOW_MAX_BODY_BYTES,
DUALFLOW_EXAMPLES (empty = none), DUALFLOW_VIEW3D_PORT, DUALFLOW_MAX_EVENT_STREAMS,
DUALFLOW_MAX_EVENT_REPLAY, DUALFLOW_MAX_DRAWING_BLOCKS, DUALFLOW_ALLOWED_HOSTS (a JSON
list), DUALFLOW_AUTH, DUALFLOW_SECURE_COOKIE, DUALFLOW_MAX_PROCESSORS, DUALFLOW_MAPPINGS
(empty = none), DUALFLOW_MAX_RUN_DURATION_S, DUALFLOW_MAX_JSON_DEPTH, DUALFLOW_MAX_JSON_VALUES,
DUALFLOW_CPU_WORKERS, DUALFLOW_CPU_QUEUE, DUALFLOW_GENERATE_PROCESSES, DUALFLOW_GIL_SWITCH_MS,
DUALFLOW_MAX_SWEEP_RUNS, DUALFLOW_SWEEP_WORKERS, DUALFLOW_MAX_SWEEPS (docs/api.md "Storage and
settings", "Bounds");
the timings and `view3d_at_startup` have none (the timings are for tests). A bad value from the
environment is a `ValidationError` (a `ValueError`) that names the variable.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, field_validator
from pydantic.fields import FieldInfo
from pydantic_settings import (
    BaseSettings,
    EnvSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

PROJECT_DIR = Path(__file__).resolve().parent.parent
DEFAULT_DATABASE = "var/dualflow.db"
DEFAULT_EXAMPLES = str(PROJECT_DIR / "examples")
MIB = 1024 * 1024

Port = Annotated[int, Field(ge=0, le=65535)]


def _variable(name: str) -> Any:
    """The environment variable of a setting (read by `Settings.from_env` only)."""
    return Field(validation_alias=name)


class Settings(BaseSettings):
    model_config = SettingsConfigDict(
        strict=True,
        extra="forbid",
        frozen=True,
        validate_by_name=True,  # Settings(port=...) as well as the variable's name
        case_sensitive=True,  # DUALFLOW_PORT, not dualflow_port
    )

    host: Annotated[str, _variable("DUALFLOW_HOST")] = "127.0.0.1"
    port: Annotated[Port, _variable("DUALFLOW_PORT")] = 8000
    database: Annotated[str, Field(min_length=1), _variable("DUALFLOW_DB")] = DEFAULT_DATABASE
    max_body_bytes: Annotated[int, Field(ge=1024), _variable("DUALFLOW_MAX_BODY_BYTES")] = 5 * MIB
    examples_dir: Annotated[str | None, _variable("DUALFLOW_EXAMPLES")] = DEFAULT_EXAMPLES
    view3d_port: Annotated[Port, _variable("DUALFLOW_VIEW3D_PORT")] = 8081
    # `dualflow serve` starts the viser server with the app; tests' apps start it on use
    view3d_at_startup: bool = False
    max_event_streams: Annotated[
        int, Field(ge=1, le=10_000), _variable("DUALFLOW_MAX_EVENT_STREAMS")
    ] = 64
    max_event_replay: Annotated[
        int, Field(ge=1, le=1_000_000), _variable("DUALFLOW_MAX_EVENT_REPLAY")
    ] = 1000
    max_drawing_blocks: Annotated[
        int, Field(ge=1, le=10_000_000), _variable("DUALFLOW_MAX_DRAWING_BLOCKS")
    ] = 10_000
    event_poll_s: Annotated[float, Field(gt=0, le=10)] = 0.2
    # Large documents (server/doccache.py, server/checks.py, docs/api.md "Large documents")
    document_cache_bytes: Annotated[int, Field(ge=0, le=2**40)] = 160 * MIB
    inline_check_max_bytes: Annotated[int, Field(ge=0, le=2**40)] = 4 * MIB
    background_check_max_bytes: Annotated[int, Field(ge=0, le=2**40)] = 16 * MIB
    # Bounds on the work of one request (server/bounds.py, server/pool.py)
    max_processors: Annotated[int, Field(ge=1, le=4096), _variable("DUALFLOW_MAX_PROCESSORS")] = 64
    mappings_dir: Annotated[str | None, _variable("DUALFLOW_MAPPINGS")] = None
    max_run_duration_s: Annotated[
        float, Field(gt=0, le=1e6, allow_inf_nan=False), _variable("DUALFLOW_MAX_RUN_DURATION_S")
    ] = 3600.0
    max_json_depth: Annotated[int, Field(ge=16, le=1000), _variable("DUALFLOW_MAX_JSON_DEPTH")] = 64
    max_json_values: Annotated[
        int, Field(ge=1000, le=100_000_000), _variable("DUALFLOW_MAX_JSON_VALUES")
    ] = 1_000_000
    cpu_workers: Annotated[int, Field(ge=1, le=256), _variable("DUALFLOW_CPU_WORKERS")] = 2
    cpu_queue: Annotated[int, Field(ge=0, le=10_000), _variable("DUALFLOW_CPU_QUEUE")] = 8
    generate_processes: Annotated[
        int, Field(ge=0, le=256), _variable("DUALFLOW_GENERATE_PROCESSES")
    ] = 0
    gil_switch_ms: Annotated[
        float, Field(gt=0, le=100, allow_inf_nan=False), _variable("DUALFLOW_GIL_SWITCH_MS")
    ] = 0.1
    max_sweep_runs: Annotated[
        int, Field(ge=1, le=100_000), _variable("DUALFLOW_MAX_SWEEP_RUNS")
    ] = 10_000
    sweep_workers: Annotated[int, Field(ge=0, le=256), _variable("DUALFLOW_SWEEP_WORKERS")] = 0
    max_sweeps: Annotated[int, Field(ge=1, le=1000), _variable("DUALFLOW_MAX_SWEEPS")] = 16
    event_heartbeat_s: Annotated[float, Field(gt=0, le=300)] = 15.0
    allowed_hosts: Annotated[
        list[Annotated[str, Field(min_length=1, max_length=255)]],
        _variable("DUALFLOW_ALLOWED_HOSTS"),
    ] = []
    auth: Annotated[bool, _variable("DUALFLOW_AUTH")] = False
    session_hours: Annotated[float, Field(gt=0, le=24 * 365)] = 12.0
    secure_cookie: Annotated[bool, _variable("DUALFLOW_SECURE_COOKIE")] = False

    @field_validator("examples_dir", "mappings_dir", mode="before")
    @classmethod
    def _empty_is_none(cls, value: Any) -> Any:
        return None if value == "" else value  # DUALFLOW_EXAMPLES= seeds nothing, and so on

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        return (init_settings,)  # no environment, .env file or secrets behind the caller's back

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, **overrides: Any) -> Settings:
        """Defaults, then DUALFLOW_* variables, then the explicit overrides (None values
        in `overrides` are ignored, so CLI options that were not given keep the rest)."""
        given = {name: value for name, value in overrides.items() if value is not None}
        variables = _Variables(cls, os.environ if environ is None else environ)()
        setting_of = {
            f.validation_alias: name for name, f in cls.model_fields.items() if f.validation_alias
        }
        # keyed by the variable, so that a bad value is reported under the variable's name
        from_environment = {
            variable: value
            for variable, value in variables.items()
            if setting_of[variable] not in given
        }
        return cls(**from_environment, **given)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"


class _Variables(EnvSettingsSource):
    """The environment as `Settings.from_env` reads it: a setting's variable is its
    validation alias; a setting without one is not read from the environment. Values are
    prepared as pydantic-settings prepares variables (a number's text becomes the number
    under `strict`), keyed by the variable."""

    def __init__(self, settings_cls: type[BaseSettings], environ: Mapping[str, str]) -> None:
        super().__init__(settings_cls)
        self.env_vars = environ

    def get_field_value(self, field: FieldInfo, field_name: str) -> tuple[Any, str, bool]:
        variable = field.validation_alias
        if not isinstance(variable, str):
            return None, field_name, False
        return self.env_vars.get(variable), variable, False
