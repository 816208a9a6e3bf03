"""Host and Origin checks, authentication, and the 3D view's viser server behind the
proxy (docs/security.md; server/guard.py, server/auth.py, server/view3d/scene.py). What
is stored (accounts, tokens, sessions, authors) is tested on both databases
(tests/conftest.py's `database_url`); the Host, Origin and route-by-route checks on one.

Routes are iterated from the app itself, so a route added later is covered too."""

from __future__ import annotations

import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import serverlib
from fastapi.routing import APIWebSocketRoute, iter_route_contexts
from serverlib import ROOT, ServerProcess, free_port, make_valid_program
from starlette.routing import Mount, WebSocketRoute
from starlette.testclient import TestClient, WebSocketDenialResponse

from server.app import create_app
from server.auth import add_user, new_token
from server.guard import allowed_hosts
from server.settings import Settings
from server.storage import SqliteStorage, open_storage

FOREIGN_HOST = "attacker.example"
FOREIGN_ORIGIN = "http://evil.example"
LOCAL = "127.0.0.1:8000"  # the default settings' own Host


def _path(template: str) -> str:
    return re.sub(r"\{[^}]+\}", "x", template)


def http_routes(app: Any) -> list[tuple[str, str]]:
    """(method, path) of every HTTP route of the app, parameters filled with `x`; a mount
    is asked for a file in it. The editor's files are mounted at / last."""
    out = []
    for route in iter_route_contexts(app.routes):
        if isinstance(route.original_route, Mount):
            out.append(("GET", route.original_route.path.rstrip("/") + "/x.js"))
        elif route.methods:
            out.extend((method, _path(route.path)) for method in sorted(route.methods))
    assert ("GET", "/x.js") in out
    return out


def ws_routes(app: Any) -> list[str]:
    return [
        _path(r.path)
        for r in iter_route_contexts(app.routes)
        if isinstance(r.original_route, APIWebSocketRoute | WebSocketRoute)
    ]


def _app(tmp_path: Path, **overrides: Any) -> Any:
    return create_app(Settings(database=str(tmp_path / "s.db"), examples_dir=None, **overrides))


@pytest.fixture
def local(tmp_path: Path) -> Iterator[TestClient]:
    """A client that calls the app as http://127.0.0.1:8000 (a Host it answers to)."""
    with TestClient(_app(tmp_path), base_url=f"http://{LOCAL}") as c:
        yield c


# --------------------------------------------------------------------------------------
# Hosts and origins


def test_the_allowed_hosts_are_the_bound_address_and_loopback_with_the_port() -> None:
    hosts = allowed_hosts(Settings())
    assert hosts == {"localhost:8000", "127.0.0.1:8000", "[::1]:8000"}
    more = allowed_hosts(Settings(host="10.0.0.5", port=9000, allowed_hosts=["lab.example"]))
    assert {"10.0.0.5:9000", "lab.example", "lab.example:9000"} <= more
    assert "lab.example:8000" not in more and "localhost" not in more
    assert allowed_hosts(Settings(host="::1", allowed_hosts=["fe80::1", "[::2]:81"])) >= {
        "[fe80::1]:8000",
        "[::2]:81",
    }
    assert not {"0.0.0.0:8000", "[::]:8000"} & allowed_hosts(Settings(host="0.0.0.0"))


def test_every_route_refuses_a_foreign_host_with_403(local: TestClient) -> None:
    routes = http_routes(local.app)
    assert len(routes) > 30
    for method, path in routes:
        r = local.request(method, path, headers={"Host": FOREIGN_HOST})
        assert r.status_code == 403, (method, path, r.status_code)
        if method != "HEAD":
            err = serverlib.error_of(r)
            assert err["code"] == "host_not_allowed" and FOREIGN_HOST in err["message"], err
    # the same requests with the server's own Host are not refused by the guard
    for method, path in routes:
        assert local.request(method, path).status_code != 403, (method, path)


def test_every_route_refuses_a_foreign_origin_with_403(local: TestClient) -> None:
    for method, path in http_routes(local.app):
        r = local.request(method, path, headers={"Origin": FOREIGN_ORIGIN})
        assert r.status_code == 403, (method, path, r.status_code)
        if method != "HEAD":
            assert serverlib.error_of(r)["code"] == "origin_not_allowed"


def test_the_own_origin_and_no_origin_pass(local: TestClient) -> None:
    for i, origin in enumerate((f"http://{LOCAL}", "http://localhost:8000", None)):
        headers = {"Origin": origin} if origin else {}
        name = f"P{i}"
        r = local.post("/api/programs", json={"name": name}, headers=headers)
        assert r.status_code == 201, (origin, r.text)
    for origin in ("null", "http://127.0.0.1:8001", "file://", "http://127.0.0.1:8000/x"):
        r = local.post("/api/programs", json={"name": "Q"}, headers={"Origin": origin})
        assert r.status_code == 403, origin


