"""viser's client served from the app's own origin.

    GET /viser/            viser's prebuilt single-file client (index.html)
    WS  /viser             a proxy to ws://127.0.0.1:{viser port}

The client derives its websocket URL from the page's (http→ws, trailing `/` dropped), so
the page at /viser/ connects to /viser on the same host and port as the editor: no second
port to open, no cross-origin iframe. The client asks for the subprotocol
`viser-v{version}`; the proxy accepts only that one (viser would close anything else with
1002) and copies frames both ways until either side closes. It adds the view's secret
to its own handshake with viser, which serves no connection without it (scene.py); the
app's guard and authentication have checked the browser's handshake before
(docs/security.md).
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path
from typing import Any

from starlette.websockets import WebSocket, WebSocketDisconnect


def subprotocol() -> str:
    import viser

    return f"viser-v{viser.__version__}"


def client_index() -> Path:
    import viser

    return Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"


async def proxy(ws: WebSocket, port: int, secret: str) -> None:
    import websockets

    from .scene import PROXY_HEADER

    sub = subprotocol()
    if sub not in ws.scope.get("subprotocols", []):
        await ws.close(code=1002, reason=f"subprotocol {sub} required")
        return
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[websockets.Subprotocol(sub)],
            additional_headers={PROXY_HEADER: secret},
            max_size=None,
            open_timeout=5,
            ping_interval=None,
        )
    except (OSError, TimeoutError, websockets.InvalidHandshake):
        await ws.close(code=1011, reason="the 3D view is not available")
        return
    await ws.accept(subprotocol=sub)

    async def down() -> None:
        async for msg in upstream:
            if isinstance(msg, bytes | bytearray | memoryview):
                await ws.send_bytes(bytes(msg))
            else:
                await ws.send_text(msg)

    async def up() -> None:
        while True:
            m: dict[str, Any] = await ws.receive()
            if m["type"] == "websocket.disconnect":
                return
            if m.get("bytes") is not None:
                await upstream.send(m["bytes"])
            elif m.get("text") is not None:
                await upstream.send(m["text"])

    tasks = [asyncio.create_task(down()), asyncio.create_task(up())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(BaseException):
                await t
        with contextlib.suppress(Exception):
            await upstream.close()
        with contextlib.suppress(RuntimeError, WebSocketDisconnect):
            await ws.close()
