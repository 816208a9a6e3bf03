"""The editor with others (issue 5 acceptance): two pages on one program meet the 409 and
resolve it without losing either change; revisions are listed, shown and restored; the
SVG and PDF drawings download; the README screenshot is taken here so it stays true."""

from __future__ import annotations

import random
import re
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pictures
import pytest
import weblib
from playwright.sync_api import expect
from weblib import drop, node, open_program, revision_of, store_doc, wait_revision

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def kinds(doc: dict[str, Any]) -> list[str]:
    return [n["kind"] for n in doc["body"]["dataflow"]["nodes"]]


def test_two_pages_edit_one_program_and_both_changes_are_kept(
    context: Any, live_server: Any
) -> None:
    live_server.import_copy("pick_and_place.json", "Shared")
    first, second = context.new_page(), context.new_page()
    open_program(first, live_server, "Shared")
    open_program(second, live_server, "Shared")
    base = revision_of(second)
    before = kinds(live_server.document("Shared")["document"])

    # The second page's write is on its way (held in the network) when the first page's
    # lands: it is based on the old revision, so it is stale.
    held: list[Any] = []
    second.route(
        "**/api/programs/Shared/operations",
        lambda route: route.continue_() if held else held.append(route),
    )
    drop(second, "constant:Constant", "df1", 160, 560)
    deadline = time.monotonic() + 60
    while not held and time.monotonic() < deadline:
        second.wait_for_timeout(50)
    assert held, "the second page sent nothing"
    drop(first, "variable:Variable", "df1", 80, 560)
    wait_revision(first, base + 1)
    held[0].continue_()
    # 409; the two gestures set no common field: the second is rebased at once.
    wait_revision(second, base + 2)
    expect(second.get_by_test_id("status")).to_contain_text(f"rebased on revision {base + 1}")
    expect(second.get_by_test_id("conflict")).to_have_count(0)

    stored = live_server.document("Shared")
    assert stored["revision"] == base + 2
    after = kinds(stored["document"])
    assert sorted(after) == sorted([*before, "variable", "constant"])
    # The re-applied gesture kept its box, with the id the server handed out this time.
    konst = next(
        n["id"]
        for n in stored["document"]["body"]["dataflow"]["nodes"][::-1]
        if n["kind"] == "constant"
    )
    assert konst in stored["document"]["layout"]["df1"]
    assert store_doc(second) == stored["document"]
    # The second page's undo takes back its own change only.
    second.keyboard.press("Control+z")
    wait_revision(second, base + 3)
    assert sorted(kinds(live_server.document("Shared")["document"])) == sorted(
        [*before, "variable"]
    )


def test_an_edit_in_one_page_appears_in_the_other_without_reload(
    context: Any, live_server: Any
) -> None:
    live_server.import_copy("pick_and_place.json", "LiveShared")
    first, second = context.new_page(), context.new_page()
    open_program(first, live_server, "LiveShared")
    open_program(second, live_server, "LiveShared")
    base = revision_of(first)
    grasp = next(
        n["id"] for n in store_doc(first)["body"]["dataflow"]["nodes"] if n.get("name") == "Grasp"
    )
    node(first, "df1", grasp).click()
    name = first.get_by_test_id("inspector-name")
    name.fill("GraspLive")
    # when the first page's write was answered, and when the second page showed it
    second.evaluate(
        """() => { window.__seenAt = undefined;
            new MutationObserver(() => {
              if (window.__seenAt === undefined && document.body.innerText.includes("GraspLive"))
                window.__seenAt = Date.now();
            }).observe(document.body, {subtree: true, childList: true, characterData: true}); }"""
    )
    with first.expect_response(lambda r: r.url.endswith("/operations")) as answered:
        name.press("Enter")
    t_write = first.evaluate("() => Date.now()")
    assert answered.value.status == 200
    wait_revision(first, base + 1)
    expect(second.get_by_test_id("revision")).to_have_text(
        re.compile(rf"· revision {base + 1}$")
    )
    expect(node(second, "df1", grasp)).to_contain_text("GraspLive")
    expect(second.get_by_test_id("status")).to_contain_text(f"revision {base + 1} by editor-")
    second.wait_for_function("() => window.__seenAt !== undefined")
    delay = (second.evaluate("() => window.__seenAt") - t_write) / 1000
    print(f"the second page showed the change {delay:.2f} s after the first's write")
    assert delay <= 1.0 * 5, delay  # 1 s on an idle machine; a margin for a loaded one
    assert store_doc(second) == live_server.document("LiveShared")["document"]