def test_every_websocket_refuses_a_foreign_host_or_origin(local: TestClient) -> None:
    paths = ws_routes(local.app)
    assert "/viser" in paths
    for path in paths:
        for headers in ({"Host": FOREIGN_HOST}, {"Origin": FOREIGN_ORIGIN}):
            with pytest.raises(WebSocketDenialResponse) as denied:
                local.websocket_connect(f"ws://{LOCAL}{path}", headers=headers).__enter__()
            assert denied.value.status_code == 403, (path, headers)


def test_an_event_stream_refuses_a_foreign_origin(local: TestClient) -> None:
    make_valid_program(local, "P")
    r = local.get("/api/programs/P/events", headers={"Origin": FOREIGN_ORIGIN})
    assert r.status_code == 403 and serverlib.error_of(r)["code"] == "origin_not_allowed"


# --------------------------------------------------------------------------------------
# A live server: SSE, the /viser websocket through the proxy, and viser's own port


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    server = ServerProcess(tmp_path_factory.mktemp("live") / "live.db")
    try:
        yield server
    finally:
        server.stop()


def test_a_live_server_refuses_foreign_hosts_and_origins(live: ServerProcess) -> None:
    with httpx.Client(base_url=live.url, timeout=10) as h:
        assert h.get("/api/programs").status_code == 200
        assert h.get("/api/programs", headers={"Host": FOREIGN_HOST}).status_code == 403
        make_valid_program(h, "S")
        with h.stream("GET", "/api/programs/S/events", headers={"Origin": FOREIGN_ORIGIN}) as r:
            assert r.status_code == 403
            assert "origin_not_allowed" in r.read().decode()
        with h.stream("GET", "/api/programs/S/events", headers={"Origin": live.url}) as r:
            assert r.status_code == 200
            assert r.headers["content-type"].startswith("text/event-stream")


def _ws(url: str, **kw: Any) -> tuple[str, int, int | None]:
    """Connect, read for a moment: ("open"|"closed", messages read, close code). The sync
    client: a browser test in the same process may hold an asyncio loop."""
    import websockets
    from websockets.sync.client import connect

    from server.view3d.proxy import subprotocol

    with connect(
        url, subprotocols=[websockets.Subprotocol(subprotocol())], max_size=None, **kw
    ) as c:
        n = 0
        try:
            while True:
                c.recv(timeout=2)
                n += 1
        except websockets.ConnectionClosed:
            return "closed", n, c.close_code
        except TimeoutError:
            return "open", n, None


def _upgrade(port: int, host: str, origin: str) -> bytes:
    """The status line a websocket handshake to /viser gets (a raw socket: the client
    libraries set Host themselves)."""
    import socket

    from server.view3d.proxy import subprotocol

    request = (
        f"GET /viser HTTP/1.1\r\nHost: {host}\r\nOrigin: {origin}\r\nUpgrade: websocket\r\n"
        "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {subprotocol()}\r\n\r\n"
    )
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(request.encode())
        return s.recv(4096).split(b"\r\n", 1)[0]


def test_the_viser_websocket_only_through_the_checked_proxy(live: ServerProcess) -> None:
    own = f"127.0.0.1:{live.port}"
    assert _upgrade(live.port, FOREIGN_HOST, live.url).startswith(b"HTTP/1.1 403")
    assert _upgrade(live.port, own, FOREIGN_ORIGIN).startswith(b"HTTP/1.1 403")
    assert _upgrade(live.port, own, live.url).startswith(b"HTTP/1.1 101")
    ws_url = live.url.replace("http://", "ws://") + "/viser"
    state, messages, _ = _ws(ws_url, additional_headers={"Origin": live.url})
    assert (state, messages > 0) == ("open", True)  # the scene arrives through the proxy
    # viser's own port: reachable on loopback, but its websocket serves no one without the
    # proxy's secret: closed (policy violation) before a single message of the scene
    port = httpx.get(f"{live.url}/api/view3d").json()["port"]
    assert _ws(f"ws://127.0.0.1:{port}") == ("closed", 0, 1008)
    assert _ws(f"ws://127.0.0.1:{port}", additional_headers={"Origin": live.url})[:2] == (
        "closed",
        0,
    )


# --------------------------------------------------------------------------------------
# Authentication


def _with_alice(app: Any) -> Iterator[tuple[TestClient, str]]:
    add_user(app.state.storage, "alice", "correct horse")
    token = new_token(app.state.storage, "alice", "tests")
    with TestClient(app, base_url=f"http://{LOCAL}") as c:
        yield c, token


