"""Printable drawings (server/drawing, docs/drawing.md): SVG and PDF of both views of a
part, from the stored layout, through the real app on its own SQLite file."""

from __future__ import annotations

import copy
import io
import json
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pypdf
import pytest
from serverlib import client, error_of

ROOT = Path(__file__).resolve().parent.parent
SVG = "{http://www.w3.org/2000/svg}"
PICK = json.loads((ROOT / "examples" / "pick_and_place.json").read_text(encoding="utf-8"))
STD = json.loads((ROOT / "blocks" / "stdlib" / "std.json").read_text(encoding="utf-8"))
EVIL = '<script>alert("x")</script>&amp;"\'<'

Box = tuple[float, float, float, float]


@pytest.fixture
def api(tmp_path: Path) -> Iterator[Any]:
    with client(tmp_path) as c:
        r = c.post("/api/programs", json={"document": PICK})
        assert r.status_code == 201, r.text
        yield c


def _svg(response: Any) -> ET.Element:
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("image/svg+xml")
    return ET.fromstring(response.content)


def _groups(root: ET.Element) -> dict[str, ET.Element]:
    found: dict[str, ET.Element] = {}
    for g in root.iter(f"{SVG}g"):
        element = g.get("data-element")
        if element is not None:
            assert element not in found, f"two groups for {element}"
            found[element] = g
    return found


def _texts(root: ET.Element) -> list[str]:
    return [t.text or "" for t in root.iter(f"{SVG}text")]


def _outline(g: ET.Element) -> Box:
    """The box of a node's outline: its first rect, polygon or circle."""
    for child in g:
        tag = child.tag.removeprefix(SVG)
        if tag == "rect":
            x, y = float(child.get("x", 0)), float(child.get("y", 0))
            return (x, y, x + float(child.get("width", 0)), y + float(child.get("height", 0)))
        if tag == "circle":
            cx, cy, r = (float(child.get(k, 0)) for k in ("cx", "cy", "r"))
            return (cx - r, cy - r, cx + r, cy + r)
        if tag == "polygon":
            pts = [tuple(map(float, p.split(","))) for p in child.get("points", "").split()]
            xs, ys = [p[0] for p in pts], [p[1] for p in pts]
            return (min(xs), min(ys), max(xs), max(ys))
    raise AssertionError(f"no outline in {g.get('data-element')}")


def _overlap(a: Box, b: Box) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _inside(inner: Box, outer: Box) -> bool:
    return (
        outer[0] <= inner[0]
        and outer[1] <= inner[1]
        and inner[2] <= outer[2]
        and inner[3] <= outer[3]
    )


def _no_overlaps(groups: dict[str, ET.Element], view_kind: str) -> None:
    nodes = {
        e: _outline(g)
        for e, g in groups.items()
        if g.get("class") == f"{view_kind}-node" and g.get("data-kind") != "parallel"
    }
    ids = sorted(nodes)
    clashes = [
        (a, b) for i, a in enumerate(ids) for b in ids[i + 1 :] if _overlap(nodes[a], nodes[b])
    ]
    assert clashes == []


def _pdf(response: Any) -> pypdf.PdfReader:
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "application/pdf"
    return pypdf.PdfReader(io.BytesIO(response.content))


def _instances(doc: dict[str, Any]) -> list[str]:
    return [
        n["name"] for n in doc["body"]["dataflow"]["nodes"] if n["kind"] in ("instance", "device")
    ]


# --------------------------------------------------------------------------------------
# SVG


def test_the_svg_of_pick_and_place_has_a_group_per_element(api: Any) -> None:
    r = api.get("/api/programs/PickAndPlace/drawing.svg")
    root = _svg(r)
    assert r.headers["content-disposition"] == 'attachment; filename="PickAndPlace-program-r1.svg"'
    assert root.get("version") == "1.1"
    assert re.fullmatch(r"0 0 [\d.]+ [\d.]+", root.get("viewBox", ""))
    assert not list(root.iter(f"{SVG}foreignObject"))
    assert not list(root.iter(f"{SVG}script"))
    groups = _groups(root)
    body = PICK["body"]
    for view in ("dataflow", "controlflow"):
        for key in ("nodes", "connections"):
            for element in body[view][key]:
                assert element["id"] in groups, (view, key, element["id"])
    assert groups["i8"].get("data-kind") == "instance"
    assert groups["a9"].get("data-kind") == "action"
    assert groups["f41"].get("data-port") == "grasped"
    texts = _texts(root)
    for name in _instances(PICK):
        assert name in texts, name
    assert "PickAndPlace · revision 1" in texts
    # The uses-list table lists the devices in order.
    uses = next(g for g in root.iter(f"{SVG}g") if g.get("class") == "uses")
    cells = [t.text for t in uses.iter(f"{SVG}text")]
    assert [c for c in cells if c in ("fingers", "xAxis", "yAxis", "touch")] == [
        "fingers",
        "xAxis",
        "yAxis",
        "touch",
    ]
    # The content fits the viewBox.
    _, _, w, h = map(float, root.get("viewBox", "").split())
    for g in groups.values():
        x0, y0, x1, y1 = _outline(g) if "node" in (g.get("class") or "") else (0, 0, 0, 0)
        assert 0 <= x0 <= x1 <= w and 0 <= y0 <= y1 <= h