def _rename_held(second: Any, name: str, element: str, text: str) -> Any:
    """Rename in the second page with its write held in the network; the held route."""
    held: list[Any] = []

    def hold_first(route: Any) -> None:  # later writes (the answer's re-apply) go through
        if held:
            route.continue_()
        else:
            held.append(route)

    second.route(f"**/api/programs/{name}/operations", hold_first)
    node(second, "df1", element).click()
    field = second.get_by_test_id("inspector-name")
    field.fill(text)
    field.press("Enter")
    deadline = time.monotonic() + 60
    while not held and time.monotonic() < deadline:
        second.wait_for_timeout(50)
    assert held, "the second page sent nothing"
    return held[0]


@pytest.mark.pictures
@pytest.mark.parametrize("keep", ["mine", "theirs"])
def test_both_pages_set_the_same_field_and_the_user_chooses(
    context: Any, live_server: Any, keep: str
) -> None:
    name = f"SameField{keep.title()}"
    live_server.import_copy("pick_and_place.json", name)
    first, second = context.new_page(), context.new_page()
    open_program(first, live_server, name)
    open_program(second, live_server, name)
    base = revision_of(first)
    grasp = next(
        n["id"] for n in store_doc(first)["body"]["dataflow"]["nodes"] if n.get("name") == "Grasp"
    )
    held = _rename_held(second, name, grasp, "Mine")
    node(first, "df1", grasp).click()
    field = first.get_by_test_id("inspector-name")
    field.fill("Theirs")
    field.press("Enter")
    wait_revision(first, base + 1)
    held.continue_()

    question = second.get_by_test_id("conflict")
    expect(question).to_have_attribute("data-clash", "true")
    expect(second.get_by_test_id("clash-theirs")).to_have_text("Theirs")
    expect(second.get_by_test_id("clash-mine")).to_have_text("Mine")
    if keep == "mine":  # for docs/editor.md: the question
        second.mouse.move(0, 0)
        pictures.taken("editor-same-field-question.png", second.screenshot())
    second.get_by_test_id(f"conflict-keep-{keep}").click()
    expect(question).to_have_count(0)
    want = "Mine" if keep == "mine" else "Theirs"
    if keep == "mine":
        wait_revision(second, base + 2)
    stored = live_server.document(name)["document"]
    assert any(n.get("name") == want for n in stored["body"]["dataflow"]["nodes"]), want
    expect(node(second, "df1", grasp)).to_contain_text(want)
    expect(node(first, "df1", grasp)).to_contain_text(want)  # pushed to the first page too


def test_revisions_are_listed_shown_and_restored(page: Any, live_server: Any) -> None:
    live_server.import_copy("pick_and_place.json", "History")
    open_program(page, live_server, "History")
    drop(page, "variable:Variable", "df1", 80, 560)
    wait_revision(page, 2)
    page.locator(".menubar .menu > button", has_text="File").click()
    page.get_by_test_id("menu-revisions").click()
    rows = page.get_by_test_id("revision-list").locator("tr")
    expect(rows).to_have_count(2)
    rows.filter(has=page.locator("td", has_text=re.compile(r"^1$"))).get_by_role(
        "button", name="View"
    ).click()
    expect(page.get_by_test_id("viewing-revision")).to_contain_text("Revision 1, read-only")
    assert "variable" not in kinds(store_doc(page))
    page.get_by_role("button", name="Restore this revision").click()
    wait_revision(page, 3)
    expect(page.get_by_test_id("viewing-revision")).to_be_hidden()
    stored = live_server.document("History")
    assert stored["info"]["change"] == "restore" and stored["info"]["restored_from"] == 1
    assert "variable" not in kinds(stored["document"])


