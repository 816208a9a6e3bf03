"""Serving an app under uvicorn so that its endless responses end at shutdown.

    server_for(app, host=..., port=...) -> Server     then .run(), or run it in a thread

uvicorn waits for every open response to finish before it runs the app's shutdown, and a
document's event stream (GET …/events) never finishes by itself. `Server.shutdown` first
tells the app's event streams to end (each does within one poll, `event_poll_s`), then
shuts down as uvicorn does; `GRACEFUL_S` bounds the wait for anything else still open
(a run's event stream follows its run for up to its wall-time limit).
"""

from __future__ import annotations

import socket
from typing import Any

import uvicorn
from fastapi import FastAPI

from .events import EventStreams

GRACEFUL_S = 5.0


class Server(uvicorn.Server):
    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self.app = app

    async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
        streams: EventStreams | None = getattr(self.app.state, "event_streams", None)
        if streams is not None:
            streams.close()
        await super().shutdown(sockets)


def server_for(app: FastAPI, *, host: str, port: int, **config: Any) -> Server:
    """A uvicorn server for `app` (more uvicorn.Config options in `config`)."""
    config.setdefault("log_level", "warning")
    config.setdefault("timeout_graceful_shutdown", GRACEFUL_S)
    return Server(uvicorn.Config(app, host=host, port=port, **config), app)
