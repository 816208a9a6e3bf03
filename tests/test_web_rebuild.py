"""Issue 11's acceptance in one user's session: from File ▸ New, PickAndPlace is built in
the browser by gestures only — palette drops, pointer connections (the element
connections `pos[0]`, `pos[1]` through the sub-port picker), values typed into the
inspector, the control flow connected by dragging. No API call or JSON import builds it.
The result checks clean, equals examples/pick_and_place.json up to ids and layout, and
runs on `nominal` and `dx_plus10` to `done` with the object within 1 mm of P2, judged
from the run's trace."""

from __future__ import annotations

import json
import math
import time
from typing import Any

import pytest
import weblib
from playwright.sync_api import expect
from weblib import ROOT, connect, drop, handle, node, revision_of, store_doc, view, wait_revision

live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args

pytestmark = pytest.mark.slow  # one long end-to-end session (docs/testing.md)

EXAMPLE = json.loads((ROOT / "examples" / "pick_and_place.json").read_text(encoding="utf-8"))


def normal(doc: dict[str, Any]) -> dict[str, Any]:
    """A program up to ids and layout: elements by name (constants by type and value),
    connections by their ends, the control flow by what its nodes run."""
    df, cf = doc["body"]["dataflow"], doc["body"]["controlflow"]
    nodes = {n["id"]: n for n in df["nodes"]}

    def label(i: str) -> str:
        n = nodes[i]
        return n.get("name") or f"{n['kind']} {n.get('type')} {json.dumps(n.get('value'))}"

    flow = {n["id"]: n for n in cf["nodes"]}

    def flabel(i: str) -> str:
        n = flow[i]
        what = ",".join(label(x) for x in n.get("instances", [])) or n.get("event", "")
        return f"{n['kind']}:{what}"

    return {
        "imports": doc["imports"],
        "nodes": sorted(
            json.dumps(
                [
                    n["kind"],
                    n.get("name"),
                    n.get("function") or n.get("device_type"),
                    n.get("attributes") or {},
                    n.get("type"),
                    n.get("value"),
                    n.get("array_length"),
                ],
                sort_keys=True,
            )
            for n in df["nodes"]
        ),
        "connections": sorted(
            json.dumps(
                [
                    label(c["source"]["node"]),
                    c["source"]["path"],
                    sorted([label(k["node"]), k["path"]] for k in c["sinks"]),
                ]
            )
            for c in df["connections"]
        ),
        "flow_nodes": sorted(flabel(i) for i in flow),
        "flow": sorted(
            json.dumps([flabel(c["source"]["node"]), c["source"]["port"], flabel(c["target"])])
            for c in cf["connections"]
        ),
        "uses": [label(u) for u in cf["uses"]],
    }