def test_connections_are_drawn_as_the_language_says(api: Any) -> None:
    root = _svg(api.get("/api/programs/PickAndPlace/drawing.svg"))
    groups = _groups(root)
    markers = {m.get("id"): m.get("class") for m in root.iter(f"{SVG}marker")}

    def heads(element: str) -> set[str]:
        lines = list(groups[element].iter(f"{SVG}polyline"))
        assert lines
        ids = {re.fullmatch(r"url\(#(.+)\)", ln.get("marker-end", "")).group(1) for ln in lines}  # type: ignore[union-attr]
        return {str(markers[i]) for i in ids}

    def width(element: str) -> float:
        return float(next(groups[element].iter(f"{SVG}polyline")).get("stroke-width", 0))

    # Move.pos is a continuous output: double arrow heads; a goal is a discrete input.
    assert heads("c12") == {"arrow-double"}
    assert "continuous" in (groups["c12"].get("data-flow") or "")
    assert heads("c11") == {"arrow-arrow"}
    # Grasp's touch inputs are continuous too.
    assert heads("c23") == heads("c24") == {"arrow-double"}
    # The goals are arrays: structured connections are thick lines.
    assert "structured" in (groups["c11"].get("data-flow") or "")
    assert width("c11") > 2 * width("c12")
    # Control flow: open arrows, not data arrow heads.
    assert heads("f41") == {"arrow-open"}
    assert groups["f41"].get("data-event") == "termination"
    assert "grasped" in [t.text for t in groups["f41"].iter(f"{SVG}text")]


def test_user_text_is_escaped(api: Any, tmp_path: Path) -> None:
    doc = copy.deepcopy(PICK)
    doc["name"] = "Evil"
    doc["doc"] = EVIL
    nodes = doc["body"]["dataflow"]["nodes"]
    next(n for n in nodes if n["id"] == "i8")["name"] = EVIL
    next(n for n in nodes if n["id"] == "d7")["name"] = "bell\u0007" + EVIL
    assert api.post("/api/programs", json={"document": doc}).status_code == 201
    r = api.get("/api/programs/Evil/drawing.svg")
    root = _svg(r)  # still well-formed XML
    assert "<script" not in r.text
    assert not list(root.iter(f"{SVG}script"))
    texts = _texts(root)
    assert EVIL in texts
    assert "bell\ufffd" + EVIL in texts  # a character XML cannot carry is replaced
    assert _groups(root)["i8"].find(f"{SVG}title") is not None
    reader = _pdf(api.get("/api/programs/Evil/drawing.pdf"))
    assert EVIL in reader.pages[0].extract_text()


# --------------------------------------------------------------------------------------
# PDF


def test_the_pdf_has_a_page_per_part_with_the_instance_names(api: Any) -> None:
    r = api.get("/api/programs/PickAndPlace/drawing.pdf")
    assert r.headers["content-disposition"] == 'attachment; filename="PickAndPlace-program-r1.pdf"'
    reader = _pdf(r)
    assert len(reader.pages) == 1
    box = reader.pages[0].mediabox
    assert (round(float(box.width)), round(float(box.height))) == (842, 595)  # A4 landscape
    text = reader.pages[0].extract_text()
    for name in _instances(PICK):
        assert name in text, name
    assert "PickAndPlace · revision 1" in text
    assert reader.metadata is not None and reader.metadata.title == "PickAndPlace · revision 1"

    r = api.get(
        "/api/libraries/std/drawing.pdf",
        params=[("part", "function:fn.Move"), ("part", "device_type:dt.Servo")],
    )
    assert r.headers["content-disposition"] == 'attachment; filename="std-r0.pdf"'
    reader = _pdf(r)
    assert len(reader.pages) == 2
    move, servo = (p.extract_text() for p in reader.pages)
    assert "Plan" in move and "SetPoint" in move and "function Move" in move
    assert "PI" in servo and "Hold" in servo and "device type Servo" in servo
    assert [o.title for o in reader.outline] == [  # type: ignore[union-attr]
        "std · function Move · revision 0",
        "std · device type Servo · revision 0",
    ]
    every = _pdf(api.get("/api/libraries/std/drawing.pdf"))
    assert len(every.pages) == 5  # Move, DMove, Grasp, Release, Servo


