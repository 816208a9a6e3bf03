// Headless tests of the run panel's and code view's logic (engine/run.ts, trace.ts,
// codegen.ts, zip.ts): a fake RunApi / CodegenApi answers as the server does
// (docs/api.md "Code generation and runs"); the program is examples/pick_and_place.json.
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import { deflateRawSync } from "node:zlib";
import { describe, expect, it } from "vitest";
import { ApiError, type CodegenApi, type GenerateResult, type RunApi, type RunEvent, type RunInfo, type TraceJson } from "../src/api/client";
import { generate, mappingText, processorRows, taskRows } from "../src/engine/codegen";
import type { Document } from "../src/engine/model";
import { RunSession, step, type RunPhase } from "../src/engine/run";
import { buildPlots, everyFor, markers, plotSpecs, setPoints, MAX_POINTS } from "../src/engine/trace";
import { readZip } from "../src/engine/zip";

const root = resolve(__dirname, "../..");
const PNP = JSON.parse(readFileSync(resolve(root, "examples/pick_and_place.json"), "utf-8")) as Document;

function info(id: string, state: RunInfo["state"], extra: Partial<RunInfo> = {}): RunInfo {
  return {
    id, program: "PickAndPlace", revision: 1, language: "python", mapping: "single", scenario: "nominal",
    state, progress: 0, sim_t: 0, duration: 20, ticks: 20000, outcome: null, failure: null, trace: false, ...extra,
  };
}

const DONE = (id: string, endTick = 6): RunInfo =>
  info(id, "done", { progress: 1, trace: true, outcome: { event: "done", error: null, ticks: 8, end_tick: endTick } });

describe("run state machine", () => {
  const idle: RunPhase = { kind: "idle" };
  it("goes idle → starting → running(progress) → finished", () => {
    let p = step(idle, { type: "start" });
    expect(p.kind).toBe("starting");
    p = step(p, { type: "created", id: "r1" });
    expect(p).toMatchObject({ kind: "running", id: "r1", state: "queued", progress: 0 });
    p = step(p, { event: "state", data: info("r1", "running") });
    expect(p).toMatchObject({ kind: "running", state: "running" });
    p = step(p, { event: "progress", data: { id: "r1", progress: 0.25, sim_t: 5, duration: 20 } });
    expect(p).toMatchObject({ progress: 0.25, simT: 5, duration: 20 });
    // a repeated, older event does not move the bar back
    p = step(p, { event: "progress", data: { id: "r1", progress: 0.1, sim_t: 2, duration: 20 } });
    expect(p).toMatchObject({ progress: 0.25, simT: 5 });
    p = step(p, { event: "outcome", data: DONE("r1") });
    expect(p.kind).toBe("finished");
    expect(p.kind === "finished" && p.run.outcome?.event).toBe("done");
  });
  it("ends on a terminal state event too, and ignores events of another run", () => {
    const running = step(step(idle, { type: "start" }), { type: "created", id: "r2" });
    expect(step(running, { event: "progress", data: { id: "r1", progress: 0.9, sim_t: 9, duration: 10 } })).toBe(running);
    expect(step(running, { event: "state", data: info("r2", "cancelled") })).toMatchObject({ kind: "finished" });
    const after = step(running, { event: "outcome", data: info("r2", "failed", { failure: { code: "timeout", message: "late" } }) });
    expect(step(after, { event: "progress", data: { id: "r2", progress: 1, sim_t: 1, duration: 1 } })).toBe(after);
  });
  it("a refusal while starting; start while running changes nothing", () => {
    const err = { code: "check_failed", message: "2 errors", element: "PickAndPlace:i8", details: [] };
    expect(step({ kind: "starting" }, { type: "refused", error: err })).toEqual({ kind: "refused", error: err });
    const running = step({ kind: "starting" }, { type: "created", id: "r3" });
    expect(step(running, { type: "start" })).toBe(running);
    expect(step(running, { type: "lost", message: "gone" })).toEqual({ kind: "lost", id: "r3", message: "gone" });
  });
});

/** Ten ticks of a run: x reaches 0.3, the object is gripped at tick 3 and released at
 * tick 7, the x end stop is hit for one tick (5). */
const TRACE: Record<string, (number | boolean | null)[]> = {
  t: [0, 0.001, 0.002, 0.003, 0.004, 0.005, 0.006, 0.007, 0.008, 0.009],
  "x.pos": [0.1, 0.12, 0.15, 0.2, 0.25, 0.28, 0.29, 0.3, 0.3, 0.3],
  "PickAndPlace/xAxis.pos": [0.1, 0.15, 0.2, 0.25, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3],
  "x.u": [0, 1, 1, 1, 1, 0.5, 0.2, 0, 0, 0],
  "touch.left": [false, false, false, true, true, true, true, false, false, false],
  "stop.x": [0, 0, 0, 0, 0, 1, 0, 0, 0, 0],
  "object.gripped": [0, 0, 0, 1, 1, 1, 1, 0, 0, 0],
  collision: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
};