class Session:
    """The user's page, with the gestures the rebuild needs."""

    def __init__(self, page: Any) -> None:
        self.page = page

    def rev(self) -> int:
        return revision_of(self.page)

    def drop_new(self, key: str, view_id: str, x: float, y: float) -> str:
        """Drop a palette item; the id of the data-flow (or control-flow) node it made."""
        before = self._ids()
        self._sent(lambda: drop(self.page, key, view_id, x, y))
        made = [i for i in self._ids() if i not in before]
        kind = "controlflow" if view_id.startswith("cf") else "dataflow"
        mine = [i for i in made if i in self._ids(kind)]
        assert len(mine) == 1, (key, made)
        # A user sees what they dropped: the node lies inside its view. (Dropped half out
        # of the view, behind the other one, a click on it met the other view's pane.)
        box = node(self.page, view_id, mine[0]).bounding_box()
        area = view(self.page, view_id).bounding_box()
        assert box is not None and area is not None
        assert area["x"] <= box["x"] and box["x"] + box["width"] <= area["x"] + area["width"], (
            key,
            box,
            area,
        )
        return mine[0]

    def _ids(self, kind: str | None = None) -> list[str]:
        body = store_doc(self.page)["body"]
        kinds = [kind] if kind else ["dataflow", "controlflow"]
        return [n["id"] for k in kinds for n in body[k]["nodes"]]

    def field(self, view_id: str, element: str, testid: str, text: str) -> None:
        """Select the element, type into an inspector field, Enter: one revision."""
        inspector = self.page.get_by_test_id("inspector")
        node(self.page, view_id, element).click()
        expect(inspector).to_have_attribute("data-element", element)
        box = inspector.get_by_test_id(testid)
        if box.input_value() == text:
            return  # already so (std.Grasp's instance is called Grasp by default)
        r = self.rev()
        box.fill(text)
        box.press("Enter")
        wait_revision(self.page, r + 1)

    def external_event(self, view_id: str, action: str, name: str, condition: str) -> None:
        """Select the action, write the new event's name and condition, Enter: one revision."""
        inspector = self.page.get_by_test_id("inspector")
        node(self.page, view_id, action).click()
        expect(inspector).to_have_attribute("data-element", action)
        inspector.get_by_test_id("external-new-name").fill(name)
        box = inspector.get_by_test_id("external-new-condition")
        box.fill(condition)
        self._sent(lambda: box.press("Enter"))

    def fit(self, view_id: str) -> None:
        weblib.fit(self.page, view_id)

    def wire(
        self, view_id: str, src: str, out: str, dst: str, into: str, pick: str | None = None
    ) -> None:
        """Drag from an output handle to an input handle; pick a sub-port when asked."""

        def gesture() -> None:
            connect(
                self.page,
                handle(self.page, view_id, src, out),
                handle(self.page, view_id, dst, into),
            )
            if pick is not None:
                self.page.get_by_test_id(f"subport-{pick}").click()

        self._sent(gesture)

    def _sent(self, gesture: Any) -> None:
        """Do a gesture and wait for the one revision it makes."""
        r = self.rev()
        gesture()
        wait_revision(self.page, r + 1)


