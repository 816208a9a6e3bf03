"""The run dock's Sweep tab end to end (docs/sweeps.md): Playwright drives Debian's
Chromium against a live server (tests/weblib.py). A 3 x 1 sweep of PickAndPlace over the
object's x offset; the map shows the server's rows (each cell's outcome as the API
answers it), hovering names the run, a click runs it alone in the run panel."""

from __future__ import annotations

from typing import Any

import weblib
from playwright.sync_api import expect
from weblib import open_program

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def test_sweep_panel_maps_the_runs_and_opens_one(
    page: Any, live_server: Any, c_toolchain: None
) -> None:
    live_server.import_copy("pick_and_place.json", "SweepPP")
    open_program(page, live_server, "SweepPP")
    page.get_by_role("menuitem", name="Program", exact=True).click()
    page.get_by_test_id("menu-run").click()
    page.get_by_test_id("dock-tab-sweep").click()
    panel = page.get_by_test_id("sweep-panel")
    expect(panel).to_be_visible()
    for field, value in (("start", "-0.03"), ("stop", "0.03"), ("num", "3")):
        page.get_by_test_id(f"sweep-x-{field}").fill(value)
    for field, value in (("start", "0"), ("stop", "0"), ("num", "1")):
        page.get_by_test_id(f"sweep-y-{field}").fill(value)
    page.get_by_test_id("sweep-start").click()
    progress = page.get_by_test_id("sweep-progress")
    expect(progress).to_have_attribute("data-state", "done", timeout=240_000)
    expect(progress).to_contain_text("3 of 3 runs")
    sid = progress.get_attribute("data-id")
    with live_server.http() as h:
        rows = h.get(f"/api/sweeps/{sid}/results").json()["rows"]
    cells = page.get_by_test_id("sweep-cell")
    expect(cells).to_have_count(3)
    want = {str(r["index"]): "done" if r["event"] == "done" else r["error_code"] for r in rows}
    shown = {c.get_attribute("data-index"): c.get_attribute("data-outcome") for c in cells.all()}
    assert shown == want
    assert sorted(want.values()) == ["done", "missed", "missed"]  # 30 mm off: outside the fingers
    done = next(i for i, k in want.items() if k == "done")
    cell = page.locator(f'[data-testid="sweep-cell"][data-index="{done}"]')
    cell.hover()
    expect(page.get_by_test_id("sweep-hover")).to_contain_text(f"run {done}: done")
    cell.click()
    expect(page.get_by_test_id("run-panel")).to_be_visible()
    expect(page.get_by_test_id("run-progress")).to_have_attribute(
        "data-state", "done", timeout=240_000
    )
    expect(page.get_by_test_id("run-beside")).to_be_visible()
