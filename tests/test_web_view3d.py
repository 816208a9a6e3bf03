"""The 3D view in the editor's run panel, end to end: Playwright drives Debian's
Chromium (WebGL through SwiftShader) against a live server (tests/weblib.py). The run
starts from the panel; what the view shows is judged from the run's own trace."""

from __future__ import annotations

import io
import math
import time
from pathlib import Path
from typing import Any

import pictures
import pytest
import weblib
from playwright.sync_api import expect
from weblib import ROOT, open_program, webgl_browser  # noqa: F401  (`browser`, with WebGL)

from machine import load_scenario

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args




def run_from_panel(page: Any, server: Any, name: str, scenario: str, event: str) -> str:
    """Open a copy of PickAndPlace, run it on `scenario` (python, single) from the run
    panel and wait for the outcome; the run's id."""
    server.import_copy("pick_and_place.json", name)
    open_program(page, server, name)
    page.get_by_role("menuitem", name="Program", exact=True).click()
    page.get_by_test_id("menu-run").click()
    page.get_by_test_id("run-scenario").select_option(scenario)
    page.get_by_test_id("run-language").select_option("python")
    page.get_by_test_id("run-mapping").select_option("single")
    with page.expect_response(
        lambda r: r.url.endswith("/api/runs") and r.request.method == "POST"
    ) as started:
        page.get_by_test_id("run-start").click()
    assert started.value.status == 202, started.value.text()
    expect(page.get_by_test_id("run-outcome")).to_have_attribute(
        "data-event", event, timeout=60_000
    )
    return str(started.value.json()["id"])


def not_blank(png: bytes) -> tuple[float, int]:
    """The share of pixels that differ from the most common colour, and how many colours
    there are: a drawn scene has both well above a blank or single-colour canvas."""
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    colours = image.getcolors(maxcolors=1 << 24) or []
    background = max(colours)[0]
    total = image.width * image.height
    return 1 - background / total, len(colours)


@pytest.mark.pictures
def test_dx_plus10_in_the_3d_view_is_drawn(page: Any, live_server: Any) -> None:
    run_id = run_from_panel(page, live_server, "View3DPlus10", "dx_plus10", "done")
    view = page.get_by_test_id("view3d")
    expect(view).to_be_visible()
    # After the run the scene is a replay at the panel's time (the end of the trace).
    shown = page.get_by_test_id("view3d-time")
    expect(shown).to_have_attribute("data-mode", "replay")
    expect(page.get_by_test_id("view3d-error")).to_have_count(0)
    expect(shown).not_to_have_attribute("data-t", "")
    with live_server.http() as h:
        info = h.get("/api/view3d").json()
    assert info["run"] == run_id and info["mode"] == "replay", info
    expect(page.get_by_test_id("interference-none")).to_be_visible()

    # The scene loads when asked for (it would share the editor's main thread).
    expect(page.get_by_test_id("view3d-frame")).to_have_count(0)
    page.get_by_test_id("view3d-show").click()
    frame = page.frame_locator('[data-testid="view3d-frame"]')
    canvas = frame.locator("canvas").first
    expect(canvas).to_be_visible(timeout=60_000)
    # viser's control panel starts minimised (server/view3d/scene.py); its notice about
    # software WebGL (this is SwiftShader) would hide the machine: hidden by a style,
    # whether or not it has come yet (no pointer click on viser's animated elements: it
    # waits for them to be still for two frames, many seconds on loaded cores).
    content = page.get_by_test_id("view3d-frame").element_handle().content_frame()
    assert content is not None
    content.add_style_tag(content=".mantine-Notifications-root { display: none !important }")
    expect(frame.locator('[aria-label="Minimize panel"]')).to_have_count(0)
    page.mouse.move(0, 0)  # no tooltip over the scene
    # Readiness is the picture itself: the client builds the scene from its websocket
    # messages at its own pace, so take screenshots until the machine is drawn.
    deadline = time.monotonic() + 120
    while True:
        png = page.get_by_test_id("view3d-frame").screenshot(timeout=60_000)
        drawn, colours = not_blank(png)
        if (drawn > 0.05 and colours > 50) or time.monotonic() > deadline:
            break
        page.wait_for_timeout(250)
    assert drawn > 0.05 and colours > 50, (drawn, colours)
    pictures.taken("view3d-dx_plus10.png", png)  # README: taken by the suite, stays true
    pictures.taken(
        "run-panel-dx_plus10.png", page.get_by_test_id("dock").screenshot(timeout=60_000)
    )


