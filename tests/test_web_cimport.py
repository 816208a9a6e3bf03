"""File ▸ Import C function in the browser (docs/editor.md; issue 19 acceptance): a header
and its source through the dialog, the interface previewed, the library stored; then the
new block is placed from the palette and connected, and the program checks clean."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import weblib
from playwright.sync_api import expect
from weblib import connect, drop, handle, store_doc, wait_revision

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args

ROOT = Path(__file__).resolve().parent.parent
(BUNDLE,) = (ROOT / "examples" / "libraries" / "csrc").iterdir()


def _file(name: str) -> dict[str, Any]:
    return {"name": name, "mimeType": "text/plain", "buffer": (BUNDLE / name).read_bytes()}


def test_import_a_c_function_then_place_and_connect_its_block(page: Any, live_server: Any) -> None:
    page.set_default_timeout(weblib.TIMEOUT_MS)
    page.goto(live_server.url + "/")
    page.get_by_test_id("start-new").click()
    page.get_by_test_id("new-program-name").fill("WithC")
    page.get_by_test_id("new-program-create").click()
    wait_revision(page, 2)
    df = "df1"

    page.locator(".menubar .menu > button", has_text="File").click()
    page.get_by_test_id("menu-import-c").click()
    page.get_by_test_id("cimport-library").fill("spf")
    # a refused header first: its coded diagnostic names the parameter
    page.get_by_test_id("cimport-header").set_input_files(
        {"name": "bad.h", "mimeType": "text/plain", "buffer": b"double mean(const double *u);\n"}
    )
    page.get_by_test_id("cimport-source").set_input_files(_file("setpoint_filter.c"))
    expect(page.get_by_test_id("cimport-errors")).to_contain_text("CI013 error bad.h:mean(u)")
    expect(page.get_by_test_id("cimport-import")).to_be_disabled()
    page.get_by_test_id("cimport-header").set_input_files(_file("setpoint_filter.h"))
    preview = page.get_by_test_id("cimport-preview")
    expect(preview).to_contain_text("spf.sp_filter")
    expect(preview).to_contain_text("u: ARRAY OF REAL")
    expect(preview).to_contain_text("↔ y: ARRAY OF REAL")
    page.get_by_test_id("cimport-import").click()
    expect(page.get_by_test_id("status")).to_contain_text("imported 1 C function(s) into spf")
    with live_server.http() as h:
        assert h.get("/api/libraries/spf").json()["revision"] == 1

    # the block from the palette (its library imported with it), and a variable
    drop(page, "function:spf.sp_filter", df, 150, 120)
    wait_revision(page, 3)
    drop(page, "variable:Variable", df, 450, 120)
    wait_revision(page, 4)
    doc = store_doc(page)
    assert {"library": "spf", "version": "1.0"} in doc["imports"]
    nodes = {n["kind"]: n for n in doc["body"]["dataflow"]["nodes"]}
    inst, var = nodes["instance"], nodes["variable"]
    assert inst["function"] == "spf.sp_filter"
    # the variable holds the filter's state: ARRAY 3 OF REAL (the inspector's type field)
    weblib.node(page, df, var["id"]).click()
    box = page.get_by_test_id("inspector").get_by_test_id("inspector-type")
    box.fill("ARRAY 3 OF REAL")
    box.press("Enter")
    wait_revision(page, 5)
    connect(page, handle(page, df, inst["id"], "out:y"), handle(page, df, var["id"], "in:"))
    wait_revision(page, 6)
    stored = live_server.document("WithC")["document"]
    (conn,) = stored["body"]["dataflow"]["connections"]
    assert conn["source"] == {"node": inst["id"], "path": ["y"]}
    assert conn["sinks"] == [{"node": var["id"], "path": []}]
