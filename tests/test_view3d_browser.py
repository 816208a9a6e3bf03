"""The 3D view in Chromium (Debian's, tests/weblib.py): the exported HTML replay opens
from file:// with the network cut off, and the same-origin client page (/viser/) reaches
the viser server through the app's websocket proxy."""

from __future__ import annotations

import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import weblib
from weblib import free_port, require_browser, webgl_browser  # noqa: F401  (`browser`, with WebGL)

from server.app import create_app
from server.settings import DEFAULT_EXAMPLES, Settings

TIMEOUT_MS = weblib.TIMEOUT_MS


@pytest.fixture(scope="module")
def live() -> Iterator[dict[str, Any]]:
    require_browser()
    import uvicorn

    with tempfile.TemporaryDirectory() as tmp:
        port = free_port()
        app = create_app(
            Settings(
                database=str(Path(tmp) / "v.db"),
                port=port,
                examples_dir=DEFAULT_EXAMPLES,
                view3d_port=0,
            )
        )
        server = uvicorn.Server(
            uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
        )
        thread = threading.Thread(target=server.run, daemon=True)
        thread.start()
        deadline = time.monotonic() + 60
        while not server.started:
            assert time.monotonic() < deadline and thread.is_alive(), "no live server"
            time.sleep(0.02)
        try:
            yield {"url": f"http://127.0.0.1:{port}", "app": app, "tmp": Path(tmp)}
        finally:
            server.should_exit = True
            thread.join(timeout=15)


# pytest-playwright's `browser` (one Playwright per session; a second sync_playwright()
# inside the same session fails), launched as Debian's Chromium by weblib's arguments.
browser_type_launch_args = weblib.browser_type_launch_args


def _finished_run(url: str) -> str:
    with httpx.Client(base_url=url, timeout=60) as h:
        r = h.post(
            "/api/runs",
            json={"program": "PickAndPlace", "mapping": "single", "scenario": "nominal"},
        )
        assert r.status_code == 202, r.text
        run_id = str(r.json()["id"])
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            body = h.get(f"/api/runs/{run_id}").json()
            if body["state"] in ("done", "error", "failed", "cancelled"):
                break
            time.sleep(0.05)
        assert body["state"] == "done", body
        return run_id


def test_exported_replay_opens_offline_from_a_file(live: dict[str, Any], browser: Any) -> None:
    run_id = _finished_run(live["url"])
    with httpx.Client(base_url=live["url"], timeout=60) as h:
        r = h.get(f"/api/runs/{run_id}/replay.html")
    assert r.status_code == 200 and "attachment" in r.headers["content-disposition"]
    path = live["tmp"] / "replay.html"
    path.write_bytes(r.content)

    context = browser.new_context(viewport={"width": 1000, "height": 700})
    context.set_offline(True)
    attempted: list[str] = []
    failed: list[str] = []

    def route(rt: Any) -> None:
        if rt.request.url.startswith(("file:", "data:", "blob:")):
            rt.continue_()
        else:
            attempted.append(rt.request.url)
            rt.abort()

    context.route("**/*", route)
    page = context.new_page()
    page.on(
        "requestfailed",
        lambda req: failed.append(req.url) if not req.url.startswith(("data:", "blob:")) else None,
    )
    page.set_default_timeout(TIMEOUT_MS)
    try:
        page.goto(path.as_uri())
        canvas = page.locator("canvas").first
        canvas.wait_for(state="visible")
        box = canvas.bounding_box()
        assert box is not None and box["width"] > 100 and box["height"] > 100
        page.wait_for_timeout(1500)  # let the player run a little
        assert page.evaluate("() => !!document.querySelector('canvas').getContext")
    finally:
        context.close()
    assert attempted == [], attempted
    assert failed == [], failed


def test_same_origin_client_connects_through_the_proxy(live: dict[str, Any], browser: Any) -> None:
    view = live["app"].state.view3d
    with httpx.Client(base_url=live["url"], timeout=30) as h:
        info = h.get("/api/view3d").json()
    direct = f"127.0.0.1:{info['port']}"
    requests: list[str] = []
    context = browser.new_context(viewport={"width": 1000, "height": 700})
    page = context.new_page()
    page.on("request", lambda req: requests.append(req.url))
    sockets: list[str] = []
    page.on("websocket", lambda ws: sockets.append(ws.url))
    page.set_default_timeout(TIMEOUT_MS)
    try:
        before = len(view.start().get_clients())
        page.goto(live["url"] + info["url"])
        page.locator("canvas").first.wait_for(state="visible")
        deadline = time.monotonic() + 60
        while len(view.start().get_clients()) <= before and time.monotonic() < deadline:
            time.sleep(0.05)
        # the browser's client registered with viser (after its first camera message)
        assert len(view.start().get_clients()) > before
    finally:
        context.close()
    port = live["url"].rsplit(":", 1)[1]
    assert sockets == [f"ws://127.0.0.1:{port}/viser"], sockets
    assert not [u for u in requests if direct in u], requests