def test_drawings_are_deterministic(api: Any) -> None:
    for url in ("/api/programs/PickAndPlace/drawing.svg", "/api/programs/PickAndPlace/drawing.pdf"):
        assert api.get(url).content == api.get(url).content


def test_an_old_revision_is_drawn_from_its_own_layout(api: Any) -> None:
    ops = [{"op": "set_box", "view": "cf2", "element": "t37", "box": {"x": 700, "y": 310}}]
    r = api.post(
        "/api/programs/PickAndPlace/operations", json={"base_revision": 1, "operations": ops}
    )
    assert r.status_code == 200, r.text
    old = api.get("/api/programs/PickAndPlace/drawing.svg", params={"revision": 1})
    new = api.get("/api/programs/PickAndPlace/drawing.svg")
    assert new.headers["content-disposition"].endswith('-r2.svg"')
    assert old.headers["content-disposition"].endswith('-r1.svg"')
    a, b = (_groups(_svg(x)) for x in (old, new))
    width = {
        k: _outline(g)[2] - _outline(g)[0] for k, g in a.items() if "node" in (g.get("class") or "")
    }
    assert width["a20"] == _outline(b["a20"])[2] - _outline(b["a20"])[0]
    # Moved 280 to the right: its distance to the Grasp action grew by that much.
    gap_old = _outline(a["t37"])[0] - _outline(a["a20"])[0]
    gap_new = _outline(b["t37"])[0] - _outline(b["a20"])[0]
    assert round(gap_new - gap_old) == 280


# --------------------------------------------------------------------------------------
# The fallback layout


@pytest.mark.parametrize(
    "part", ["function:fn.Move", "function:fn.DMove", "function:fn.Grasp", "device_type:dt.Servo"]
)
def test_std_composites_without_layout_still_draw(api: Any, part: str) -> None:
    r = api.get("/api/libraries/std/drawing.svg", params={"part": part})
    slug = part.replace(":", "-")
    assert r.headers["content-disposition"] == f'attachment; filename="std-{slug}-r0.svg"'
    root = _svg(r)
    groups = _groups(root)
    decl = next(
        d for d in [*STD["functions"], *STD["device_types"]] if part.endswith(":" + d["id"])
    )
    impl = decl["implementation"]
    for view in ("dataflow", "controlflow"):
        for key in ("nodes", "connections"):
            for element in impl[view][key]:
                assert element["id"] in groups, element["id"]
    _no_overlaps(groups, "df")
    _no_overlaps(groups, "cf")
    # Every node of a parallel path lies inside its block's frame.
    owner = {
        p["id"]: n["id"]
        for n in impl["controlflow"]["nodes"]
        if n["kind"] == "parallel"
        for p in n["paths"]
    }
    for n in impl["controlflow"]["nodes"]:
        if n.get("scope"):
            assert _inside(_outline(groups[n["id"]]), _outline(groups[owner[n["scope"]]])), n["id"]
    texts = _texts(root)
    for n in impl["dataflow"]["nodes"]:
        if n["kind"] in ("instance", "device"):
            assert n["name"] in texts