def test_export_svg_and_pdf_download_and_parse(page: Any, live_server: Any, tmp_path: Path) -> None:
    open_program(page, live_server, "PickAndPlace")
    for fmt in ("svg", "pdf"):
        page.locator(".menubar .menu > button", has_text="File").click()
        with page.expect_download() as info:
            page.get_by_test_id(f"menu-export-{fmt}").click()
        download = info.value
        assert download.url.endswith(f"drawing.{fmt}?part=program")
        path = tmp_path / f"drawing.{fmt}"
        download.save_as(path)
        data = path.read_bytes()
        if fmt == "svg":
            root = ET.fromstring(data)
            assert root.tag.endswith("svg")
            text = " ".join(t for t in root.itertext())
            assert "MoveP1" in text and "Grasp" in text
        else:
            assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
            assert b"/Type /Page" in data or b"/Type/Page" in data


@pytest.mark.pictures
def test_readme_screenshot_of_pick_and_place(page: Any, live_server: Any) -> None:
    """Taken by the suite (README: `docs/editor-pickandplace.png`), so it stays true."""
    open_program(page, live_server, "PickAndPlace")
    expect(page.get_by_test_id("diagnostic-count")).to_have_text("none")
    grasp = next(
        n["id"] for n in store_doc(page)["body"]["dataflow"]["nodes"] if n.get("name") == "Grasp"
    )
    node(page, "df1", grasp).click()
    expect(page.get_by_test_id("inspector-name")).to_have_value("Grasp")
    expect(page.locator(".react-flow__edge").first).to_be_visible()
    png = page.screenshot()
    assert len(png) > 20_000
    pictures.taken("editor-pickandplace.png", png)


def test_no_change_is_lost_in_100_interleaved_edits_from_two_pages(
    context: Any, live_server: Any
) -> None:
    """Two pages edit at once, each its own fields (one renames the instances, the other
    moves the blocks), 100 edits in a random interleaving without waiting for each other:
    writes meet 409, are rebased, and in the end the server holds every page's last value
    of every field it set, and both pages show what the server holds."""
    live_server.import_copy("pick_and_place.json", "Interleaved")
    a, b = context.new_page(), context.new_page()
    open_program(a, live_server, "Interleaved")
    open_program(b, live_server, "Interleaved")
    nodes = store_doc(a)["body"]["dataflow"]["nodes"]
    instances = [n["id"] for n in nodes if n["kind"] == "instance"]
    blocks = [n["id"] for n in nodes if n["kind"] in ("device", "constant")]
    rng = random.Random(11)
    names: dict[str, str] = {}
    boxes: dict[str, tuple[int, int]] = {}
    for k in range(100):
        if rng.random() < 0.5:
            inst = rng.choice(instances)
            names[inst] = f"N{k}"
            a.evaluate(
                "([i, n]) => { void window.dualflow.editor.rename('df1', i, n); }", [inst, f"N{k}"]
            )
        else:
            el = rng.choice(blocks)
            boxes[el] = (rng.randrange(0, 2000), rng.randrange(0, 2000))
            b.evaluate(
                "([e, x, y]) => { void window.dualflow.editor.move('df1', "
                "[{element: e, x: x, y: y}]); }",
                [el, *boxes[el]],
            )
        if rng.random() < 0.3:  # let some answers come back in between
            (a if k % 2 else b).wait_for_timeout(rng.choice([0, 5, 20]))
    for page in (a, b, a, b):  # a rebase may follow the other page's last answer
        page.evaluate("() => window.dualflow.editor.idle()")
    for page in (a, b):
        banner = page.get_by_test_id("conflict")
        assert banner.count() == 0, banner.inner_text()
    stored = live_server.document("Interleaved")
    doc = stored["document"]
    got = {n["id"]: n.get("name") for n in doc["body"]["dataflow"]["nodes"]}
    assert {i: got[i] for i in names} == names
    layout = doc["layout"]["df1"]
    assert {e: (layout[e]["x"], layout[e]["y"]) for e in boxes} == boxes
    for page in (a, b):
        expect(page.get_by_test_id("revision")).to_have_text(
            re.compile(rf"· revision {stored['revision']}$")
        )
        assert store_doc(page) == doc
