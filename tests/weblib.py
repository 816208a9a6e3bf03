"""Helpers for the browser tests of the editor (tests/test_web_*.py): a live server on a
free 127.0.0.1 port with a temporary database seeded with examples/, the launch
arguments of Debian's Chromium for pytest-playwright, and small gestures (drag from the
palette, connect two ports, wait for a revision).

The tests need three things that `make test` provides: the built editor (web/dist), the
browser (/usr/bin/chromium) and the Python package playwright. When one is missing they
fail under `make test` and are skipped elsewhere, saying what to install (tests/needs.py).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import needs
import pytest

ROOT = Path(__file__).resolve().parent.parent
DIST = ROOT / "web" / "dist"
CHROMIUM = os.environ.get("DUALFLOW_CHROMIUM", "/usr/bin/chromium")
# The editor's pages draw with the CPU rasteriser (--disable-gpu): SwiftShader's emulated
# GPU compositing cost the browser tests about a fifth more CPU. The 3D view needs WebGL
# (viser), which only SwiftShader gives here: its modules use `webgl_browser`.
LAUNCH_ARGS = ["--disable-quic", "--disable-sync", "--disable-gpu"]
WEBGL_ARGS = ["--disable-quic", "--disable-sync", "--use-angle=swiftshader"]
# One generous wait for everything the page must show, for Playwright's actions and for
# its `expect` assertions alike (whose own default is 5 s): a wait ends as soon as what it
# waits for is there, so only a failing test pays it, and two busy cores running
# SwiftShader can take seconds for a frame.
TIMEOUT_MS = 60_000


def _expect_timeout() -> None:
    try:
        from playwright.sync_api import expect
    except ImportError:  # require_browser() says so when a test starts
        return
    expect.set_options(timeout=TIMEOUT_MS)


_expect_timeout()


def missing() -> str | None:
    """Why the browser tests cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the Python package playwright (make .venv/stamp installs the dev extra)"
    if not Path(CHROMIUM).exists() and not shutil.which("chromium"):
        return f"Chromium at {CHROMIUM} (make browser, or apt-get install chromium)"
    if not (DIST / "index.html").is_file():
        return "the built editor (make editor)"
    return None


def require_browser() -> None:
    """Fail under `make test` (skip elsewhere) when the tests cannot run here."""
    reason = missing()
    if reason is not None:
        needs.unavailable(reason)


# --------------------------------------------------------------------------------------
# Fixtures (imported by the test modules)


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args: dict[str, Any]) -> dict[str, Any]:
    """Debian's Chromium, never a downloaded one (docs/testing.md)."""
    return {**browser_type_launch_args, "executable_path": CHROMIUM, "args": LAUNCH_ARGS}


@pytest.fixture(scope="module", name="browser")
def webgl_browser(launch_browser: Any) -> Iterator[Any]:
    """A Chromium with WebGL (SwiftShader), for the modules that show the 3D view: they
    import this fixture, which takes the place of pytest-playwright's `browser` there."""
    browser = launch_browser(args=WEBGL_ARGS)
    yield browser
    browser.close()