class FakeRunApi implements RunApi {
  listener: ((e: RunEvent) => void) | null = null;
  traceCalls: { channels: string[] | null; every: number }[] = [];
  refuse: ApiError | null = null;
  closed = 0;
  async scenarios() { return []; }
  async start() {
    if (this.refuse) throw this.refuse;
    return { id: "r1", state: "queued" };
  }
  async cancel(id: string) { return info(id, "cancelled"); }
  async get(id: string) { return info(id, "running"); }
  async trace(id: string, channels: string[] | null, every: number): Promise<TraceJson> {
    this.traceCalls.push({ channels, every });
    const names = channels ?? Object.keys(TRACE);
    return {
      id, every, ticks: TRACE["t"]!.length,
      channels: Object.fromEntries(names.map((c) => [c, TRACE[c]!.filter((_, k) => k % every === 0)])),
    };
  }
  events(_id: string, onEvent: (e: RunEvent) => void) {
    this.listener = onEvent;
    return () => { this.closed++; this.listener = null; };
  }
}

const settle = () => new Promise((r) => setTimeout(r, 0));

describe("run session", () => {
  it("starts, follows the events, then loads the trace into plots and markers", async () => {
    const api = new FakeRunApi();
    const s = new RunSession(api, () => PNP);
    let notified = 0;
    s.subscribe(() => notified++);
    await s.start({ program: "PickAndPlace", language: "python", mapping: "single", scenario: "nominal" });
    expect(s.phase).toMatchObject({ kind: "running", id: "r1" });
    api.listener!({ event: "progress", data: { id: "r1", progress: 0.5, sim_t: 0.005, duration: 0.01 } });
    expect(s.phase).toMatchObject({ progress: 0.5 });
    api.listener!({ event: "outcome", data: DONE("r1") });
    expect(s.phase.kind).toBe("finished");
    expect(api.closed).toBe(1);
    await settle();
    await settle();
    expect(s.trace.kind).toBe("loaded");
    if (s.trace.kind !== "loaded") return;
    const v = s.trace.view;
    // the probe (all names), then plotted channels every N-th tick, events at every tick
    expect(api.traceCalls[0]).toEqual({ channels: null, every: 1_000_000 });
    expect(api.traceCalls.slice(1).map((c) => c.every).sort()).toEqual([1, everyFor(10)]);
    const x = v.plots.find((p) => p.id === "x")!;
    expect(x.series.map((c) => c.channel)).toEqual(["PickAndPlace/xAxis.pos", "x.pos"]);
    expect(x.series[1]!.values.at(-1)).toBe(0.3);
    const touch = v.plots.find((p) => p.id === "touch")!;
    expect(touch.series[0]!.values.slice(2, 5)).toEqual([0, 1, 1]);
    expect(v.markers.map((m) => [m.label, m.tick])).toEqual([
      ["object gripped", 3], ["end stop x", 5], ["done", 6], ["object released", 7],
    ]);
    expect(v.end).toBe(0.009);
    expect(notified).toBeGreaterThan(3);
  });
  it("shows a refusal with its code and element", async () => {
    const api = new FakeRunApi();
    api.refuse = new ApiError(422, { code: "check_failed", message: "1 error", element: "PickAndPlace:i8", rule: "E1", details: [] });
    const s = new RunSession(api, () => PNP);
    await s.start({ program: "PickAndPlace", scenario: "nominal" });
    expect(s.phase).toMatchObject({ kind: "refused", error: { code: "check_failed", element: "PickAndPlace:i8" } });
  });
  it("cancel: the run ends cancelled, without a trace", async () => {
    const api = new FakeRunApi();
    const s = new RunSession(api, () => PNP);
    await s.start({ program: "PickAndPlace", scenario: "nominal" });
    await s.cancel();
    expect(s.phase).toMatchObject({ kind: "finished", run: { state: "cancelled" } });
    expect(s.trace.kind).toBe("none");
    expect(api.traceCalls).toEqual([]);
  });
});

describe("trace to plots", () => {
  it("decimates to at most MAX_POINTS points", () => {
    expect(everyFor(100)).toBe(1);
    expect(everyFor(8968)).toBe(3);
    expect(Math.ceil(8968 / everyFor(8968))).toBeLessThanOrEqual(MAX_POINTS);
    expect(everyFor(4001)).toBe(2);
  });
  it("finds the set point of each axis: the pos input of the Servo on its channel", () => {
    const names = new Set(["PickAndPlace/xAxis.pos", "PickAndPlace/yAxis.pos", "PickAndPlace/fingers.pos"]);
    expect(setPoints(PNP, names)).toEqual({ x: "PickAndPlace/xAxis.pos", y: "PickAndPlace/yAxis.pos", fingers: "PickAndPlace/fingers.pos" });
    expect(setPoints(PNP, new Set())).toEqual({});
  });
  it("without a set-point channel the plot says so", () => {
    const specs = plotSpecs(new Set(["x.pos", "y.pos", "x.u"]), {});
    expect(specs.map((s) => s.id)).toEqual(["x", "y", "u"]);
    expect(specs[0]!.note).toMatch(/no set point/);
    expect(specs[0]!.series.map((s) => s.channel)).toEqual(["x.pos"]);
  });
  it("an error outcome is a marker at its tick, also beyond the trace", () => {
    const run = info("r", "error", { outcome: { event: "error", error: { code: "end_stop", element: "xAxis", tick: 20 }, ticks: 20 } });
    const m = markers([0, 0.001, 0.002], {}, run);
    expect(m).toEqual([{ t: 0.02, tick: 20, kind: "outcome", label: "error end_stop (xAxis)" }]);
  });
  it("buildPlots keeps the shared time axis and turns booleans into 0/1", () => {
    const [p] = buildPlots([{ id: "touch", title: "", unit: "", series: [{ channel: "touch.left", label: "l" }] }],
      { id: "r", every: 1, ticks: 10, channels: { t: TRACE["t"]!, "touch.left": TRACE["touch.left"]! } });
    expect(p!.x).toHaveLength(10);
    expect(p!.series[0]!.values).toEqual([0, 0, 0, 1, 1, 1, 1, 0, 0, 0]);
  });
});

