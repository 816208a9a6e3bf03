"""POST /api/c-functions/import (docs/api.md, "Imported C functions"): the preview, the
import into a stored library with its source kept by hash, the refusals as 422 with each
coded diagnostic, the size bounds; and a program importing the library generates C that
calls the function."""

from __future__ import annotations

import json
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


def test_a_program_over_the_imported_library_generates_its_call(tmp_path: Path) -> None:
    # ThreeAxisFiltered over the stored library `myfilters` instead of the shipped one
    text = (ROOT / "examples" / "three_axis_filtered.json").read_text()
    text = text.replace('"filters.sp_filter"', '"myfilters.sp_filter"')
    doc = json.loads(text.replace('"library": "filters"', '"library": "myfilters"'))
    doc["name"] = "MyFiltered"
    with client(tmp_path) as api:
        assert api.post("/api/c-functions/import", json=_body()).status_code == 200
        r = api.post("/api/programs", json={"document": doc})
        assert r.status_code == 201 and r.json()["diagnostics"] == [], r.text
        r = api.post("/api/programs/MyFiltered/generate", json={"language": "c"})
        assert r.status_code == 200, r.text
        paths = {f["path"] for f in r.json()["files"]}
        digest = next(p.split("/")[1] for p in paths if p.endswith("setpoint_filter.c"))
        assert {f"csrc/dfc_{digest}.c", "csrc/dfc_decls.h", "dualflow_c/cfun_build.py"} <= paths