@pytest.fixture(scope="session")
def browser_context_args(browser_context_args: dict[str, Any]) -> dict[str, Any]:
    return {
        **browser_context_args,
        "viewport": {"width": 1600, "height": 900},
        "accept_downloads": True,
    }


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LiveServer:
    """The app served by uvicorn in a thread, on its own temporary database. With
    `auth=True` the server requires credentials (docs/security.md): it has one user, USER
    with PASSWORD, whose API token `http()` sends; a page logs in with `login(page)`."""

    USER = "tester"
    PASSWORD = "browser-tests-pw"

    def __init__(self, directory: Path, *, auth: bool = False) -> None:
        from server.app import create_app
        from server.auth import add_user, new_token
        from server.serving import server_for
        from server.settings import Settings

        self.port = free_port()
        settings = Settings(
            database=str(directory / "web.db"),
            port=self.port,
            examples_dir=str(ROOT / "examples"),
            view3d_port=0,  # any free port: never collide with a running `make run`
            auth=auth,
        )
        self.app = create_app(settings)
        self.token: str | None = None
        if auth:
            add_user(self.app.state.storage, self.USER, self.PASSWORD)
            self.token = new_token(self.app.state.storage, self.USER, "browser tests")
        # server.serving: open event streams (every editor page follows its program) are
        # told to end before uvicorn waits for its connections to close
        self.server = server_for(self.app, host="127.0.0.1", port=self.port)
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("the live server did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)

    def http(self) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return httpx.Client(base_url=self.url, timeout=30, headers=headers)

    def login(self, page: Any, path: str = "/") -> None:
        """Open `path`, meet the login page, log in through it; the page loads again with
        the session cookie and shows the editor."""
        from playwright.sync_api import expect

        page.set_default_timeout(TIMEOUT_MS)
        page.goto(self.url + path)
        page.get_by_test_id("login-user").fill(self.USER)
        page.get_by_test_id("login-password").fill(self.PASSWORD)
        page.get_by_test_id("login-submit").click()
        expect(page.get_by_test_id("login")).to_have_count(0)

    def import_copy(self, example: str, name: str) -> dict[str, Any]:
        """Store a copy of an example program under another name (tests stay apart)."""
        doc = json.loads((ROOT / "examples" / example).read_text(encoding="utf-8"))
        doc["name"] = name
        with self.http() as h:
            r = h.post("/api/programs", json={"document": doc})
            assert r.status_code == 201, r.text
            return dict(r.json())

    def document(self, name: str) -> dict[str, Any]:
        with self.http() as h:
            r = h.get(f"/api/programs/{name}")
            assert r.status_code == 200, r.text
            return dict(r.json())


@pytest.fixture(scope="session")
def live_server() -> Iterator[LiveServer]:
    require_browser()
    with tempfile.TemporaryDirectory() as tmp, LiveServer(Path(tmp)) as server:
        yield server


@pytest.fixture(scope="session")
def live_server_auth() -> Iterator[LiveServer]:
    """A second live server with authentication on (a module that uses it runs logged
    in); the other browser tests keep the plain one and pay nothing for it."""
    require_browser()
    with tempfile.TemporaryDirectory() as tmp, LiveServer(Path(tmp), auth=True) as server:
        yield server


# --------------------------------------------------------------------------------------
# Gestures


def open_program(page: Any, server: LiveServer, name: str) -> None:
    from playwright.sync_api import expect

    page.set_default_timeout(TIMEOUT_MS)
    if server.token and not any(c["name"] == "dualflow_session" for c in page.context.cookies()):
        server.login(page, f"/edit/{name}")
    else:
        page.goto(f"{server.url}/edit/{name}")
    expect(page.get_by_test_id("revision")).to_contain_text(f"{name} · revision")
    expect(page.locator(".react-flow__node").first).to_be_visible()


def revision_of(page: Any) -> int:
    text = page.get_by_test_id("revision").inner_text()
    m = re.search(r"revision (\d+)$", text)
    assert m, text
    return int(m.group(1))


def wait_revision(page: Any, revision: int) -> None:
    from playwright.sync_api import expect

    expect(page.get_by_test_id("revision")).to_have_text(re.compile(rf"· revision {revision}$"))
    expect(page.get_by_test_id("status")).not_to_have_text("saving…")


def view(page: Any, view_id: str) -> Any:
    return page.locator(f'[data-view="{view_id}"]')


def node(page: Any, view_id: str, element: str) -> Any:
    return page.locator(f'[data-view="{view_id}"] .react-flow__node[data-id="{view_id}/{element}"]')


def handle(page: Any, view_id: str, element: str, handle_id: str) -> Any:
    return node(page, view_id, element).locator(f'.react-flow__handle[data-handleid="{handle_id}"]')


def drop(page: Any, palette_key: str, view_id: str, x: float, y: float) -> None:
    """Drag a palette item onto a view, at (x, y) from the view's top left corner."""
    pane = view(page, view_id).locator(".react-flow__pane")
    page.get_by_test_id(f"palette-{palette_key}").drag_to(pane, target_position={"x": x, "y": y})


def _centre(locator: Any) -> tuple[float, float]:
    locator.wait_for(state="visible")
    box = locator.bounding_box()
    assert box is not None
    return box["x"] + box["width"] / 2, box["y"] + box["height"] / 2


def connect(page: Any, source: Any, target: Any) -> None:
    """Press on a source handle, move in steps to the target handle, release (d3-drag
    needs several moves, docs/testing.md)."""
    sx, sy = _centre(source)
    tx, ty = _centre(target)
    # Both ends are where a user can reach them: nothing else (the other view, a panel)
    # is drawn over them. Otherwise the press or the release lands on something else.
    for end, (x, y) in ((source, (sx, sy)), (target, (tx, ty))):
        cover = end.evaluate(
            """(el, [x, y]) => { const e = document.elementFromPoint(x, y);
                if (el.contains(e)) return null;
                const n = e?.closest('.react-flow__node, .react-flow__edge, [data-testid]');
                const name = n?.getAttribute('data-id') ?? n?.getAttribute('data-testid');
                return [e?.tagName, e?.className?.baseVal ?? e?.className, name].join(' '); }""",
            [x, y],
        )
        assert cover is None, f"a handle at ({x:.0f}, {y:.0f}) is covered by {cover}"
    page.mouse.move(sx, sy)
    page.mouse.down()
    page.mouse.move((sx + tx) / 2, (sy + ty) / 2, steps=8)
    page.mouse.move(tx, ty, steps=8)
    page.mouse.up()


def store_doc(page: Any) -> dict[str, Any]:
    """The document the editor shows (what the server answered last)."""
    return dict(page.evaluate("() => window.dualflow.editor.store.doc"))


# --------------------------------------------------------------------------------------
# Names, not ids: what the editor writes for a user names elements by their
# names; an id may only be a tooltip. Checked on every browser test's page at its end.

TEXT_PLACES = (
    '[data-testid="diagnostics"] li',
    '[data-testid="status"]',
    '[data-testid="inspector"]',
    ".error-box",
    '[data-testid="run-outcome"]',
    '[data-testid="connect-refusal"]',
)


def bare_ids(page: Any) -> list[tuple[str, str]]:
    """(id, text) for each element id of the open document found as a word in what the
    editor shows: diagnostics, the status bar, the inspector, error boxes, run outcomes."""
    if page.is_closed():
        return []
    found = page.evaluate(
        """(places) => {
            const store = window.dualflow && window.dualflow.editor && window.dualflow.editor.store;
            if (!store || !store.doc) return [];
            const ids = new Set();
            const walk = (v) => {
                if (Array.isArray(v)) v.forEach(walk);
                else if (v && typeof v === "object") {
                    if (typeof v.id === "string") ids.add(v.id);
                    Object.values(v).forEach(walk);
                }
            };
            walk(store.doc.body); walk(store.doc.declarations || {});
            const out = [];
            for (const sel of places)
                for (const el of document.querySelectorAll(sel)) {
                    const text = el.innerText || "";
                    for (const word of text.split(/[^A-Za-z0-9_]+/))
                        if (ids.has(word)) out.push([word, text.slice(0, 200)]);
                }
            return out;
        }""",
        list(TEXT_PLACES),
    )
    return [(str(a), str(b)) for a, b in found]


ALL_ON_SCREEN = """(v) => {
    const pane = document.querySelector(`[data-view="${v}"] .react-flow__renderer`)
        .getBoundingClientRect();
    return [...document.querySelectorAll(`[data-view="${v}"] .react-flow__node`)]
        .every((n) => { const b = n.getBoundingClientRect();
            return b.left >= pane.left - 0.5 && b.top >= pane.top - 0.5
                && b.right <= pane.right + 0.5 && b.bottom <= pane.bottom + 0.5; });
}"""


def fit(page: Any, view_id: str) -> None:
    """View ▸ Fit by its key in a view, then wait until the view has drawn the fit (its
    `data-fits` counts the fits drawn) and every node is inside it. Waiting for the nodes
    alone is not enough: they may all be on screen before the fit zooms them."""
    area = view(page, view_id)
    before = int(area.get_attribute("data-fits") or "0")
    area.locator(".react-flow__pane").click(position={"x": 4, "y": 4})
    page.keyboard.press("Shift+F")
    page.wait_for_function(
        "([v, n]) => Number(document.querySelector(`[data-view=\"${v}\"]`)"
        "?.dataset.fits ?? 0) > n",
        arg=[view_id, before],
    )
    page.wait_for_function(ALL_ON_SCREEN, arg=view_id)
