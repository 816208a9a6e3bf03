"""Editor benchmark (not a test): headless Chromium against a live server, with generated
programs of 1,000 and 2,000 blocks.

    .venv/bin/python bench/editor_bench.py [--blocks 1000 2000] [--frames 120]

For each size it prints
- load: from navigation to every data-flow block on screen (and the server's check time);
- drag and pan, each as p50/p95 of three figures (see the constants below):
  frame (one move per animation frame, driven in the page: what a frame costs),
  latency (a Playwright move until its frame is rendered) and interval (the old figure:
  intervals between frames while Playwright moves the mouse, mostly idle 60 Hz frames);
with the targets (2,000 blocks load <= 2 s, drag frame p95 <= 16.7 ms, read on "frame").
Then it runs PickAndPlace on `nominal` from the Run panel and prints when the plots were
drawn after the outcome came (target <= 2 s), beside the run's own time from Start to the
outcome as the reference measured in the same run.
Needs the built editor (make web/dist/index.html), Debian's
Chromium and playwright (make browser).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import httpx  # noqa: E402
from weblib import CHROMIUM, free_port, missing  # noqa: E402

TARGET_LOAD_S = 2.0
TARGET_DRAG_P95_MS = 16.7
TARGET_PLOTS_S = 2.0
ARGS = [
    "--disable-quic",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--disable-frame-rate-limit",
    "--disable-gpu-vsync",
]


def program(name: str, blocks: int) -> dict[str, Any]:
    """`blocks` data-flow nodes: expression evaluators and variables in a chain
    (e_k.y → v_k → e_k+1.x), in a grid; the control flow runs the evaluators in order."""
    n = blocks // 2
    nodes: list[dict[str, Any]] = []
    conns: list[dict[str, Any]] = []
    flow_nodes: list[dict[str, Any]] = [{"id": "s1", "kind": "start"}]
    flows: list[dict[str, Any]] = []
    layout_df: dict[str, Any] = {}
    layout_cf: dict[str, Any] = {"s1": {"x": 40.0, "y": 40.0}}
    cols = 20
    for k in range(n):
        e, v = f"e{k}", f"v{k}"
        nodes.append(
            {
                "id": e,
                "kind": "instance",
                "name": f"E{k}",
                "function": "std.Expr",
                "generic": {
                    "inputs": [{"id": f"gx{k}", "name": "x", "type": "REAL"}],
                    "outputs": [
                        {
                            "port": {"id": f"gy{k}", "name": "y", "type": "REAL"},
                            "formula": "x + 1.0",
                        }
                    ],
                },
            }
        )
        nodes.append({"id": v, "kind": "variable", "name": f"v{k}", "type": "REAL"})
        row, col = divmod(k, cols)
        layout_df[e] = {"x": 40.0 + col * 420, "y": 40.0 + row * 90}
        layout_df[v] = {"x": 240.0 + col * 420, "y": 50.0 + row * 90}
        conns.append({"id": f"c{k}", "source": {"node": e, "path": ["y"]}, "sinks": [{"node": v}]})
        if k + 1 < n:
            conns.append(
                {
                    "id": f"d{k}",
                    "source": {"node": v},
                    "sinks": [{"node": f"e{k + 1}", "path": ["x"]}],
                }
            )
        flow_nodes.append({"id": f"a{k}", "kind": "action", "instances": [e]})
        layout_cf[f"a{k}"] = {"x": 40.0 + col * 200, "y": 130.0 + row * 90}
        prev = ("s1", "out") if k == 0 else (f"a{k - 1}", "done")
        flows.append(
            {"id": f"f{k}", "source": {"node": prev[0], "port": prev[1]}, "target": f"a{k}"}
        )
    nodes.append({"id": "k0", "kind": "constant", "type": "REAL", "value": 0.0})
    conns.append({"id": "ck", "source": {"node": "k0"}, "sinks": [{"node": "e0", "path": ["x"]}]})
    layout_df["k0"] = {"x": 0.0, "y": 0.0}
    flow_nodes.append({"id": "t1", "kind": "terminal", "event": "done"})
    flows.append({"id": "fend", "source": {"node": f"a{n - 1}", "port": "done"}, "target": "t1"})
    return {
        "format": "dualflow",
        "format_version": 1,
        "kind": "program",
        "id": "doc",
        "name": name,
        "next_id": 1,
        "imports": [{"library": "std", "version": "1.0"}],
        "body": {
            "dataflow": {"id": "df", "nodes": nodes, "connections": conns},
            "controlflow": {"id": "cf", "nodes": flow_nodes, "connections": flows, "uses": []},
        },
        "layout": {"df": layout_df, "cf": layout_cf},
    }


# (1) The figure measured before: intervals between animation frames while Playwright
# moves the mouse. Each move is a round trip to the browser (tens of ms on this machine),
# and a frame with nothing to draw is paced at 60 Hz even with the frame-rate limit off,
# so most of these intervals are idle frames between two moves: the figure sits at
# 16.7 ms whatever a frame costs. Kept for comparison only.
RECORD = """() => { window.__frames = []; let last = performance.now();
  const tick = (t) => { window.__frames.push(t - last); last = t;
    if (window.__recording) requestAnimationFrame(tick); };
  window.__recording = true; requestAnimationFrame(tick); }"""
STOP = "() => { window.__recording = false; return window.__frames.slice(2); }"

# (2) Frame time under continuous input: the gesture is driven from inside the page, one
# mouse move per animation frame (mousedown/mousemove/mouseup with pointer events, which
# is what React Flow's d3 drag and zoom listen to; the target is hit-tested each time as
# the browser would). With the frame-rate limit and vsync off a frame with something to
# draw starts as soon as the one before is done, so the interval between two frames is
# what one frame with one move costs: the handler, React, style, layout, paint, raster.
CONTINUOUS = """async ([x0, y0, dx, dy, steps]) => {
  const ev = (x, y, buttons) => ({ bubbles: true, cancelable: true, composed: true, view: window,
    clientX: x, clientY: y, screenX: x, screenY: y, button: 0, buttons });
  const send = (kind, x, y, buttons) => {
    const target = document.elementFromPoint(x, y) ?? document.body;
    target.dispatchEvent(new PointerEvent('pointer' + kind,
      { ...ev(x, y, buttons), pointerId: 1, pointerType: 'mouse', isPrimary: true }));
    target.dispatchEvent(new MouseEvent('mouse' + kind, ev(x, y, buttons)));
  };
  const frame = () => new Promise(requestAnimationFrame);
  send('move', x0, y0, 0); await frame();
  send('down', x0, y0, 1); await frame(); await frame();
  const frames = []; let last = await frame();
  for (let k = 1; k <= steps; k++) {
    send('move', x0 + dx * k / steps, y0 + dy * k / steps, 1);
    const t = await frame(); frames.push(t - last); last = t;
  }
  send('up', x0 + dx, y0 + dy, 0); await frame(); await frame();
  return frames.slice(2); }"""

# (3) Input-to-frame latency of real (trusted) mouse moves from Playwright: from the
# event's time stamp until the frame that shows its effect has been rendered on the main
# thread (the watched element's style changed, then the next animation frame and a task
# after it, which runs once that frame's style, layout and paint are done).
LATENCY = """(selector) => { window.__lat = []; let pending = null;
  window.__latMove = (e) => { if (pending === null) pending = e.timeStamp; };
  addEventListener('pointermove', window.__latMove, { capture: true, passive: true });
  window.__latObs = new MutationObserver(() => { if (pending === null) return;
    const ts = pending; pending = null;
    requestAnimationFrame(() => { const ch = new MessageChannel();
      ch.port1.onmessage = () => window.__lat.push(performance.now() - ts);
      ch.port2.postMessage(0); }); });
  window.__latObs.observe(document.querySelector(selector),
    { attributes: true, attributeFilter: ['style'] }); }"""
LATENCY_STOP = """() => { window.__latObs.disconnect();
  removeEventListener('pointermove', window.__latMove, { capture: true });
  return window.__lat; }"""


PANE_POINT = """(v) => {
  for (let fy = 0.85; fy > 0.3; fy -= 0.01) for (let fx = 0.8; fx > 0.5; fx -= 0.01) {
    const x = v.x + v.width * fx, y = v.y + v.height * fy;
    if (document.elementFromPoint(x, y)?.classList.contains('react-flow__pane')) return [x, y]; }
  throw new Error('no empty point to pan from'); }"""


# Load phases: the document request (sent, answered) and the editor's `dualflow:*` marks.
PHASES = """(path) => {
  const doc = performance.getEntriesByType('resource').find(e => new URL(e.name).pathname === path);
  const marks = performance.getEntriesByType('mark').filter(m => m.name.startsWith('dualflow:'));
  const req = doc ? { request: Math.round(doc.startTime), response: Math.round(doc.responseEnd) }
    : {};
  const nav = performance.getEntriesByType('navigation')[0];
  const js = performance.getEntriesByType('resource').find(e => e.name.endsWith('.js'));
  return { page: Math.round(nav.responseEnd), script: Math.round(js?.responseEnd ?? -1), ...req,
    ...Object.fromEntries(marks.map(m => [m.name.slice(9), Math.round(m.startTime)])) }; }"""


def pct(values: list[float], p: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(p / 100 * (len(ordered) - 1)))]


def frames_while(
    page: Any, moves: list[tuple[float, float]], press: tuple[float, float]
) -> list[float]:
    page.mouse.move(*press)
    page.mouse.down()
    page.evaluate(RECORD)
    for x, y in moves:
        page.mouse.move(x, y)
    page.mouse.up()
    frames: list[float] = page.evaluate(STOP)
    return frames


def latency_while(
    page: Any, moves: list[tuple[float, float]], press: tuple[float, float], watch: str
) -> list[float]:
    page.mouse.move(*press)
    page.mouse.down()
    page.mouse.move(*moves[0])  # the gesture starts (drag threshold) before recording
    page.evaluate(LATENCY, watch)
    for x, y in moves[1:]:
        page.mouse.move(x, y)
    page.wait_for_timeout(100)
    page.mouse.up()
    lat: list[float] = page.evaluate(LATENCY_STOP)
    return lat


def continuous(
    page: Any, press: tuple[float, float], delta: tuple[float, float], steps: int
) -> list[float]:
    frames: list[float] = page.evaluate(CONTINUOUS, [*press, *delta, steps])
    return frames


def stats(prefix: str, values: list[float]) -> dict[str, Any]:
    return {
        f"{prefix}_p50_ms": round(statistics.median(values), 2),
        f"{prefix}_p95_ms": round(pct(values, 95), 2),
        f"{prefix}_n": len(values),
    }


class Server:
    """`dualflow serve` in its own process (the checker of a large program must not hold
    this process's interpreter while Playwright waits for the page)."""

    def __init__(self, directory: Path) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        cmd = [
            str(ROOT / ".venv" / "bin" / "dualflow"),
            "serve",
            "--port",
            str(self.port),
            "--db",
            str(directory / "bench.db"),
            "--no-seed",
            "--view3d-port",
            "0",
        ]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def __enter__(self) -> Server:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                time.sleep(0.1)
        raise RuntimeError("the server did not start")

    def __exit__(self, *exc: object) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=10)

    def http(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=120)


