"""The editor's typed API client is generated at build time from `web/openapi.json`, a
checked-in copy of the server's OpenAPI document, so that building the editor needs no
running server. This test keeps the copy equal to what the app publishes.

When the API changes, refresh the copy with:

    .venv/bin/python tests/test_web_openapi.py
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
COPY = ROOT / "web" / "openapi.json"


def live_schema() -> dict[str, Any]:
    from server.app import create_app
    from server.settings import Settings

    with tempfile.TemporaryDirectory() as tmp:
        app = create_app(Settings(database=str(Path(tmp) / "o.db"), examples_dir=None))
        schema: dict[str, Any] = app.openapi()
        app.state.storage.close()
    return json.loads(json.dumps(schema))


def test_the_editors_copy_of_the_openapi_document_is_current() -> None:
    copy = json.loads(COPY.read_text(encoding="utf-8"))
    assert copy == live_schema(), (
        "web/openapi.json differs from the app's OpenAPI document: "
        "run `.venv/bin/python tests/test_web_openapi.py` and rebuild the editor"
    )


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    COPY.write_text(json.dumps(live_schema(), indent=2, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {COPY.relative_to(ROOT)}")
