"""The interactive API documentation works offline (server/apidocs.py): Chromium opens
/docs and /redoc with every request that does not go to the app aborted, and finds the
operations listed."""

from __future__ import annotations

from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest
import weblib
from playwright.sync_api import expect

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args

REDOC_FOOTER_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"


def _only_the_app(page: Any, server: Any) -> list[str]:
    """Abort every request that leaves the app; the list of what was aborted."""
    app = urlsplit(server.url).netloc
    aborted: list[str] = []

    def route(rt: Any) -> None:
        url = rt.request.url
        if url.startswith(("data:", "blob:")) or urlsplit(url).netloc == app:
            rt.continue_()
        else:
            aborted.append(url)
            rt.abort()

    page.route("**/*", route)
    return aborted


@pytest.mark.parametrize(
    ("path", "operation"),
    [
        ("/docs", '.opblock[id*="listPrograms"]'),
        ("/redoc", '[data-section-id*="listPrograms"]'),
    ],
)
def test_api_docs_render_with_no_network(
    page: Any, live_server: Any, path: str, operation: str
) -> None:
    aborted = _only_the_app(page, live_server)
    page.set_default_timeout(60_000)
    page.goto(live_server.url + path)
    expect(page.locator(operation).first).to_be_attached()
    # every operation of the API is listed, not just the first
    with httpx.Client(base_url=live_server.url) as h:
        paths = h.get("/openapi.json").json()["paths"]
    ids = [op["operationId"] for item in paths.values() for op in item.values()]
    assert len(ids) > 20
    body = page.content()
    missing = [i for i in ids if i not in body]
    assert not missing, missing[:5]
    # Nothing needed came from elsewhere; ReDoc asks for the logo of its "API docs by
    # Redocly" footer, which no option of ReDoc 2 turns off (the page is whole without it).
    assert [u for u in aborted if u != REDOC_FOOTER_LOGO] == []
