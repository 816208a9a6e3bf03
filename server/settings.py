"""Server settings: strict, immutable, with sensible defaults for one engineer's machine.

    host            127.0.0.1 (never all interfaces unless asked)
    port            8000
    database        var/dualflow.db (relative to the working directory), or a
                    `sqlite:///relative/path` / `sqlite:////absolute/path` URL
    max_body_bytes  5 MiB
    examples_dir    the project's examples/ (seeded into a fresh database); None = no seeding
    view3d_port     8081: the 3D view's viser server (127.0.0.1; 0 = any free port; a busy
                    port makes viser try the next ones)
    max_event_streams   64: document event streams open at once (GET …/events); more: 429
    max_event_replay    1000: revisions one stream replays on resumption; more: `reset`
    event_poll_s        0.2: how often a stream looks for new revisions in the database
    event_heartbeat_s   15: a comment on an idle stream this often (proxies keep it open)

Each can also come from the environment (`Settings.from_env`): DUALFLOW_HOST,
DUALFLOW_PORT, DUALFLOW_DB, DUALFLOW_MAX_BODY_BYTES, DUALFLOW_EXAMPLES (empty = none),
DUALFLOW_VIEW3D_PORT, DUALFLOW_MAX_EVENT_STREAMS, DUALFLOW_MAX_EVENT_REPLAY (the two
timings are for tests).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

PROJECT_DIR = Path(__file__).resolve().parent.parent
DEFAULT_DATABASE = "var/dualflow.db"
DEFAULT_EXAMPLES = str(PROJECT_DIR / "examples")
MIB = 1024 * 1024


class Settings(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, le=65535)] = 8000
    database: Annotated[str, Field(min_length=1)] = DEFAULT_DATABASE
    max_body_bytes: Annotated[int, Field(ge=1024)] = 5 * MIB
    examples_dir: str | None = DEFAULT_EXAMPLES
    view3d_port: Annotated[int, Field(ge=0, le=65535)] = 8081
    # `dualflow serve` starts the viser server with the app; tests' apps start it on use
    view3d_at_startup: bool = False
    max_event_streams: Annotated[int, Field(ge=1, le=10_000)] = 64
    max_event_replay: Annotated[int, Field(ge=1, le=1_000_000)] = 1000
    event_poll_s: Annotated[float, Field(gt=0, le=10)] = 0.2
    event_heartbeat_s: Annotated[float, Field(gt=0, le=300)] = 15.0

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None, **overrides: Any) -> Settings:
        """Defaults, then DUALFLOW_* variables, then the explicit overrides (None values
        in `overrides` are ignored, so CLI options that were not given keep the rest)."""
        env = os.environ if environ is None else environ
        values: dict[str, Any] = {}
        if "DUALFLOW_HOST" in env:
            values["host"] = env["DUALFLOW_HOST"]
        if "DUALFLOW_PORT" in env:
            values["port"] = int(env["DUALFLOW_PORT"])
        if "DUALFLOW_DB" in env:
            values["database"] = env["DUALFLOW_DB"]
        if "DUALFLOW_MAX_BODY_BYTES" in env:
            values["max_body_bytes"] = int(env["DUALFLOW_MAX_BODY_BYTES"])
        if "DUALFLOW_EXAMPLES" in env:
            values["examples_dir"] = env["DUALFLOW_EXAMPLES"] or None
        if "DUALFLOW_VIEW3D_PORT" in env:
            values["view3d_port"] = int(env["DUALFLOW_VIEW3D_PORT"])
        if "DUALFLOW_MAX_EVENT_STREAMS" in env:
            values["max_event_streams"] = int(env["DUALFLOW_MAX_EVENT_STREAMS"])
        if "DUALFLOW_MAX_EVENT_REPLAY" in env:
            values["max_event_replay"] = int(env["DUALFLOW_MAX_EVENT_REPLAY"])
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"
