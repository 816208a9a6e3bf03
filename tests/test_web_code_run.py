"""The editor's code view and run panel end to end: Playwright drives Debian's
Chromium against a live server (tests/weblib.py). What the page shows is compared with
what the same server's API answers, never with numbers written here."""

from __future__ import annotations

import io
import json
import zipfile
from typing import Any

import weblib
from playwright.sync_api import expect
from weblib import open_program

# Fixtures of the browser tests (weblib): the live server and Chromium's launch arguments.
live_server = weblib.live_server
browser_type_launch_args = weblib.browser_type_launch_args
browser_context_args = weblib.browser_context_args


def open_menu(page: Any, menu: str, testid: str) -> None:
    page.get_by_role("menuitem", name=menu, exact=True).click()
    page.get_by_test_id(testid).click()


def target_of(doc: dict[str, Any], instance: str, port: str) -> list[float]:
    """The value of the constant wired to `instance.port` (P1 and P2 of PickAndPlace are
    the constants on MoveP1.goal and MoveP2.goal)."""
    df = doc["body"]["dataflow"]
    by_name = {n.get("name"): n for n in df["nodes"]}
    by_id = {n["id"]: n for n in df["nodes"]}
    sink = by_name[instance]["id"]
    for c in df["connections"]:
        if any(s["node"] == sink and s.get("path") == [port] for s in c["sinks"]):
            source = by_id[c["source"]["node"]]
            assert source["kind"] == "constant", source
            return [float(v) for v in source["value"]]
    raise AssertionError(f"nothing is wired to {instance}.{port}")


def test_generate_c_for_multi_shows_code_and_task_table(page: Any, live_server: Any) -> None:
    """Program ▸ Generate, c + multi: the main file's C source and the server's task table."""
    live_server.import_copy("pick_and_place.json", "GenMulti")
    open_program(page, live_server, "GenMulti")
    open_menu(page, "Program", "menu-generate")
    expect(page.get_by_test_id("code-view")).to_be_visible()
    page.get_by_test_id("code-language").select_option("c")
    page.get_by_test_id("code-mapping").select_option("multi")
    page.get_by_test_id("code-generate").click()

    with live_server.http() as h:
        r = h.post("/api/programs/GenMulti/generate", json={"language": "c", "mapping": "multi"})
        assert r.status_code == 200, r.text
        api = r.json()
    code = page.get_by_test_id("code-text")
    expect(code).to_have_attribute("data-path", api["main"])
    expect(code).to_contain_text("#include")
    # The text shown is the main file of the generated directory, as the zip holds it.
    with live_server.http() as h:
        z = h.get(
            "/api/programs/GenMulti/generate.zip", params={"language": "c", "mapping": "multi"}
        )
        assert z.status_code == 200
    with zipfile.ZipFile(io.BytesIO(z.content)) as zf:
        (main,) = [n for n in zf.namelist() if n.split("/", 1)[1] == api["main"]]
        assert code.inner_text().strip() == zf.read(main).decode("utf-8").strip()
    files = page.get_by_test_id("code-file")
    expect(files).to_have_count(len(api["files"]))
    assert [files.nth(i).get_attribute("data-path") for i in range(files.count())] == [
        f["path"] for f in api["files"]
    ]
    rows = page.get_by_test_id("task-row")
    expect(rows).to_have_count(len(api["tasks"]))
    shown = [
        (rows.nth(i).get_attribute("data-task"), rows.nth(i).get_attribute("data-processor"))
        for i in range(rows.count())
    ]
    assert shown == [(t["task"], str(t["processor"])) for t in api["tasks"]]
    assert len({t["processor"] for t in api["tasks"]}) > 1  # multi: more than one processor
    procs = page.get_by_test_id("processor-row")
    expect(procs).to_have_count(len(api["processors"]))
    for i, p in enumerate(api["processors"]):
        expect(procs.nth(i)).to_have_attribute("data-schedulable", str(p["schedulable"]).lower())
    href = page.get_by_test_id("code-zip").get_attribute("href")
    assert href and "generate.zip" in href and "language=c" in href and "mapping=multi" in href
    for fmi in (2, 3):  # the C back end's FMU of the same revision and mapping (docs/fmu.md)
        fmu = page.get_by_test_id(f"code-fmu{fmi}").get_attribute("href")
        assert fmu and "generate.fmu" in fmu and "mapping=multi" in fmu and f"fmi={fmi}" in fmu