def test_end_stop_hit_is_listed_at_the_time_the_axis_reaches_its_stop(
    page: Any, live_server: Any
) -> None:
    # This test reads the list, the times and what the server shows, not the scene's
    # pixels (the test above does): the scene is not loaded (its default), so the page's
    # frames are its own.
    run_id = run_from_panel(page, live_server, "View3DEndStop", "end_stop", "error")
    with live_server.http() as h:
        trace = h.get(
            f"/api/runs/{run_id}/trace", params={"format": "json", "channels": "t,x.pos"}
        ).json()["channels"]
    # the x axis' high stop as the scenario sets it (the physics: x rests on it)
    stop_high = (
        load_scenario(ROOT / "examples" / "scenarios" / "end_stop.json").machine.axes[0].stop_high
    )
    first = next(k for k, x in enumerate(trace["x.pos"]) if x >= stop_high - 1e-12)
    t_hit = trace["t"][first]

    # the plots hold the trace (the panel's time is the trace's from then on)
    expect(page.get_by_test_id("run-trace-info")).to_be_visible(timeout=60_000)
    hits = page.locator('[data-testid="interference"][data-kind="end_stop"][data-subject="x"]')
    expect(hits.first).to_be_visible()
    t_start = float(hits.first.get_attribute("data-t-start") or "nan")
    assert math.isclose(t_start, t_hit, abs_tol=1e-9), (t_start, t_hit)

    # Clicking the entry moves the panel's time and the 3D scene there; the entry is lit.
    # (dispatched: the software-rendered scene in the same page can keep Playwright's
    # "stable for two frames" check waiting on a loaded machine)
    hits.first.dispatch_event("click")
    expect(page.get_by_test_id("run-time-value")).to_have_attribute("data-t", str(t_start))
    shown = page.get_by_test_id("view3d-time")
    expect(shown).to_have_attribute("data-tick", str(first))
    expect(hits.first).to_have_attribute("data-active", "true")

    # Play from 1 s at 1x: the time moves on (the trace ends at the hit, 5.7 s of play
    # away), and the 3D view follows it to within a tick.
    page.get_by_test_id("run-time").fill("1")
    expect(shown).to_have_attribute("data-t", "1")
    page.get_by_test_id("run-play").dispatch_event("click")
    clock = page.get_by_test_id("run-time-value")
    expect(clock).not_to_have_attribute("data-t", "1")
    page.wait_for_timeout(500)
    page.get_by_test_id("run-play").dispatch_event("click")
    expect(page.get_by_test_id("run-play")).to_have_attribute("data-playing", "false")
    later = float(page.get_by_test_id("run-time-value").get_attribute("data-t") or "nan")
    assert 1.0 < later < t_start, later
    tick = trace["t"][1] - trace["t"][0]
    deadline = time.monotonic() + 10
    while True:
        at = float(shown.get_attribute("data-t") or "nan")
        if abs(at - later) <= tick * 1.01 or time.monotonic() > deadline:
            break
        page.wait_for_timeout(50)
    assert abs(at - later) <= tick * 1.01, (at, later)

    # The HTML replay is offered for download.
    with page.expect_download() as dl:
        page.get_by_test_id("view3d-export").click()
    path = Path(dl.value.path())
    assert path.read_bytes()[:200].lstrip().lower().startswith(b"<!doctype html"), path
