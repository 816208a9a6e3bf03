"""Serving the browser editor (web/dist) from the same app as the API (docs/architecture.md).

    mount_editor(app, dist=None)

The built single-page app is mounted at `/` after every API route. A path with no file
extension that is not under `api/` (e.g. `/edit/PickAndPlace`) gets `index.html`, so the
editor's own addresses survive a reload; unknown API paths keep their JSON 404. Hashed
assets under `/assets` are cached for a year, `index.html` never. When the editor has not
been built (no `web/dist`), `/` says how to build it and the API works as before.
"""

from __future__ import annotations

import os
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import HTMLResponse
from starlette.exceptions import HTTPException
from starlette.responses import Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

from .settings import PROJECT_DIR

DEFAULT_DIST = PROJECT_DIR / "web" / "dist"
ASSET_CACHE = "public, max-age=31536000, immutable"

NOT_BUILT = """<!doctype html><title>Dualflow</title>
<p>The editor has not been built: run <code>make run</code> (or
<code>npm --prefix web ci &amp;&amp; npm --prefix web run build</code>).
The API is at <a href="/docs">/docs</a>.</p>"""


class EditorFiles(StaticFiles):
    """Static files with the single-page-app fallback and cache headers."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        try:
            response = await super().get_response(path, scope)
        except HTTPException as exc:
            if exc.status_code != 404 or not _is_page(path):
                raise
            response = await super().get_response("index.html", scope)
        if response.status_code == 404 and _is_page(path):
            response = await super().get_response("index.html", scope)
        if path.startswith("assets/"):
            response.headers["Cache-Control"] = ASSET_CACHE
        elif response.headers.get("content-type", "").startswith("text/html"):
            response.headers["Cache-Control"] = "no-cache"
        return response


def _is_page(path: str) -> bool:
    head = path.strip("/")
    if head == "api" or head.startswith("api/"):
        return False
    return "." not in head.rsplit("/", 1)[-1]


def editor_dist() -> Path:
    """Where the built editor is: DUALFLOW_WEB_DIST, else the project's web/dist."""
    return Path(os.environ.get("DUALFLOW_WEB_DIST") or DEFAULT_DIST)


def mount_editor(app: FastAPI, dist: Path | None = None) -> None:
    """Mount the editor at `/`; call after every API route."""
    root = dist or editor_dist()
    if (root / "index.html").is_file():
        app.mount("/", EditorFiles(directory=root, html=True, check_dir=False), name="editor")
        return

    @app.get("/", include_in_schema=False, response_class=HTMLResponse)
    def editor_not_built() -> str:
        return NOT_BUILT
