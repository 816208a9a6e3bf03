"""The editor's everyday habits, as a Simulink or 4diac user expects them:
palette search, double-click and Enter; Esc for menus, dialogs and field edits; a context
menu on the empty canvas; Ctrl+S; a delete that takes the other view's counterparts along
says so, with Undo; copies land beside the originals; counterparts made in the other view
get a place there; a favicon."""

from __future__ import annotations

import re
from typing import Any

import httpx
import pictures
import pytest
import weblib
from playwright.sync_api import expect
from weblib import drop, node, open_program, revision_of, store_doc, view, wait_revision

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def test_favicon(page: Any, live_server: Any) -> None:
    with httpx.Client(base_url=live_server.url) as h:
        for path in ("/favicon.ico", "/favicon.svg"):
            r = h.get(path)
            assert r.status_code == 200 and r.headers["content-type"].startswith("image/"), path
    open_program(page, live_server, "PickAndPlace")
    assert page.locator('link[rel="icon"]').get_attribute("href") == "/favicon.svg"


def test_palette_search_double_click_and_enter_place_items(page: Any, live_server: Any) -> None:
    live_server.import_copy("pick_and_place.json", "PaletteHabits")
    open_program(page, live_server, "PaletteHabits")
    search = page.get_by_test_id("palette-search")
    search.fill("grasp")
    expect(page.get_by_test_id("palette-function:std.Grasp")).to_be_visible()
    expect(page.get_by_test_id("palette-function:std.Move")).to_have_count(0)
    search.press("Escape")
    expect(page.get_by_test_id("palette-function:std.Move")).to_be_visible()

    start = revision_of(page)
    before = {n["id"] for n in store_doc(page)["body"]["dataflow"]["nodes"]}
    page.get_by_test_id("palette-function:std.Move").dblclick()
    wait_revision(page, start + 1)
    doc = store_doc(page)
    (new,) = [n for n in doc["body"]["dataflow"]["nodes"] if n["id"] not in before]
    action = next(
        a for a in doc["body"]["controlflow"]["nodes"] if new["id"] in a.get("instances", [])
    )
    cf = next(k for k in doc["layout"] if k.startswith("cf"))
    # both the block and its counterpart action have a place of their own
    assert new["id"] in doc["layout"]["df1"] and action["id"] in doc["layout"][cf]
    lowest = max(b["y"] for k, b in doc["layout"][cf].items() if k != action["id"])
    assert doc["layout"][cf][action["id"]]["y"] > lowest  # below the rest, not on it

    page.get_by_test_id("palette-constant:Constant").focus()
    page.keyboard.press("Enter")
    wait_revision(page, start + 2)
    kinds = [n["kind"] for n in store_doc(page)["body"]["dataflow"]["nodes"]]
    assert (
        kinds.count("constant")
        == sum(1 for n in doc["body"]["dataflow"]["nodes"] if n["kind"] == "constant") + 1
    )


def test_escape_closes_menus_and_dialogs_and_cancels_a_field_edit(
    page: Any, live_server: Any
) -> None:
    live_server.import_copy("pick_and_place.json", "EscHabits")
    open_program(page, live_server, "EscHabits")
    page.locator(".menubar .menu > button", has_text="File").click()
    expect(page.locator(".dropdown")).to_be_visible()
    page.keyboard.press("Escape")
    expect(page.locator(".dropdown")).to_have_count(0)

    page.keyboard.press("Shift+?")
    expect(page.get_by_role("dialog")).to_be_visible()
    page.keyboard.press("Escape")
    expect(page.get_by_role("dialog")).to_have_count(0)

    start = revision_of(page)
    grasp = next(
        n["id"] for n in store_doc(page)["body"]["dataflow"]["nodes"] if n.get("name") == "Grasp"
    )
    node(page, "df1", grasp).click()
    name = page.get_by_test_id("inspector-name")
    name.fill("Changed")
    name.press("Escape")
    expect(name).to_have_value("Grasp")
    name.press("Enter")  # nothing to send: the value is the stored one
    assert revision_of(page) == start


