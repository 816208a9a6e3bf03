"""The editor on a server with authentication (docs/security.md): the login page, then an
edit logged in, recorded under the user's name; the undo history still works."""

from __future__ import annotations

import re
from typing import Any

import weblib
from playwright.sync_api import expect
from weblib import open_program, revision_of, store_doc, wait_revision

# Fixtures of the browser tests (weblib): the live server with auth on and Chromium's
# launch arguments.
live_server_auth = weblib.live_server_auth
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def test_the_login_page_refuses_a_wrong_password(page: Any, live_server_auth: Any) -> None:
    page.set_default_timeout(weblib.TIMEOUT_MS)
    page.goto(live_server_auth.url + "/")
    expect(page.get_by_test_id("login")).to_be_visible()
    page.get_by_test_id("login-user").fill(live_server_auth.USER)
    page.get_by_test_id("login-password").fill("not the password")
    page.get_by_test_id("login-submit").click()
    expect(page.get_by_test_id("login-error")).to_have_text("wrong user name or password")
    assert not [c for c in page.context.cookies() if c["name"] == "dualflow_session"]


def test_log_in_and_edit(page: Any, live_server_auth: Any) -> None:
    """Log in through the login page, delete a connection, undo: both revisions carry
    the user's name (and the page's), and the session cookie is HttpOnly and strict."""
    server = live_server_auth
    server.import_copy("pick_and_place.json", "PnPLoggedIn")
    server.login(page, "/edit/PnPLoggedIn")
    (cookie,) = [c for c in page.context.cookies() if c["name"] == "dualflow_session"]
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict"
    assert page.evaluate("document.cookie") == ""  # the page's script never sees it
    open_program(page, server, "PnPLoggedIn")  # logged in: straight to the editor
    expect(page.get_by_test_id("user")).to_contain_text(server.USER)
    start = revision_of(page)
    doc = store_doc(page)
    (conn, *_) = doc["body"]["dataflow"]["connections"]
    edge = page.locator(f'[data-view="df1"] .react-flow__edge[data-id="df1/{conn["id"]}#0"]')
    edge.locator("path").first.dispatch_event("click")
    expect(edge).to_have_class(re.compile("selected"))
    page.keyboard.press("Delete")
    wait_revision(page, start + 1)
    page.keyboard.press("Control+z")
    wait_revision(page, start + 2)
    expect(edge).to_be_visible()
    with server.http() as h:
        revisions = h.get("/api/programs/PnPLoggedIn/revisions").json()
    authors = [r["author"] for r in revisions[-2:]]
    assert all(re.fullmatch(rf"{server.USER}/editor-[a-z0-9]+", a) for a in authors), authors
    assert [r["comment"] for r in revisions[-2:]][1].startswith("undo ")
    # the 3D view's websocket through the proxy: the session cookie opens it
    assert _viser_socket(page) == "message"
    # logging out ends the session: the page meets the login page again, and the socket
    # is refused
    page.get_by_test_id("logout").click()
    expect(page.get_by_test_id("login")).to_be_visible()
    assert not [c for c in page.context.cookies() if c["name"] == "dualflow_session"]
    assert _viser_socket(page) == "error"


def _viser_socket(page: Any) -> str:
    """Open the page's websocket to /viser: "message" when the scene's first frame
    arrives, "error" when the handshake is refused."""
    from server.view3d.proxy import subprotocol

    script = """(sub) => new Promise((done) => {
      const ws = new WebSocket(`ws://${location.host}/viser`, [sub]);
      ws.onmessage = () => { ws.close(); done("message"); };
      ws.onerror = () => done("error");
      ws.onclose = (e) => done(`close ${e.code}`);
    })"""
    return str(page.evaluate(script, subprotocol()))
