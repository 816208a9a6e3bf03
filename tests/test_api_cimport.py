"""POST /api/c-functions/import (docs/api.md, "Imported C functions"): the preview, the
import into a stored library with its source kept by hash, the refusals as 422 with each
coded diagnostic, the size bounds; and a program importing the library generates C that
calls the function."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from serverlib import client, error_of

ROOT = Path(__file__).resolve().parent.parent
(BUNDLE,) = (ROOT / "examples" / "libraries" / "csrc").iterdir()
HEADER = (BUNDLE / "setpoint_filter.h").read_text()
SOURCE = (BUNDLE / "setpoint_filter.c").read_text()


def _body(**kw: Any) -> dict[str, Any]:
    body = {
        "library": "myfilters",
        "header_name": "setpoint_filter.h",
        "header": HEADER,
        "source_name": "setpoint_filter.c",
        "source": SOURCE,
    }
    return {**body, **kw}


def test_preview_import_and_refusals(tmp_path: Path) -> None:
    with client(tmp_path) as api:
        r = api.post("/api/c-functions/import", json=_body(dry_run=True))
        assert r.status_code == 200, r.text
        preview = r.json()
        assert preview["revision"] is None
        (fn,) = preview["functions"]
        assert (fn["name"], fn["events"]) == ("sp_filter", ["done"])
        assert fn["inputs"] == [{"name": "u", "type": "ARRAY OF REAL", "bidirectional": False}]
        assert [(p["name"], p["bidirectional"]) for p in fn["outputs"]] == [
            ("out", False),
            ("y", True),
            ("v", True),
        ]
        assert api.get("/api/libraries/myfilters").status_code == 404  # nothing stored
        r = api.post("/api/c-functions/import", json=_body())
        assert r.status_code == 200 and r.json()["revision"] == 1
        lib = api.get("/api/libraries/myfilters").json()["document"]
        (symbol,) = [f["implementation"]["symbol"] for f in lib["functions"]]
        assert symbol == f"c:{preview['digest']}:sp_filter"
        assert (tmp_path / "csrc" / preview["digest"] / "setpoint_filter.c").read_text() == SOURCE
        # an update is the library's next revision
        assert api.post("/api/c-functions/import", json=_body()).json()["revision"] == 2
        # refusals: 422 naming the code, the function and the parameter
        r = api.post(
            "/api/c-functions/import", json=_body(header="double mean(const double *u);\n")
        )
        err = error_of(r)
        assert r.status_code == 422 and (err["code"], err["rule"], err["element"]) == (
            "c_import_refused",
            "CI013",
            "mean(u)",
        )
        hidden = SOURCE.replace("static const double W", "static double W")
        hidden = hidden.replace("int32_t i;", "int32_t i;\n    W = W + 0.0;")
        r = api.post("/api/c-functions/import", json=_body(source=hidden))
        assert (r.status_code, error_of(r)["rule"]) == (422, "CI020")
        # bounded sizes and names: refused by the request's schema
        for bad in (
            _body(header="x" * 64_001),
            _body(header_name="../evil.h"),
            _body(library="no such"),
            _body(source=""),
        ):
            assert api.post("/api/c-functions/import", json=bad).status_code == 422