@pytest.mark.pictures
def test_canvas_context_menu_and_ctrl_s(page: Any, live_server: Any) -> None:
    live_server.import_copy("pick_and_place.json", "ContextHabits")
    open_program(page, live_server, "ContextHabits")
    pane = view(page, "df1").locator(".react-flow__pane")
    pane.click(button="right", position={"x": 20, "y": 20})
    menu = page.locator(".context-menu")
    for label in ("Insert function…", "Paste", "Auto-layout", "Fit"):
        expect(menu.get_by_role("menuitem", name=label)).to_be_visible()
    pictures.taken("editor-canvas-menu.png", page.locator(".views").screenshot())
    menu.get_by_role("menuitem", name="Insert function…").click()
    expect(page.get_by_role("dialog")).to_be_visible()
    items = page.locator(".picker li")
    every = items.count()
    page.get_by_test_id("picker-search").fill("Grasp")
    expect(items.filter(has_text="std.Grasp")).to_have_count(1)
    expect(items).not_to_have_count(every)
    assert all("grasp" in t.lower() for t in items.all_inner_texts())
    page.keyboard.press("Escape")
    expect(page.get_by_role("dialog")).to_have_count(0)

    page.keyboard.press("Control+s")
    expect(page.get_by_test_id("status")).to_have_text(
        re.compile(r"all changes are saved: ContextHabits revision \d+")
    )


def test_delete_says_what_the_other_view_loses_and_undo_brings_it_back(
    page: Any, live_server: Any
) -> None:
    live_server.import_copy("pick_and_place.json", "DeleteHabits")
    open_program(page, live_server, "DeleteHabits")
    doc = store_doc(page)
    release = next(n["id"] for n in doc["body"]["dataflow"]["nodes"] if n.get("name") == "Release")
    start = revision_of(page)
    node(page, "df1", release).click()
    page.keyboard.press("Delete")
    wait_revision(page, start + 1)
    expect(page.get_by_test_id("status")).to_contain_text(
        "also removed in the control flow: Release"
    )
    page.get_by_test_id("status-undo").click()
    wait_revision(page, start + 2)
    assert any(n.get("name") == "Release" for n in store_doc(page)["body"]["dataflow"]["nodes"])


def test_a_drop_into_an_empty_program_places_every_counterpart(page: Any, live_server: Any) -> None:
    page.goto(live_server.url + "/")
    page.get_by_test_id("start-new").click()
    page.get_by_test_id("new-program-name").fill("PlacedCounterparts")
    page.get_by_test_id("new-program-create").click()
    wait_revision(page, 2)
    drop(page, "function:std.Move", "cf2", 200, 200)
    wait_revision(page, 3)
    doc = store_doc(page)
    for view_id, nodes in (
        ("df1", doc["body"]["dataflow"]["nodes"]),
        ("cf2", doc["body"]["controlflow"]["nodes"]),
    ):
        unplaced = [n["id"] for n in nodes if n["id"] not in doc["layout"].get(view_id, {})]
        assert unplaced == [], (view_id, unplaced)
    start = next(n for n in doc["body"]["controlflow"]["nodes"] if n["kind"] == "start")
    action = next(n for n in doc["body"]["controlflow"]["nodes"] if n["kind"] == "action")
    assert doc["layout"]["cf2"][start["id"]]["y"] < doc["layout"]["cf2"][action["id"]]["y"]


def test_undo_and_redo_survive_a_reload(page: Any, live_server: Any) -> None:
    """Delete Release, reload: Edit ▸ Undo names the gesture and brings Release back;
    reload again: Redo deletes it again. The history comes from the stored revisions."""
    live_server.import_copy("pick_and_place.json", "ReloadHistory")
    open_program(page, live_server, "ReloadHistory")

    def names() -> list[str]:
        return [n.get("name") for n in store_doc(page)["body"]["dataflow"]["nodes"]]

    release = next(
        n["id"] for n in store_doc(page)["body"]["dataflow"]["nodes"] if n.get("name") == "Release"
    )
    start = revision_of(page)
    node(page, "df1", release).click()
    page.keyboard.press("Delete")
    wait_revision(page, start + 1)
    assert "Release" not in names()

    def edit_item(label: str) -> Any:
        page.get_by_role("menuitem", name="Edit", exact=True).click()
        return page.get_by_role("menuitem", name=re.compile(rf"^{label}\b"))

    # Each after a reload: Undo brings Release back, Redo deletes it again.
    for k, (command, there) in enumerate((("Undo", True), ("Redo", False))):
        page.reload()
        open_program(page, live_server, "ReloadHistory")
        item = edit_item(command)
        expect(item).to_have_text(re.compile(rf"{command} delete"))
        expect(item).to_be_enabled()
        item.click()
        wait_revision(page, start + 2 + k)
        assert ("Release" in names()) == there, command
    with live_server.http() as h:
        comments = [r["comment"] for r in h.get("/api/programs/ReloadHistory/revisions").json()]
    assert comments[-3:] == [comments[-3], f"undo {comments[-3]}", f"redo {comments[-3]}"]