@pytest.fixture
def authed(tmp_path: Path) -> Iterator[tuple[TestClient, str]]:
    """An app with auth on, a user alice (password `correct horse`) and her token."""
    yield from _with_alice(_app(tmp_path, auth=True))


@pytest.fixture
def authed_db(database_url: str) -> Iterator[tuple[TestClient, str]]:
    """The same on each database (accounts, tokens and sessions are stored: the tests of
    what they do run on both; the route-by-route refusals need one)."""
    settings = Settings(database=database_url, examples_dir=None, auth=True)
    yield from _with_alice(create_app(settings))


def test_every_route_without_credentials_answers_401(authed: tuple[TestClient, str]) -> None:
    c, token = authed
    opened = {("POST", "/api/auth/login"), ("GET", "/x.js")}  # the login, the editor's files
    for method, path in http_routes(c.app):
        if (method, path) in opened:
            continue
        for headers in (
            {},
            {"Authorization": "Bearer dft_wrong"},
            {"Cookie": "dualflow_session=no"},
        ):
            r = c.request(method, path, headers=headers)
            assert r.status_code == 401, (method, path, headers, r.status_code)
            if method != "HEAD":
                assert serverlib.error_of(r)["code"] == "unauthenticated"
            assert r.headers["www-authenticate"].startswith("Bearer")
    for path in ws_routes(c.app):
        with pytest.raises(WebSocketDenialResponse) as denied:
            c.websocket_connect(f"ws://{LOCAL}{path}").__enter__()
        assert denied.value.status_code == 401
    # a foreign Host is refused before credentials are asked for
    assert c.get("/api/programs", headers={"Host": FOREIGN_HOST}).status_code == 403
    # the same routes with the token are not refused for want of credentials
    bearer = {"Authorization": f"Bearer {token}"}
    for method, path in http_routes(c.app):
        assert c.request(method, path, headers=bearer).status_code != 401, (method, path)


def test_login_sets_a_strict_httponly_session_cookie_and_logout_ends_it(
    authed_db: tuple[TestClient, str],
) -> None:
    c, _ = authed_db
    for user, password in (("alice", "wrong password"), ("bob", "correct horse")):
        r = c.post("/api/auth/login", json={"user": user, "password": password})
        assert r.status_code == 401 and serverlib.error_of(r)["code"] == "login_failed"
    r = c.post("/api/auth/login", json={"user": "alice", "password": "correct horse"})
    assert r.status_code == 200 and r.json() == {"user": "alice", "auth": True}
    cookie = r.headers["set-cookie"]
    assert cookie.startswith("dualflow_session=")
    assert {"httponly", "samesite=strict", "path=/"} <= {
        p.strip().lower() for p in cookie.split(";")
    }
    assert c.get("/api/auth/me").json() == {"user": "alice", "auth": True}
    assert c.get("/api/programs").status_code == 200
    assert c.post("/api/auth/logout").status_code == 200
    c.cookies.clear()
    assert c.get("/api/programs").status_code == 401
    # the old session's value no longer opens anything
    value = cookie.split(";")[0].split("=", 1)[1]
    assert (
        c.get("/api/programs", headers={"Cookie": f"dualflow_session={value}"}).status_code == 401
    )


def test_the_authenticated_user_is_the_revisions_author(
    authed_db: tuple[TestClient, str],
) -> None:
    c, token = authed_db
    c.headers["Authorization"] = f"Bearer {token}"
    r = c.post("/api/programs", json={"name": "A", "author": "mallory"})
    assert r.status_code == 201
    rev = r.json()["revision"]
    op = {"op": "add_variable", "view": "df1", "type": "REAL", "name": "x"}
    r = c.post(
        "/api/programs/A/operations",
        json={"base_revision": rev, "operations": [op], "author": "editor-ab12", "comment": "k"},
    )
    assert r.status_code == 200, r.text
    r = c.post("/api/programs", json={"name": "B"})
    authors = [m["author"] for m in c.get("/api/programs/A/revisions").json()]
    assert authors == ["alice/mallory", "alice/editor-ab12"]
    assert c.get("/api/programs/B/revisions").json()[0]["author"] == "alice"
    # the page's undo history is found under the page's name, as without auth
    undo = c.get("/api/programs/A/history", params={"author": "editor-ab12"}).json()["undo"]
    assert [e["label"] for e in undo] == ["k"]


