"""Host and Origin checks (docs/security.md "Hosts and origins"): against DNS rebinding
and cross-site requests.

    install(app, settings)        the outermost middleware of the app

Every HTTP request and websocket must name one of the allowed hosts in `Host`: the bound
address, `localhost`, `127.0.0.1` and `[::1]`, each with the server's port, and the
`allowed_hosts` setting (`name` matches that name with the server's port or with none,
`name:port` only that). A request that carries `Origin` (browsers send it on every
state-changing request, on `EventSource` and on websockets) must come from
`http(s)://` one of those hosts; without `Origin` it is a non-browser client and passes.
Anything else is refused with 403 and a structured error before the app sees it (a
websocket is refused in its handshake).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from urllib.parse import urlsplit

from fastapi import FastAPI
from starlette.types import ASGIApp, Receive, Scope, Send

from .settings import Settings

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
WILDCARDS = ("0.0.0.0", "::", "")


def _bracketed(host: str) -> str:
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def allowed_hosts(settings: Settings) -> frozenset[str]:
    """Every `Host` value (lower case, `name:port` or `name`) the server answers to."""
    port = settings.port
    names = list(LOOPBACK_NAMES)
    if settings.host not in WILDCARDS:
        names.append(_bracketed(settings.host.lower()))
    out = {f"{n}:{port}" for n in names}
    if port == 80:  # browsers leave the default port out
        out.update(names)
    for entry in settings.allowed_hosts:
        e = entry.strip().lower()
        with_port = "]:" in e if e.startswith("[") else e.count(":") == 1
        if with_port:
            out.add(e)
        else:  # a name, an [IPv6] or a bare IPv6 address
            name = _bracketed(e)
            out.update({name, f"{name}:{port}"})
    return frozenset(out)


def origin_host(origin: str) -> str | None:
    """`host[:port]` of an Origin header, None when it is not an http(s) origin."""
    try:
        parts = urlsplit(origin)
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.netloc or parts.path:
        return None
    return parts.netloc.lower()


def _header(scope: Scope, name: bytes) -> str | None:
    values = [v for k, v in scope.get("headers", ()) if k == name]
    if len(values) != 1:  # absent, or repeated (ambiguous): the caller decides
        return None if not values else "\x00"
    return values[0].decode("latin-1")


def refusal(scope: Scope, allowed: Iterable[str]) -> tuple[str, str] | None:
    """(code, message) when the request is refused, else None."""
    allowed = frozenset(allowed)
    host = _header(scope, b"host")
    if host is None or host.lower() not in allowed:
        return (
            "host_not_allowed",
            f"this server does not answer to Host {host!r}; add it to the allowed hosts "
            "(DUALFLOW_ALLOWED_HOSTS, docs/security.md)",
        )
    origin = _header(scope, b"origin")
    if origin is not None and origin_host(origin) not in allowed:
        return (
            "origin_not_allowed",
            f"requests from the origin {origin!r} are refused (docs/security.md)",
        )
    return None


def error_body(status: int, code: str, message: str, rule: str) -> bytes:
    """The structured error body of server/errors.py, for a refusal outside the app."""
    error = {
        "code": code,
        "message": message,
        "element": None,
        "rule": rule,
        "details": None,
        "current_revision": None,
    }
    return json.dumps({"error": error}).encode()


async def deny(scope: Scope, receive: Receive, send: Send, status: int, body: bytes) -> None:
    """Answer `status` with a JSON body: an HTTP response, or for a websocket the handshake's
    denial response (ASGI `websocket.http.response`), else a close before accepting."""
    headers = [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]
    if status == 401:
        headers.append((b"www-authenticate", b'Bearer realm="dualflow"'))
    if scope["type"] == "http":
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send(
            {"type": "http.response.body", "body": b"" if scope["method"] == "HEAD" else body}
        )
        return
    message = await receive()  # websocket.connect
    assert message["type"] == "websocket.connect"
    if "websocket.http.response" in scope.get("extensions", {}):
        await send({"type": "websocket.http.response.start", "status": status, "headers": headers})
        await send({"type": "websocket.http.response.body", "body": body})
    else:
        await send({"type": "websocket.close", "code": 1008})


class HostOriginGuard:
    def __init__(self, app: ASGIApp, allowed: frozenset[str]) -> None:
        self.app = app
        self.allowed = allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] in ("http", "websocket"):
            refused = refusal(scope, self.allowed)
            if refused is not None:
                body = error_body(403, *refused, rule="host" if "host" in refused[0] else "origin")
                await deny(scope, receive, send, 403, body)
                return
        await self.app(scope, receive, send)


def install(app: FastAPI, settings: Settings) -> None:
    """Add the guard; call after every other middleware, so that it is the outermost."""
    app.add_middleware(HostOriginGuard, allowed=allowed_hosts(settings))
