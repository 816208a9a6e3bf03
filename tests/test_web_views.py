"""The two views of the editor as a user sees them: Fit brings every node on
screen after any edit; selecting an element in one view lights its counterparts in the
other. Judged from what Chromium draws (bounding boxes, classes), against a live server."""

from __future__ import annotations

import re
from typing import Any

import pictures
import pytest
import weblib
from playwright.sync_api import expect
from weblib import node, open_program, revision_of, store_doc, view, wait_revision

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def off_screen(page: Any, view_id: str) -> list[str]:
    """The nodes of a view that are not wholly inside its pane."""
    pane = view(page, view_id).locator(".react-flow__renderer").bounding_box()
    assert pane is not None
    out = []
    for n in view(page, view_id).locator(".react-flow__node").all():
        b = n.bounding_box()
        if b is None or not (
            b["x"] >= pane["x"] - 0.5
            and b["y"] >= pane["y"] - 0.5
            and b["x"] + b["width"] <= pane["x"] + pane["width"] + 0.5
            and b["y"] + b["height"] <= pane["y"] + pane["height"] + 0.5
        ):
            out.append(str(n.get_attribute("data-id")))
    return out


def zoom_in(page: Any, view_id: str, times: int = 4) -> None:
    for _ in range(times):
        view(page, view_id).locator(".react-flow__controls-zoomin").click()


def fit_by_key(page: Any, view_id: str) -> None:
    view(page, view_id).locator(".react-flow__pane").click(position={"x": 5, "y": 5})
    page.keyboard.press("Shift+F")


def fit_by_button(page: Any, view_id: str) -> None:
    view(page, view_id).locator(".react-flow__controls-fitview").click()


def expect_all_on_screen(page: Any, view_id: str) -> None:
    """Fit may animate: wait (for the application's drawing, not a fixed time) until every
    node is inside the pane."""
    page.wait_for_function(weblib.ALL_ON_SCREEN, arg=view_id)
    assert off_screen(page, view_id) == []


def test_fit_fits_after_a_move_and_a_rename_in_both_views(page: Any, live_server: Any) -> None:
    live_server.import_copy("pick_and_place.json", "FitAfterEdits")
    open_program(page, live_server, "FitAfterEdits")
    doc = store_doc(page)
    cf = next(k for k in doc["layout"] if k.startswith("cf"))
    start = revision_of(page)

    # Move a block of the data-flow view far to the right: an edit of the layout.
    grasp = next(n["id"] for n in doc["body"]["dataflow"]["nodes"] if n.get("name") == "Grasp")
    box = node(page, "df1", grasp).bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + 20, box["y"] + 10)
    page.mouse.down()
    page.mouse.move(box["x"] + 320, box["y"] + 260, steps=10)
    page.mouse.up()
    wait_revision(page, start + 1)
    # Rename it in the inspector: an edit of the model, both views redraw.
    node(page, "df1", grasp).click()
    name = page.get_by_test_id("inspector-name")
    name.fill("GraspIt")
    name.press("Enter")
    wait_revision(page, start + 2)

    for view_id in ("df1", cf):
        zoom_in(page, view_id)
        assert off_screen(page, view_id), "zoomed in, some nodes leave the screen"
        fit_by_key(page, view_id)
        expect_all_on_screen(page, view_id)
        zoom_in(page, view_id)
        fit_by_button(page, view_id)
        expect_all_on_screen(page, view_id)
    expect(view(page, "df1").locator(".react-flow__node", has_text="GraspIt")).to_be_visible()


def lit(page: Any, view_id: str) -> set[str]:
    ids = view(page, view_id).locator(".react-flow__node.counterpart").evaluate_all(
        "(ns) => ns.map((n) => n.dataset.id)"
    )
    return {str(i) for i in ids}


@pytest.mark.pictures
def test_selecting_an_element_lights_exactly_its_counterparts_in_the_other_view(
    page: Any, live_server: Any
) -> None:
    open_program(page, live_server, "PickAndPlace")
    doc = store_doc(page)
    cf = next(k for k in doc["layout"] if k.startswith("cf"))
    df_nodes = doc["body"]["dataflow"]["nodes"]
    actions = [n for n in doc["body"]["controlflow"]["nodes"] if n["kind"] == "action"]
    names = {n["id"]: n.get("name") for n in df_nodes}
    instances = [n for n in df_nodes if n["kind"] == "instance"]
    assert instances and actions

    for inst in instances:
        expected = {f"{cf}/{a['id']}" for a in actions if inst["id"] in a["instances"]}
        assert expected, inst["name"]
        page.evaluate("(id) => window.dualflow.editor.select([id])", f"df1/{inst['id']}")
        page.wait_for_function(
            "([v, n]) => document.querySelectorAll(`[data-view=\"${v}\"] "
            ".react-flow__node.counterpart`).length === n",
            arg=[cf, len(expected)],
        )
        assert lit(page, cf) == expected, inst["name"]
        assert lit(page, "df1") == set()
        # the inspector names the actions, by the names a user reads
        runs_in = page.get_by_test_id("inspector-runs-in")
        for a in actions:
            if inst["id"] in a["instances"]:
                label = ", ".join(names[i] for i in a["instances"])
                expect(runs_in).to_contain_text(label)

    for action in actions:
        expected = {f"df1/{i}" for i in action["instances"]}
        node(page, cf, action["id"]).click()
        page.wait_for_function(
            "(n) => document.querySelectorAll('[data-view=\"df1\"] "
            ".react-flow__node.counterpart').length === n",
            arg=len(expected),
        )
        assert lit(page, "df1") == expected, action["id"]
        runs = page.get_by_test_id("inspector-runs")
        for i in action["instances"]:
            expect(runs).to_contain_text(str(names[i]))
        assert action["instances"][0] not in runs.inner_text().split()  # names, not ids

    # A click on a counterpart in the inspector selects it: the view changes over.
    action = actions[0]
    node(page, cf, action["id"]).click()
    page.get_by_test_id("counterpart-link").first.click()
    first = f"df1/{action['instances'][0]}"
    expect(node(page, "df1", action["instances"][0])).to_have_class(re.compile(r"\bselected\b"))
    assert f"{cf}/{action['id']}" in lit(page, cf), first

    # For docs/editor.md: Grasp selected in the data flow, its action lit in the control flow.
    grasp = next(n["id"] for n in instances if n["name"] == "Grasp")
    page.evaluate("(id) => window.dualflow.editor.select([id])", f"df1/{grasp}")
    expect(view(page, cf).locator(".react-flow__node.counterpart")).to_have_count(1)
    page.mouse.move(0, 0)
    pictures.taken("editor-linked-views.png", page.locator(".views").screenshot())