def test_rebuild_pick_and_place_by_gestures_only(page: Any, live_server: Any) -> None:
    page.goto(live_server.url + "/")
    page.get_by_test_id("start-new").click()
    page.get_by_test_id("new-program-name").fill("PickAndPlace2")
    page.get_by_test_id("new-program-create").click()
    wait_revision(page, 2)  # created, std imported
    u = Session(page)
    body = store_doc(page)["body"]
    df, cf = body["dataflow"]["id"], body["controlflow"]["id"]

    # The devices, in the uses-list order of the example, named and wired to channels.
    example = {n.get("name"): n for n in EXAMPLE["body"]["dataflow"]["nodes"]}
    devices: dict[str, str] = {}
    for k, name in enumerate(["fingers", "xAxis", "yAxis", "touch"]):
        spec = example[name]
        devices[name] = d = u.drop_new(f"device:{spec['device_type']}", df, 400, 60 + 110 * k)
        u.field(df, d, "inspector-name", name)
        u.field(df, d, "attribute-channel", spec["attributes"]["channel"])

    # The moves and the grasp, in the order they run; their actions come with them.
    instances: dict[str, str] = {}
    for k, name in enumerate(["OpenF", "MoveP1", "Grasp", "MoveP2", "Release"]):
        spec = example[name]
        instances[name] = i = u.drop_new(f"function:{spec['function']}", df, 220, 40 + 100 * k)
        u.field(df, i, "inspector-name", name)

    # The grasp's wires (and the fingers' squeeze limit from the Grasp and the Release,
    # docs/language.md §10.3, §10.4) before the goals' constants are dropped: a
    # constant's type text lies left of the instances and could cover their inputs.
    u.fit(df)
    u.wire(df, instances["Grasp"], "out:fingers", devices["fingers"], "in:pos")
    u.wire(df, instances["Grasp"], "out:wrist", devices["xAxis"], "in:pos")
    u.wire(df, devices["touch"], "out:left", instances["Grasp"], "in:left")
    u.wire(df, devices["touch"], "out:right", instances["Grasp"], "in:right")
    u.wire(df, instances["Grasp"], "out:u_min", devices["fingers"], "in:u_min")
    u.wire(df, instances["Release"], "out:u_min", devices["fingers"], "in:u_min")

    # The goals: constants typed and valued in the inspector, wired to each move's goal.
    nodes = {n["id"]: n for n in EXAMPLE["body"]["dataflow"]["nodes"]}
    goal_of = {
        nodes[c["sinks"][0]["node"]].get("name"): nodes[c["source"]["node"]]
        for c in EXAMPLE["body"]["dataflow"]["connections"]
        if c["sinks"][0].get("path") == ["goal"]
        and nodes[c["source"]["node"]]["kind"] == "constant"
    }
    for k, move in enumerate(["OpenF", "MoveP1", "MoveP2", "Release"]):
        spec = goal_of[move]
        c = u.drop_new("constant:Constant", df, 60, 40 + 90 * k)
        u.field(df, c, "inspector-type", spec["type"])
        u.field(df, c, "inspector-value", json.dumps(spec["value"]))
        u.fit(df)
        u.wire(df, c, "out:", instances[move], "in:goal")

    # The moves' positions (open arrays, their length from the goal): element connections
    # (expansion) through the sub-port picker; OpenF's pos has one element, which is taken
    # without asking.
    u.wire(df, instances["OpenF"], "out:pos", devices["fingers"], "in:pos")
    u.wire(df, instances["MoveP1"], "out:pos", devices["xAxis"], "in:pos", pick="pos[0]")
    u.wire(df, instances["MoveP1"], "out:pos", devices["yAxis"], "in:pos", pick="pos[1]")
    u.wire(df, instances["MoveP2"], "out:pos", devices["xAxis"], "in:pos", pick="pos[0]")
    u.wire(df, instances["MoveP2"], "out:pos", devices["yAxis"], "in:pos", pick="pos[1]")
    u.wire(df, instances["Release"], "out:fingers", devices["fingers"], "in:pos")

    # The control flow: two terminals, then the sequence and the grasp's miss.
    flow = store_doc(page)["body"]["controlflow"]["nodes"]
    start = next(n["id"] for n in flow if n["kind"] == "start")
    action = {
        name: next(n["id"] for n in flow if n["kind"] == "action" and i in n["instances"])
        for name, i in instances.items()
    }
    u.fit(cf)
    done = u.drop_new("flow:Terminal done", cf, 60, 520)
    error = u.drop_new("flow:Terminal error", cf, 320, 300)
    u.fit(cf)
    u.wire(cf, start, "out:out", action["OpenF"], "in")
    u.wire(cf, action["OpenF"], "out:done", action["MoveP1"], "in")
    u.wire(cf, action["MoveP1"], "out:done", action["Grasp"], "in")
    u.wire(cf, action["Grasp"], "out:grasped", action["MoveP2"], "in")
    u.wire(cf, action["MoveP2"], "out:done", action["Release"], "in")
    u.wire(cf, action["Release"], "out:done", done, "in")
    u.wire(cf, action["Grasp"], "out:missed", error, "in")
    # The carry watches the grip: an external event of MoveP2, written in the inspector.
    u.external_event(cf, action["MoveP2"], "lost", "NOT (touch.left AND touch.right)")
    u.fit(cf)
    u.wire(cf, action["MoveP2"], "out:lost", error, "in")

    expect(page.get_by_test_id("diagnostic-count")).to_have_text("none")
    built = live_server.document("PickAndPlace2")["document"]
    assert normal(built) == normal(EXAMPLE)

    # It runs: on the nominal scenario and with the object displaced by 10 mm.
    p2 = goal_of["MoveP2"]["value"]
    with live_server.http() as h:
        for scenario in ("nominal", "dx_plus10"):
            r = h.post("/api/runs", json={"program": "PickAndPlace2", "scenario": scenario})
            assert r.status_code == 202, r.text
            run_id = r.json()["id"]
            deadline = time.monotonic() + 300
            while True:
                info = h.get(f"/api/runs/{run_id}").json()
                if info["state"] in ("done", "error", "failed", "cancelled"):
                    break
                assert time.monotonic() < deadline, info
                time.sleep(0.1)
            assert info["state"] == "done" and info["outcome"]["event"] == "done", info
            trace = h.get(
                f"/api/runs/{run_id}/trace",
                params={"format": "json", "channels": "object.x,object.y"},
            ).json()["channels"]
            d = math.hypot(trace["object.x"][-1] - p2[0], trace["object.y"][-1] - p2[1])
            assert d <= 1e-3, (scenario, d)
