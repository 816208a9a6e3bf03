"""The browser editor end to end (issue 5 acceptance): Playwright drives Debian's Chromium
against a live server. Each test works on its own program, so they run in any order."""

from __future__ import annotations

import json
import re
from typing import Any

import pictures
import pytest
import weblib
from playwright.sync_api import expect
from weblib import (
    connect,
    drop,
    handle,
    node,
    open_program,
    revision_of,
    store_doc,
    view,
    wait_revision,
)

# Fixtures of the browser tests (weblib): the live server and Chromium's launch arguments.
live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def df_nodes(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return list(doc["body"]["dataflow"]["nodes"])


def cf_nodes(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return list(doc["body"]["controlflow"]["nodes"])


def the(nodes: list[dict[str, Any]], kind: str) -> dict[str, Any]:
    (found,) = [n for n in nodes if n["kind"] == kind]
    return found


def test_a_new_user_draws_a_periodic_expression(page: Any, live_server: Any) -> None:
    """Constant → expression evaluator → variable in the data flow; the matching action
    appears in the control flow; a periodic timer drives it; no diagnostics; the stored
    document holds exactly those elements."""
    page.set_default_timeout(weblib.TIMEOUT_MS)
    page.goto(live_server.url + "/")
    page.get_by_test_id("start-new").click()
    page.get_by_test_id("new-program-name").fill("FirstSteps")
    page.get_by_test_id("new-program-create").click()
    wait_revision(page, 2)  # created, std imported
    df, cf = "df1", "cf2"

    drop(page, "constant:Constant", df, 90, 120)
    wait_revision(page, 3)
    drop(page, "function:std.Expr", df, 300, 120)
    wait_revision(page, 4)
    drop(page, "variable:Variable", df, 520, 120)
    wait_revision(page, 5)
    doc = store_doc(page)
    k = the(df_nodes(doc), "constant")["id"]
    e = the(df_nodes(doc), "instance")["id"]
    v = the(df_nodes(doc), "variable")["id"]
    action = the(cf_nodes(doc), "action")
    # Adding the instance added its action, drawn in the control-flow view.
    expect(node(page, cf, action["id"])).to_contain_text("Expr")

    connect(page, handle(page, df, k, "out:"), handle(page, df, e, "in:x"))
    wait_revision(page, 6)
    connect(page, handle(page, df, e, "out:y"), handle(page, df, v, "in:"))
    wait_revision(page, 7)
    expect(view(page, df).locator(".react-flow__edge")).to_have_count(2)

    drop(page, "flow:Timer", cf, 120, 330)
    wait_revision(page, 8)
    timer = the(cf_nodes(store_doc(page)), "source")["id"]
    connect(page, handle(page, cf, timer, "out:event"), handle(page, cf, action["id"], "in"))
    wait_revision(page, 9)
    expect(view(page, cf).locator(".react-flow__edge")).to_have_count(1)

    page.locator(".menubar .menu > button", has_text="Program").click()
    page.get_by_test_id("menu-check").click()
    expect(page.get_by_test_id("status")).to_have_text("no diagnostics")
    expect(page.get_by_test_id("diagnostic-count")).to_have_text("none")

    stored = live_server.document("FirstSteps")["document"]
    body = stored["body"]
    assert sorted(n["kind"] for n in body["dataflow"]["nodes"]) == [
        "constant",
        "instance",
        "variable",
    ]
    inst = the(body["dataflow"]["nodes"], "instance")
    assert inst["function"] == "std.Expr"
    assert inst["generic"]["outputs"][0]["formula"] == "x"
    conns = {
        (
            c["source"]["node"],
            tuple(c["source"]["path"]),
            tuple((s["node"], tuple(s["path"])) for s in c["sinks"]),
        )
        for c in body["dataflow"]["connections"]
    }
    assert conns == {(k, (), ((e, ("x",)),)), (e, ("y",), ((v, ()),))}
    assert sorted(n["kind"] for n in body["controlflow"]["nodes"]) == ["action", "source", "start"]
    assert the(body["controlflow"]["nodes"], "action")["instances"] == [e]
    assert the(body["controlflow"]["nodes"], "source")["trigger"]["kind"] == "timer"
    (flow,) = body["controlflow"]["connections"]
    assert flow["source"] == {"node": timer, "port": "event"} and flow["target"] == action["id"]
    assert stored["imports"] == [{"library": "std", "version": "1.0"}]
    assert stored["types"] == stored["functions"] == stored["device_types"] == []


def test_pick_and_place_delete_a_connection_then_undo(page: Any, live_server: Any) -> None:
    """PickAndPlace opens clean; deleting the connection into OpenF.goal shows C010 on
    OpenF; undo clears it."""
    live_server.import_copy("pick_and_place.json", "PnPDelete")
    open_program(page, live_server, "PnPDelete")
    expect(page.get_by_test_id("diagnostic-count")).to_have_text("none")
    start = revision_of(page)
    doc = store_doc(page)
    openf = next(n["id"] for n in df_nodes(doc) if n.get("name") == "OpenF")
    (conn,) = [
        c
        for c in doc["body"]["dataflow"]["connections"]
        if any(s["node"] == openf and s["path"] == ["goal"] for s in c["sinks"])
    ]
    edge = page.locator(f'[data-view="df1"] .react-flow__edge[data-id="df1/{conn["id"]}#0"]')
    edge.locator("path").first.dispatch_event("click")
    expect(edge).to_have_class(re.compile("selected"))
    page.keyboard.press("Delete")
    wait_revision(page, start + 1)
    item = page.locator(f'[data-testid="diagnostics"] li[data-code="C010"][data-element="{openf}"]')
    expect(item).to_be_visible()
    expect(node(page, "df1", openf)).to_have_class(re.compile("has-error"))
    expect(node(page, "df1", openf).get_by_test_id("node-diagnostic")).to_have_text("C010")
    # Clicking the diagnostic selects and reveals the element.
    item.click()
    expect(node(page, "df1", openf)).to_have_class(re.compile("selected"))

    page.keyboard.press("Control+z")
    wait_revision(page, start + 2)
    expect(page.get_by_test_id("diagnostic-count")).to_have_text("none")
    expect(edge).to_be_visible()
    assert live_server.document("PnPDelete")["document"]["body"] == doc["body"]


def test_connecting_two_instances_merges_their_actions_a_variable_splits_them(
    page: Any, live_server: Any
) -> None:
    with live_server.http() as h:
        r = h.post("/api/programs", json={"name": "MergeSplit"})
        assert r.status_code == 201
        r = h.post(
            "/api/programs/MergeSplit/operations",
            json={
                "base_revision": 1,
                "operations": [{"op": "add_import", "library": "std", "version": "1.0"}],
            },
        )
        assert r.status_code == 200
    open_program_empty(page, live_server, "MergeSplit")
    drop(page, "function:std.PI", "df1", 120, 120)
    wait_revision(page, 3)
    drop(page, "function:std.PI", "df1", 420, 120)
    wait_revision(page, 4)
    a, b = (n["id"] for n in df_nodes(store_doc(page)))
    expect(view(page, "cf2").locator(".react-flow__node.react-flow__node-flow")).to_have_count(
        3
    )  # start + 2

    connect(page, handle(page, "df1", a, "out:u"), handle(page, "df1", b, "in:desired"))
    wait_revision(page, 5)
    actions = [n for n in cf_nodes(store_doc(page)) if n["kind"] == "action"]
    assert len(actions) == 1 and actions[0]["instances"] == [a, b]
    expect(view(page, "cf2").locator(".react-flow__node", has_text="PI, PI2")).to_be_visible()

    conn = store_doc(page)["body"]["dataflow"]["connections"][0]["id"]
    edge = page.locator(f'[data-view="df1"] .react-flow__edge[data-id="df1/{conn}#0"]')
    edge.locator("path").first.dispatch_event("contextmenu")
    page.get_by_role("menuitem", name="Insert variable").click()
    wait_revision(page, 6)
    doc = live_server.document("MergeSplit")["document"]
    actions = [n for n in cf_nodes(doc) if n["kind"] == "action"]
    assert sorted(x["instances"] for x in actions) == [[a], [b]]
    assert [n["kind"] for n in df_nodes(doc)].count("variable") == 1
    expect(view(page, "cf2").locator(".react-flow__node", has_text="PI, PI2")).to_have_count(0)
    expect(view(page, "cf2").locator(".react-flow__node.react-flow__node-flow")).to_have_count(3)


def open_program_empty(page: Any, server: Any, name: str) -> None:
    """Open a program whose data-flow view is still empty."""
    page.set_default_timeout(weblib.TIMEOUT_MS)
    page.goto(f"{server.url}/edit/{name}")
    expect(page.get_by_test_id("revision")).to_contain_text(f"{name} · revision")


def test_implementation_tabs_palette_inspector_copy_paste_and_layout(
    page: Any, live_server: Any
) -> None:
    """The rest of the editor in one pass over a copy of PickAndPlace: open a Move's
    implementation (std, read-only) from its context menu; rename in the inspector;
    copy/paste a group with its connection; auto-layout a view (ELK in a worker); undo."""
    live_server.import_copy("pick_and_place.json", "PnPTour")
    open_program(page, live_server, "PnPTour")
    doc = store_doc(page)
    moves = [n["id"] for n in df_nodes(doc) if n.get("function") == "std.Move"]
    first = node(page, "df1", moves[0])
    first.click(button="right")
    page.get_by_role("menuitem", name="Open implementation").click()
    tab = page.locator('[role="tab"].active')
    expect(tab).to_contain_text("function std.Move")
    expect(tab).to_contain_text("read-only")
    expect(page.locator(".react-flow__node", has_text="SetPoint").first).to_be_visible()
    page.locator('[role="tab"]', has_text="PnPTour").click()
    expect(first).to_be_visible()

    start = revision_of(page)
    first.click()
    name = page.get_by_test_id("inspector-name")
    expect(name).to_have_value("OpenF")
    name.fill("OpenFingers")
    name.press("Enter")
    wait_revision(page, start + 1)
    expect(first).to_contain_text("OpenFingers")

    # Copy OpenFingers with its goal constant and paste them: one gesture.
    goal = next(
        c["source"]["node"]
        for c in store_doc(page)["body"]["dataflow"]["connections"]
        if any(s["node"] == moves[0] and s["path"] == ["goal"] for s in c["sinks"])
    )
    page.evaluate(
        "([a, b]) => window.dualflow.editor.select([a, b])", [f"df1/{moves[0]}", f"df1/{goal}"]
    )
    page.keyboard.press("Control+c")
    page.keyboard.press("Control+v")
    wait_revision(page, start + 2)
    pasted = store_doc(page)["body"]
    assert [n.get("name") for n in pasted["dataflow"]["nodes"]].count("OpenFingers2") == 1
    assert len(pasted["dataflow"]["connections"]) == len(doc["body"]["dataflow"]["connections"]) + 1
    assert len(pasted["controlflow"]["nodes"]) == len(doc["body"]["controlflow"]["nodes"]) + 1

    before = live_server.document("PnPTour")["document"]["layout"]["cf2"]
    view(page, "cf2").locator(".react-flow__pane").click(position={"x": 30, "y": 300})
    page.locator(".menubar .menu > button", has_text="View").click()
    page.get_by_test_id("menu-layout").click()
    wait_revision(page, start + 3)
    laid = live_server.document("PnPTour")["document"]
    missing = {n["id"] for n in laid["body"]["controlflow"]["nodes"]} - set(laid["layout"]["cf2"])
    assert not missing, (missing, laid["layout"]["cf2"])

    page.keyboard.press("Control+z")
    wait_revision(page, start + 4)
    assert live_server.document("PnPTour")["document"]["layout"]["cf2"] == before


@pytest.mark.pictures
def test_an_element_connection_through_the_sub_port_picker(page: Any, live_server: Any) -> None:
    """docs/language.md §7.4 by pointer gestures: MoveP1.pos (an array) dropped on
    xAxis.pos (a REAL) asks which element; pos[0] makes the expansion PickAndPlace has."""
    doc = json.loads((weblib.ROOT / "examples" / "pick_and_place.json").read_text())
    doc["name"] = "SubPorts"
    nodes = {n.get("name"): n["id"] for n in doc["body"]["dataflow"]["nodes"]}
    mp1, x = nodes["MoveP1"], nodes["xAxis"]
    wanted = next(
        c
        for c in doc["body"]["dataflow"]["connections"]
        if c["source"] == {"node": mp1, "path": ["pos", 0]}
    )
    doc["body"]["dataflow"]["connections"].remove(wanted)
    with live_server.http() as h:
        assert h.post("/api/programs", json={"document": doc}).status_code == 201
    open_program(page, live_server, "SubPorts")
    start = revision_of(page)

    connect(page, handle(page, "df1", mp1, "out:pos"), handle(page, "df1", x, "in:pos"))
    picker = page.get_by_test_id("subport-picker")
    expect(picker).to_be_visible()
    expect(picker.get_by_role("menuitem")).to_have_text(["pos[0]", "pos[1]", "cancel"])
    page.mouse.move(0, 0)
    pictures.taken("editor-subport-picker.png", page.locator(".views").screenshot())
    page.get_by_test_id("subport-pos[0]").click()
    wait_revision(page, start + 1)
    expect(picker).to_have_count(0)
    stored = live_server.document("SubPorts")["document"]["body"]["dataflow"]["connections"]
    assert any(
        c["source"] == {"node": mp1, "path": ["pos", 0]}
        and c["sinks"] == [{"node": x, "path": ["pos"]}]
        for c in stored
    ), stored
    expect(page.get_by_test_id("diagnostic-count")).to_have_text("none")
    # drawn with its path label, like the example's own element connections
    same = sum(
        1
        for c in stored
        if c["source"]["path"] == ["pos", 0] and [k["path"] for k in c["sinks"]] == [["pos"]]
    )
    labels = view(page, "df1").locator(".edge-label", has_text="pos[0] → pos")
    expect(labels).to_have_count(same)  # the new one among the example's own