def test_elements_without_a_box_are_placed_apart_from_the_stored_ones(api: Any) -> None:
    doc = copy.deepcopy(PICK)
    doc["name"] = "Partial"
    doc["body"]["dataflow"]["nodes"].append(
        {"id": "v90", "kind": "variable", "name": "spare", "type": "REAL"}
    )
    del doc["layout"]["cf2"]["a20"]  # the Grasp action lost its box
    del doc["layout"]["df1"]["i19"]
    assert api.post("/api/programs", json={"document": doc}).status_code == 201
    root = _svg(api.get("/api/programs/Partial/drawing.svg"))
    groups = _groups(root)
    _no_overlaps(groups, "df")
    _no_overlaps(groups, "cf")
    assert "spare" in _texts(root)
    stored_bottom = max(_outline(groups[i])[3] for i in doc["layout"]["df1"])
    assert _outline(groups["v90"])[1] > stored_bottom
    assert _outline(groups["i19"])[1] > stored_bottom

    # A parallel block with a box for one node inside it: the frame grows round it.
    lib = copy.deepcopy(STD)
    lib["layout"] = {"Grasp.cf": {"Grasp.a21": {"x": 400.0, "y": 300.0}}}
    assert api.post("/api/libraries", json={"document": lib}).status_code == 201
    root = _svg(api.get("/api/libraries/std/drawing.svg", params={"part": "function:fn.Grasp"}))
    groups = _groups(root)
    _no_overlaps(groups, "cf")
    frame = _outline(groups["Grasp.par19"])
    for inner in ("Grasp.a21", "Grasp.s20", "Grasp.e22", "Grasp.w27", "Grasp.t24"):
        assert _inside(_outline(groups[inner]), frame), inner


# --------------------------------------------------------------------------------------
# Refusals and the API description


def test_unknown_parts_and_documents_are_structured_404(api: Any) -> None:
    for url, rule in (
        ("/api/programs/PickAndPlace/drawing.svg?part=function:nope", "part"),
        ("/api/programs/PickAndPlace/drawing.pdf?part=program&part=device_type:x", "part"),
        ("/api/libraries/std/drawing.svg?part=program", "part"),
        ("/api/programs/Nope/drawing.svg", "program"),
        ("/api/programs/PickAndPlace/drawing.pdf?revision=9", "program"),
        ("/api/libraries/Nope/drawing.pdf", "library"),
    ):
        r = api.get(url)
        err = error_of(r)
        assert (r.status_code, err["code"], err["rule"]) == (404, "not_found", rule), url
    err = error_of(api.get("/api/programs/PickAndPlace/drawing.svg?part=function:nope"))
    assert err["element"] == "function:nope"
    assert err["details"] == [{"location": "query/part", "message": "known parts: program"}]
    # A library without composites has nothing to draw.
    assert api.post("/api/libraries", json={"name": "empty"}).status_code == 201
    r = api.get("/api/libraries/empty/drawing.svg")
    assert (r.status_code, error_of(r)["rule"]) == (404, "part")
    r = api.get("/api/programs/PickAndPlace/drawing.svg?part=not a part")
    assert (r.status_code, error_of(r)["code"]) == (422, "invalid_request")


def test_the_routes_have_stable_operation_ids(api: Any) -> None:
    paths = api.get("/openapi.json").json()["paths"]
    ids = {
        paths[f"/api/{plural}/{{name}}/drawing.{ext}"]["get"]["operationId"]
        for plural in ("programs", "libraries")
        for ext in ("svg", "pdf")
    }
    assert ids == {
        "getProgramDrawingSvg",
        "getProgramDrawingPdf",
        "getLibraryDrawingSvg",
        "getLibraryDrawingPdf",
    }


def _blocks(doc: dict[str, Any]) -> int:
    body = doc["body"]
    return len(body["dataflow"]["nodes"]) + len(body["controlflow"]["nodes"])


def test_a_drawing_over_the_block_bound_is_refused_naming_the_bound(tmp_path: Path) -> None:
    n = _blocks(PICK)
    with client(tmp_path, max_drawing_blocks=n - 1) as c:
        assert c.post("/api/programs", json={"document": PICK}).status_code == 201
        for ext in ("svg", "pdf"):
            r = c.get(f"/api/programs/PickAndPlace/drawing.{ext}")
            err = error_of(r)
            assert (r.status_code, err["code"], err["rule"]) == (
                413,
                "drawing_too_large",
                "max_drawing_blocks",
            ), ext
            assert f"{n} blocks" in err["message"]
            assert f"max_drawing_blocks = {n - 1}" in err["message"]
            assert err["element"] == "PickAndPlace"
    with client(tmp_path / "at", max_drawing_blocks=n) as c:  # at the bound: drawn
        assert c.post("/api/programs", json={"document": PICK}).status_code == 201
        r = c.get("/api/programs/PickAndPlace/drawing.svg")
        assert r.status_code == 200 and _svg(r).tag == f"{SVG}svg"