def wait_idle(server: Server, quiet_ms: float = 50.0, limit_s: float = 60.0) -> float:
    """Wait until the server answers a trivial request quickly three times in a row; the
    seconds waited. The previous size's gestures leave operations (block moves, each
    checked on a program of that size) running on the server after its page is gone;
    a load measured then would time that work, not the editor."""
    t0 = time.perf_counter()
    quiet = 0
    with server.http() as h:
        while quiet < 3 and time.perf_counter() - t0 < limit_s:
            t = time.perf_counter()
            h.get("/api/scenarios")
            quiet = quiet + 1 if (time.perf_counter() - t) * 1000 < quiet_ms else 0
            time.sleep(0.05)
    return time.perf_counter() - t0


def measure(page: Any, server: Server, blocks: int, steps: int, tag: str) -> dict[str, Any]:
    name = f"Bench{blocks}x{tag}"
    page.goto("about:blank")
    idle_s = wait_idle(server)
    with server.http() as h:
        r = h.post("/api/programs", json={"document": program(name, blocks)})
        assert r.status_code == 201, r.text[:500]
        t0 = time.perf_counter()
        check = h.get(f"/api/programs/{name}/check").json()
        check_s = time.perf_counter() - t0
    page.goto(f"{server.url}/edit/{name}")
    count = blocks // 2 * 2 + 1
    # Loaded: the editor holds every block's records and the data-flow view has drawn
    # what is on screen (large views render only the visible blocks).
    page.wait_for_function(
        "() => { const s = window.dualflow?.editor.store; return s && s.doc &&"
        f" s.view('df').nodes.length >= {count} &&"
        ' document.querySelector(\'[data-view="df"] .react-flow__node[data-id="df/e0"]\')'
        " ?.getBoundingClientRect().width > 0; }",
        timeout=120_000,
        polling="raf",
    )
    page.wait_for_function("() => new Promise(r => requestAnimationFrame(() => r(true)))")
    load_s = page.evaluate("() => performance.now()") / 1000
    phases = page.evaluate(PHASES, f"/api/programs/{name}")

    view = page.locator('[data-view="df"]').bounding_box()
    assert view is not None
    node = '[data-view="df"] .react-flow__node[data-id="df/e0"]'

    def grip() -> tuple[float, float]:
        """Where the dragged block is held (its header), once the last move is saved."""
        page.wait_for_function("() => !window.dualflow.editor.store.session.busy")
        page.wait_for_timeout(200)
        box = page.locator(node).bounding_box()
        assert box is not None
        return box["x"] + box["width"] / 2, box["y"] + 8

    def line(x: float, y: float, dx: float, dy: float) -> list[tuple[float, float]]:
        return [(x + dx * k / steps, y + dy * k / steps) for k in range(1, steps + 1)]

    # Every gesture goes there and back, so the block and the view end where they began.
    # The view is panned from a point of its empty background, in its lower right part.
    px, py = page.evaluate(PANE_POINT, view)
    out: dict[str, list[float]] = {}
    for name, fn in (
        ("interval", lambda x, y, dx, dy, w: frames_while(page, line(x, y, dx, dy), (x, y))),
        ("frame", lambda x, y, dx, dy, w: continuous(page, (x, y), (dx, dy), steps)),
        ("latency", lambda x, y, dx, dy, w: latency_while(page, line(x, y, dx, dy), (x, y), w)),
    ):
        drag: list[float] = []
        pan: list[float] = []
        for sign in (1, -1):
            drag += fn(*grip(), 300 * sign, 150 * sign, node)
        for sign in (1, -1):
            page.wait_for_timeout(200)
            x, y = (px, py) if sign == 1 else (px - 400, py - 200)
            pan += fn(x, y, -400 * sign, -200 * sign, '[data-view="df"] .react-flow__viewport')
        out[f"drag_{name}"] = drag
        out[f"pan_{name}"] = pan
    result: dict[str, Any] = {
        "blocks": blocks,
        "drawn_nodes": count + blocks // 2 + 2,
        "diagnostics": len(check["diagnostics"]),
        "check_s": round(check_s, 3),
        "idle_wait_s": round(idle_s, 2),
        "load_s": round(load_s, 3),
        "load_phases_ms": phases,
    }
    for key, values in out.items():
        assert values, f"no {key} figures"
        result.update(stats(key, values))
    return result