def test_with_auth_off_the_author_is_as_given(local: TestClient) -> None:
    assert local.post("/api/programs", json={"name": "A", "author": "x"}).status_code == 201
    assert local.get("/api/programs/A/revisions").json()[0]["author"] == "x"
    assert local.get("/api/auth/me").json() == {"user": None, "auth": False}
    r = local.post("/api/auth/login", json={"user": "a", "password": "b"})
    assert r.status_code == 409


def test_passwords_are_stored_as_argon2id_hashes_and_tokens_as_digests(database_url: str) -> None:
    storage = open_storage(database_url)
    assert add_user(storage, "alice", "correct horse") is True
    assert add_user(storage, "alice", "battery staple") is False  # a new password
    token = new_token(storage, "alice")
    with pytest.raises(ValueError, match="at least 8"):
        add_user(storage, "bob", "short")
    with pytest.raises(ValueError, match="user name"):
        add_user(storage, "1bob", "long enough")
    with pytest.raises(ValueError, match="no user"):
        new_token(storage, "carol")
    if isinstance(storage, SqliteStorage):
        con: Any = storage._connection()
    else:
        con = storage._pool.getconn()  # type: ignore[attr-defined]  # PostgresStorage
    (stored,) = con.execute("SELECT password FROM users").fetchone()
    assert stored.startswith("$argon2id$") and "battery" not in stored
    secrets = [row[0] for row in con.execute("SELECT secret FROM credentials")]
    assert token not in secrets and len(secrets) == 1 and len(secrets[0]) == 64
    if not isinstance(storage, SqliteStorage):
        storage._pool.putconn(con)  # type: ignore[attr-defined]
    storage.close()


def test_an_older_database_gets_the_account_tables_on_open(tmp_path: Path) -> None:
    storage = SqliteStorage(tmp_path / "old.db")
    con = storage._connection()
    con.execute("DROP TABLE credentials")
    con.execute("DROP TABLE users")
    # a file from before the accounts is from before the version table too (the
    # accounts' tables are part of the baseline, server/migrations.py)
    con.execute("DROP TABLE schema_migrations")
    storage.close()
    storage = SqliteStorage(tmp_path / "old.db")
    assert storage.count_users() == 0
    add_user(storage, "alice", "correct horse")
    assert storage.count_users() == 1
    storage.close()


# --------------------------------------------------------------------------------------
# The command line: dualflow serve off loopback, user add, token new


def _dualflow(*args: str, stdin: str = "") -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "server.cli", *args],
        cwd=ROOT,
        input=stdin,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_serve_off_loopback_without_auth_refuses_to_start(tmp_path: Path) -> None:
    port = free_port()
    db = str(tmp_path / "s.db")
    for host in ("0.0.0.0", "::", "10.1.2.3"):
        r = _dualflow("serve", "--host", host, "--port", str(port), "--db", db, "--no-seed")
        assert r.returncode == 2, (host, r.stdout, r.stderr)
        assert "not a loopback address, without authentication" in r.stderr
        assert "dualflow user add" in r.stderr and "Dualflow serving" not in r.stdout
    # with --auth but no user yet: refused as well, saying how to add one
    r = _dualflow("serve", "--host", "0.0.0.0", "--port", str(port), "--db", db, "--auth")
    assert r.returncode == 2 and "has no user" in r.stderr, r.stderr


def test_serve_with_auth_off_loopback_and_the_cli_users_and_tokens(tmp_path: Path) -> None:
    db = tmp_path / "shared.db"
    r = _dualflow("user", "add", "alice", "--password-stdin", "--db", str(db), stdin="s3cret-pw\n")
    assert r.returncode == 0 and "user alice added" in r.stderr, r.stderr
    r = _dualflow("user", "add", "bob", "--password-stdin", "--db", str(db), stdin="short\n")
    assert r.returncode == 2 and "at least 8" in r.stderr
    r = _dualflow("token", "new", "alice", "--label", "ci", "--db", str(db))
    assert r.returncode == 0, r.stderr
    token = r.stdout.strip()
    assert token.startswith("dft_") and "shown only now" in r.stderr
    assert _dualflow("token", "new", "nobody", "--db", str(db)).returncode == 1
    server = ServerProcess(db, extra=("--host", "0.0.0.0", "--auth"))
    try:
        with httpx.Client(base_url=server.url, timeout=10) as h:
            assert h.get("/api/programs").status_code == 401
            bearer = {"Authorization": f"Bearer {token}"}
            assert h.get("/api/programs", headers=bearer).status_code == 200
            r = h.post("/api/auth/login", json={"user": "alice", "password": "s3cret-pw"})
            assert r.status_code == 200
            assert h.post("/api/programs", json={"name": "Shared"}).status_code == 201
            revisions = h.get("/api/programs/Shared/revisions").json()
            assert revisions[0]["author"] == "alice"
    finally:
        server.stop()