def test_a_program_that_fails_checking_is_refused_with_its_code_and_element(
    page: Any, live_server: Any
) -> None:
    """MoveP2.goal unconnected: Generate and Start show the server's 422, code and element."""
    doc = json.loads((weblib.ROOT / "examples" / "pick_and_place.json").read_text("utf-8"))
    doc["name"] = "Broken"
    df = doc["body"]["dataflow"]
    goal = next(n["id"] for n in df["nodes"] if n.get("name") == "MoveP2")
    df["connections"] = [
        c for c in df["connections"] if not any(s["node"] == goal for s in c["sinks"])
    ]
    with live_server.http() as h:
        assert h.post("/api/programs", json={"document": doc}).status_code == 201
        gen = h.post("/api/programs/Broken/generate", json={"language": "python"})
        run = h.post("/api/runs", json={"program": "Broken", "scenario": "nominal"})
    assert gen.status_code == run.status_code == 422, (gen.text, run.text)
    gen_err, run_err = gen.json()["error"], run.json()["error"]
    open_program(page, live_server, "Broken")

    open_menu(page, "Program", "menu-generate")
    page.get_by_test_id("code-generate").click()
    box = page.get_by_test_id("code-error")
    expect(box).to_have_attribute("data-code", gen_err["code"])
    expect(box).to_have_attribute("data-element", gen_err["element"])
    expect(box).to_contain_text(gen_err["message"])
    expect(page.get_by_test_id("code-text")).to_have_count(0)

    page.get_by_test_id("dock-tab-run").click()
    page.get_by_test_id("run-start").click()
    box = page.get_by_test_id("run-error")
    expect(box).to_have_attribute("data-code", run_err["code"])
    expect(box).to_have_attribute("data-element", run_err["element"])
    expect(page.get_by_test_id("run-outcome")).to_have_count(0)


def test_run_pick_and_place_nominal_progress_outcome_and_plots_reach_p2(
    page: Any, live_server: Any
) -> None:
    """Program ▸ Run on `nominal` (python, single): a progress above 0 is shown before the
    outcome `done`; the plots are drawn, and the positions they hold end at P2."""
    live_server.import_copy("pick_and_place.json", "RunNominal")
    open_program(page, live_server, "RunNominal")
    open_menu(page, "Program", "menu-run")
    expect(page.get_by_test_id("run-panel")).to_be_visible()
    expect(page.get_by_test_id("run-scenario-doc")).not_to_be_empty()
    page.get_by_test_id("run-scenario").select_option("nominal")
    with live_server.http() as h:
        (nominal,) = [s for s in h.get("/api/scenarios").json() if s["name"] == "nominal"]
    expect(page.get_by_test_id("run-scenario-doc")).to_have_text(nominal["doc"])
    page.get_by_test_id("run-language").select_option("python")
    page.get_by_test_id("run-mapping").select_option("single")

    # Record every progress value the page shows, and whether the outcome was there yet.
    page.evaluate(
        """() => {
            window.__seen = [];
            const note = () => {
              const p = document.querySelector('[data-testid="run-progress"]');
              const done = !!document.querySelector('[data-testid="run-outcome"]');
              // when the outcome came, and when all five plots were drawn after it
              if (done && window.__outcomeAt === undefined) window.__outcomeAt = performance.now();
              if (done && window.__plotsAt === undefined
                  && document.querySelectorAll('[data-testid="run-plots"] canvas').length >= 5)
                window.__plotsAt = performance.now();
              if (p) window.__seen.push(
                {progress: Number(p.dataset.progress), state: p.dataset.state, outcome: done});
            };
            new MutationObserver(note).observe(document.body, {subtree: true, childList: true,
              attributes: true, attributeFilter: ['data-progress', 'data-state']});
        }"""
    )
    page.get_by_test_id("run-start").click()
    outcome = page.get_by_test_id("run-outcome")
    expect(outcome).to_have_attribute("data-event", "done")
    expect(outcome).to_contain_text("done")
    seen = page.evaluate("() => window.__seen")
    before = [s for s in seen if not s["outcome"] and s["state"] == "running"]
    assert any(s["progress"] > 0 for s in before), seen

    plots = page.get_by_test_id("run-plots")
    expect(plots.locator("canvas").first).to_be_visible()
    for plot in ("x", "y", "fingers", "u", "touch"):
        expect(page.get_by_test_id(f"plot-{plot}").locator("canvas")).to_have_count(1)
    expect(page.get_by_test_id("run-markers")).to_contain_text("done")
    # The plots come within 2 s of the outcome on an idle machine (bench/editor_bench.py
    # measures it); here with a margin for a loaded one.
    page.wait_for_function("() => window.__plotsAt !== undefined")
    after = page.evaluate("() => window.__plotsAt - window.__outcomeAt") / 1000
    print(f"plots drawn {after:.2f} s after the outcome")
    assert after <= 2.0 * 4, after

    doc = live_server.document("RunNominal")["document"]
    p2 = target_of(doc, "MoveP2", "goal")
    dump = {
        p["id"]: {s["label"]: s["values"] for s in p["series"]}
        for p in page.evaluate("() => window.__dualflowPlots()")
    }
    for axis, want in zip(("x", "y"), p2, strict=True):
        values = [v for v in dump[axis][f"{axis}.pos"] if v is not None]
        assert abs(values[-1] - want) < 1e-3, (axis, values[-1], want)
        setpoint = [v for v in dump[axis][f"{axis} set point"] if v is not None]
        assert abs(setpoint[-1] - want) < 1e-6, (axis, setpoint[-1], want)
    # At most ~4000 points per series, whatever the run's length.
    assert all(len(v) <= 4000 for p in dump.values() for v in p.values())

    # The current time: the cursor over one chart sets it, the slider too.
    time = page.get_by_test_id("run-time-value")
    end = float(time.get_attribute("data-t") or "nan")
    over = page.get_by_test_id("plot-y").locator(".u-over")
    box = over.bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    expect(time).not_to_have_attribute("data-t", str(end))
    assert 0 < float(time.get_attribute("data-t") or "nan") < end
    page.get_by_test_id("run-time").fill("2")
    expect(time).to_contain_text("t = 2.0")