/** A zip as Python's zipfile writes it: local headers, data, central directory, end. */
function makeZip(files: [string, string, "stored" | "deflated"][]): Uint8Array {
  const enc = new TextEncoder();
  const parts: Uint8Array[] = [];
  const central: Uint8Array[] = [];
  let offset = 0;
  for (const [name, text, how] of files) {
    const n = enc.encode(name);
    const raw = enc.encode(text);
    const data = how === "stored" ? raw : new Uint8Array(deflateRawSync(raw));
    const local = new DataView(new ArrayBuffer(30));
    local.setUint32(0, 0x04034b50, true);
    local.setUint16(8, how === "stored" ? 0 : 8, true);
    local.setUint32(18, data.length, true);
    local.setUint32(22, raw.length, true);
    local.setUint16(26, n.length, true);
    const c = new DataView(new ArrayBuffer(46));
    c.setUint32(0, 0x02014b50, true);
    c.setUint16(10, how === "stored" ? 0 : 8, true);
    c.setUint32(20, data.length, true);
    c.setUint32(24, raw.length, true);
    c.setUint16(28, n.length, true);
    c.setUint32(42, offset, true);
    parts.push(new Uint8Array(local.buffer), n, data);
    central.push(new Uint8Array(c.buffer), n);
    offset += 30 + n.length + data.length;
  }
  const size = central.reduce((a, b) => a + b.length, 0);
  const end = new DataView(new ArrayBuffer(22));
  end.setUint32(0, 0x06054b50, true);
  end.setUint16(8, files.length, true);
  end.setUint16(10, files.length, true);
  end.setUint32(12, size, true);
  end.setUint32(16, offset, true);
  const all = [...parts, ...central, new Uint8Array(end.buffer)];
  const out = new Uint8Array(all.reduce((a, b) => a + b.length, 0));
  let at = 0;
  for (const p of all) { out.set(p, at); at += p.length; }
  return out;
}

describe("code view", () => {
  const RESULT: GenerateResult = {
    program: "PickAndPlace", revision: 4, language: "c", mapping: "multi", main: "program.c",
    files: [{ path: "README.md", bytes: 6 }, { path: "program.c", bytes: 19 }],
    tasks: [{ task: "base", processor: 0, period_s: 0.001, phase_s: 0, priority: 0, threads: ["PickAndPlace"], estimated_ops: 10, measured_ns: null }],
    processors: [{ processor: 0, tasks: ["base"], utilisation: 0.002, work_per_tick_s: 2e-6, tick_s: 0.001, schedulable: true, times: "estimated" }],
    passes: [],
  };
  it("reads stored and deflated entries of a zip", async () => {
    const files = await readZip(makeZip([["a/x.txt", "plain", "stored"], ["a/y.c", "#include <x.h>\n".repeat(50), "deflated"]]));
    expect([...files.keys()]).toEqual(["a/x.txt", "a/y.c"]);
    expect(new TextDecoder().decode(files.get("a/y.c"))).toBe("#include <x.h>\n".repeat(50));
  });
  it("generates, then fetches the texts of the revision the server generated", async () => {
    const asked: unknown[] = [];
    const api: CodegenApi = {
      generate: async (_n, body) => { asked.push(body); return RESULT; },
      zip: async (_n, body) => {
        asked.push(body);
        return makeZip([["PickAndPlace-r4-c/README.md", "# read", "deflated"], ["PickAndPlace-r4-c/program.c", "#include <stdio.h>\n", "deflated"]]);
      },
    };
    const g = await generate(api, "PickAndPlace", { language: "c", mapping: mappingText("multi", 2) });
    expect(asked).toEqual([{ language: "c", mapping: "multi" }, { language: "c", mapping: "multi", revision: 4 }]);
    expect(g.texts.get(g.result.main)).toBe("#include <stdio.h>\n");
    expect(taskRows(g.result)[0]).toMatchObject({ task: "base", processor: 0, threads: ["PickAndPlace"] });
    expect(processorRows(g.result)[0]).toMatchObject({ schedulable: true, utilisation: 0.002 });
    expect(mappingText("multi:N", 3)).toBe("multi:3");
  });
});