# When the outcome appeared and when all five plots had a canvas, in the page's clock.
WATCH_RUN = """() => {
  window.__startAt = performance.now();
  const note = () => {
    const done = !!document.querySelector('[data-testid="run-outcome"]');
    if (done && window.__outcomeAt === undefined) window.__outcomeAt = performance.now();
    if (done && window.__plotsAt === undefined
        && document.querySelectorAll('[data-testid="run-plots"] canvas').length >= 5)
      window.__plotsAt = performance.now();
  };
  new MutationObserver(note).observe(document.body, {subtree: true, childList: true,
    attributes: true});
}"""


def measure_plots(page: Any, server: Server) -> dict[str, Any]:
    """PickAndPlace on `nominal` (python, single) from Program ▸ Run: seconds from the
    outcome to the five plots drawn, and from Start to the outcome."""
    name = "BenchRun"
    doc = json.loads((ROOT / "examples" / "pick_and_place.json").read_text())
    doc["name"] = name
    with server.http() as h:
        r = h.post("/api/programs", json={"document": doc})
        assert r.status_code == 201, r.text[:500]
    page.goto(f"{server.url}/edit/{name}")
    page.wait_for_selector(".react-flow__node")
    page.get_by_role("menuitem", name="Program", exact=True).click()
    page.get_by_test_id("menu-run").click()
    page.get_by_test_id("run-scenario").select_option("nominal")
    page.get_by_test_id("run-language").select_option("python")
    page.get_by_test_id("run-mapping").select_option("single")
    page.evaluate(WATCH_RUN)
    page.get_by_test_id("run-start").click()
    page.wait_for_function("() => window.__plotsAt !== undefined", timeout=300_000)
    t = page.evaluate("() => [window.__startAt, window.__outcomeAt, window.__plotsAt]")
    event = page.get_by_test_id("run-outcome").get_attribute("data-event")
    return {
        "event": event,
        "run_s": round((t[1] - t[0]) / 1000, 3),
        "plots_after_outcome_s": round((t[2] - t[1]) / 1000, 3),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--blocks", type=int, nargs="+", default=[1000, 2000])
    parser.add_argument("--frames", type=int, default=120, help="mouse moves per gesture")
    parser.add_argument(
        "--repeat", type=int, default=3, help="measure each size this many times (targets: median)"
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()
    reason = missing()
    if reason:
        print(f"cannot run: {reason}", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    results = []
    with tempfile.TemporaryDirectory() as tmp, Server(Path(tmp)) as server, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page(viewport={"width": 1600, "height": 900})
        # Warm-up: the browser's one-time start (GPU process, first compile of the
        # editor's script) is not charged to the first size measured.
        page.goto(f"{server.url}/")
        page.wait_for_selector("[data-testid=start-new]")
        page.wait_for_timeout(500)
        for attempt in range(args.repeat):
            for blocks in args.blocks:
                # Each size in a new tab: loading it in the tab that held the previous size
                # waits for that page's teardown in the same renderer process (the new
                # page's script arrived 2-4 s late after 1,000 blocks), which is not the load.
                page.close()
                page = browser.new_page(viewport={"width": 1600, "height": 900})
                results.append(measure(page, server, blocks, args.frames, f"{attempt}"))
        page.close()
        page = browser.new_page(viewport={"width": 1600, "height": 900})
        run = measure_plots(page, server)
        browser.close()
    if args.json:
        print(json.dumps({"sizes": results, "run": run}, indent=2))
        return 0
    cols = [(g, m) for g in ("drag", "pan") for m in ("frame", "latency", "interval")]
    print(f"{'':>15}" + "".join(f"{g + ' ' + m:>17}" for g, m in cols))
    print(f"{'blocks load check':>17}" + "".join(f"{'p50':>8} {'p95':>8}" for _ in cols))
    for r in results:
        print(
            f"{r['blocks']:>6} {r['load_s']:>5.2f} {r['check_s']:>4.2f}"
            + "".join(f"{r[f'{g}_{m}_p50_ms']:>8.1f} {r[f'{g}_{m}_p95_ms']:>8.1f}" for g, m in cols)
        )
    print("(ms; frame: interval between frames, one move per frame, driven in the page;")
    print(" latency: Playwright move to its frame rendered; interval: the old figure)")
    for r in results:
        print(
            f"{r['blocks']:>6} load phases (ms since navigation): {r['load_phases_ms']}"
            f" (waited {r['idle_wait_s']} s for an idle server first)"
        )
    big = [r for r in results if r["blocks"] == 2000]
    if big:
        # The machine is noisy (one run's drag p95 moves by 2x): the targets are read on
        # the median of the repeated measurements.
        load = statistics.median(r["load_s"] for r in big)
        drag = statistics.median(r["drag_frame_p95_ms"] for r in big)
        runs = f"median of {len(big)} run{'s' if len(big) > 1 else ''}"
        print(
            f"target 2,000 blocks load ≤ {TARGET_LOAD_S} s: {load:.2f} s ({runs}) "
            f"{'met' if load <= TARGET_LOAD_S else 'NOT met'}"
        )
        print(
            f"target drag frame p95 ≤ {TARGET_DRAG_P95_MS} ms: {drag:.2f} ms ({runs}) "
            f"{'met' if drag <= TARGET_DRAG_P95_MS else 'NOT met'}"
        )
    ratio = run["plots_after_outcome_s"] / run["run_s"] if run["run_s"] else float("nan")
    print(
        f"run PickAndPlace nominal: outcome {run['event']} {run['run_s']:.2f} s after Start;"
        f" plots drawn {run['plots_after_outcome_s']:.2f} s after the outcome"
        f" ({ratio:.2f} of the run's time)"
    )
    plots_ok = run["plots_after_outcome_s"] <= TARGET_PLOTS_S
    print(
        f"target plots ≤ {TARGET_PLOTS_S} s after the outcome:"
        f" {run['plots_after_outcome_s']:.2f} s {'met' if plots_ok else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
