// Headless tests of the editor engine, one or more per command: a fake API
// records what the engine sends and answers as the server would; the documents are the
// project's own (examples/pick_and_place.json, blocks/stdlib/std.json).
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import ELK from "elkjs/lib/elk.bundled.js";
import { beforeEach, describe, expect, it } from "vitest";
import { ApiError, type Api, type Diagnostic, type Diff, type Operation, type OperationsResult } from "../src/api/client";
import { invert } from "../src/engine/diff";
import { Editor } from "../src/engine/editor";
import { IdPredictor } from "../src/engine/ids";
import { elkGraph, positionsOf, type ElkNode } from "../src/engine/layout";
import type { Document } from "../src/engine/model";
import { STANDARD_FLOW } from "../src/engine/palette";
import type { ConnectionRecord } from "../src/engine/records";
import { selectTool } from "../src/engine/tools";
import { answer, portsOf } from "./server";

const root = resolve(__dirname, "../..");
const load = (p: string) => JSON.parse(readFileSync(resolve(root, p), "utf-8")) as Document;
const STD = load("blocks/stdlib/std.json");
const PNP = load("examples/pick_and_place.json");

interface Sent {
  base: number;
  ops: Operation[];
}

/** A fake server: stores one program, answers each write with the next revision, a diff
 * the test chooses (or a placeholder) and the document the test chooses, each document
 * with the ports table the real server answered for it (./server.ts). */
class FakeApi implements Api {
  doc: Document;
  revision = 1;
  sent: Sent[] = [];
  next: { doc?: (d: Document) => Document; diff?: Diff; created?: string[]; status?: "pending" | "on_request" }[] = [];
  checked: Diagnostic[] = []; // what GET …/check answers
  checks: number[] = []; // the revisions it was asked for
  stale = false;
  reject: string | null = null;
  constructor(doc: Document) {
    this.doc = structuredClone(doc);
  }
  async listPrograms() {
    return [];
  }
  async createProgram(): Promise<never> {
    throw new Error("not in these tests");
  }
  async getDocument(kind: "program" | "library", name: string) {
    const document = kind === "library" && name === "std" ? STD : this.doc;
    const revision = kind === "library" ? 0 : this.revision;
    return { name, kind, source: "stored" as const, revision, latest_revision: revision, info: null, operations: null, document: document as never, ports: portsOf(document) };
  }
  async listRevisions() {
    return [];
  }
  async applyOperations(_kind: "program" | "library", name: string, body: { base_revision: number; operations: Operation[] }): Promise<OperationsResult> {
    this.sent.push({ base: body.base_revision, ops: body.operations });
    if (this.stale) {
      this.stale = false;
      this.revision += 1;
      throw new ApiError(409, { code: "stale_revision", message: "stale", current_revision: this.revision, details: [] });
    }
    if (this.reject) {
      const rule = this.reject;
      this.reject = null;
      throw new ApiError(422, { code: "operation_rejected", message: rule, rule, details: [] });
    }
    const step = this.next.shift() ?? {};
    if (step.doc) this.doc = step.doc(structuredClone(this.doc));
    this.revision += 1;
    const diff = step.diff ?? { changes: [{ kind: "replace", path: ["doc"], old: "", new: `r${this.revision}` }] };
    return {
      name, kind: "program", revision: this.revision, document: this.doc as never, ports: portsOf(this.doc), diagnostics: [], diff,
      diagnostics_status: step.status ?? "included",
      created: step.created ?? [], info: { revision: this.revision, created_at: "", change: "operations", author: null, comment: null, operation_count: 1, restored_from: null },
    };
  }
  async restoreRevision(): Promise<never> {
    throw new Error("not in these tests");
  }
  async importDocument(): Promise<never> {
    throw new Error("not in these tests");
  }
  async check(_k: "program" | "library", name: string, revision?: number) {
    this.checks.push(revision ?? this.revision);
    return { name, kind: "program" as const, revision: revision ?? this.revision, errors: this.checked.length, warnings: 0, diagnostics: this.checked };
  }
}

let api: FakeApi;
let editor: Editor;

beforeEach(async () => {
  api = new FakeApi(PNP);
  editor = new Editor(api);
  await editor.open("PickAndPlace");
});

const df = "df1";
const cf = "cf2";
const id = (view: string, element: string) => `${view}/${element}`;
const byName = (name: string) => PNP.body!.dataflow.nodes.find((n) => "name" in n && n.name === name)!.id;

describe("records", () => {
  it("keeps nodes, ports, connections and layout as separate records", () => {
    const s = editor.store;
    const kinds = new Set([...s.records.values()].map((r) => r.typeName));
    expect(kinds).toEqual(new Set(["node", "port", "connection", "layout"]));
    const v = s.view(df);
    expect(v.nodes).toHaveLength(PNP.body!.dataflow.nodes.length);
    expect(v.connections).toHaveLength(PNP.body!.dataflow.connections.length);
    expect(v.layout.get(byName("OpenF"))).toMatchObject({ x: PNP.layout[df]![byName("OpenF")]!.x, stored: true });
  });

  it("draws the Moves' outputs to the servos as continuous, the goals as structured", () => {
    const v = editor.store.view(df);
    const into = (node: string, port: string) =>
      v.connections.find((c) => c.sinks.some((k) => k.node === id(df, node) && k.handle === `in:${port}`)) as ConnectionRecord;
    const toServo = v.connections.find((c) => c.source.node === id(df, byName("MoveP1")))!;
    expect(toServo.flow).toBe("continuous");
    expect(toServo.structured).toBe(false); // pos[0] is a REAL
    expect(toServo.label).toContain("pos[0]");
    expect(into(byName("OpenF"), "goal").structured).toBe(true); // ARRAY 1 OF REAL
    expect(into(byName("Grasp"), "left").flow).toBe("continuous"); // Grasp's inputs are continuous
  });

  it("gives an action its function's events as out-ports, then error", () => {
    const grasp = PNP.body!.controlflow.nodes.find((n) => n.kind === "action" && n.instances.includes(byName("Grasp")))!;
    const ports = editor.store.view(cf).ports.get(id(cf, grasp.id))!;
    expect(ports.filter((p) => p.dir === "out").map((p) => p.name)).toEqual(["grasped", "missed", "error"]);
    expect(ports.find((p) => p.dir === "in")?.role).toBe("entry");
  });

  it("draws each control-flow node's out-ports from the server's table, in its order and roles", () => {
    const table = answer("PickAndPlace").ports.out_ports[cf]!;
    const drawn = (node: string) =>
      editor.store.view(cf).ports.get(id(cf, node))!.filter((p) => p.dir === "out").map((p) => [p.name, p.eventKind]);
    for (const n of PNP.body!.controlflow.nodes) {
      expect(drawn(n.id)).toEqual(table[n.id]!.map((p) => [p.name, p.role]));
    }
    // a library's part too: std.Grasp's, from the table that came with std
    const grasp = editor.implementationTab(editor.store.node(id(df, byName("Grasp")))!)!;
    editor.openTab(grasp);
    const part = editor.store.activePart()!;
    const std = answer("std").ports.out_ports[part.controlflow.id]!;
    const v = editor.store.view(part.controlflow.id);
    expect(v.nodes.length).toBeGreaterThan(2);
    for (const n of v.nodes.filter((r) => r.kind !== "path")) {
      const got = v.ports.get(n.id)!.filter((p) => p.dir === "out").map((p) => p.name);
      expect(got).toEqual(std[n.element]!.map((p) => p.name));
    }
  });

  it("a node whose out-ports the server does not know shows the ports its connections use", async () => {
    const grasp = PNP.body!.controlflow.nodes.find((n) => n.kind === "action" && n.instances.includes(byName("Grasp")))!;
    const used = PNP.body!.controlflow.connections.filter((c) => c.source.node === grasp.id).map((c) => c.source.port);
    api.doc = { ...structuredClone(PNP), doc: "not answered" }; // no table for it
    await editor.open("PickAndPlace");
    const ports = editor.store.view(cf).ports.get(id(cf, grasp.id))!;
    expect(ports.filter((p) => p.dir === "out").map((p) => p.name)).toEqual([...new Set(used)]);
  });

  it("keeps unchanged records identical after an answer", async () => {
    const before = editor.store.records.get(id(df, byName("MoveP1")));
    api.next.push({ doc: (d) => ({ ...d, doc: "changed" }) });
    await editor.rename(df, byName("OpenF"), "OpenF");
    expect(editor.store.records.get(id(df, byName("MoveP1")))).toBe(before);
  });
});

describe("validation while connecting", () => {
  const attempt = (a: string, ah: string, b: string, bh: string) =>
    editor.validate({ source: id(df, a), sourceHandle: ah, target: id(df, b), targetHandle: bh });
  it("refuses a constant to a device: one end must be an instance", () => {
    const v = attempt(PNP.body!.dataflow.nodes.find((n) => n.kind === "constant")!.id, "out:", byName("xAxis"), "in:pos");
    expect(v.ok).toBe(false);
    expect(v.reason).toMatch(/never connected directly/);
  });
  it("refuses a second source for an input", () => {
    const k = PNP.body!.dataflow.connections.find((c) => c.sinks.some((s) => s.node === byName("MoveP1")))!.source.node;
    const v = attempt(k, "out:", byName("OpenF"), "in:goal");
    expect(v.ok).toBe(false);
    expect(v.reason).toMatch(/already has a source/);
  });
  it("refuses different types and kinds", () => {
    const v = attempt(byName("touch"), "out:left", byName("MoveP1"), "in:goal");
    expect(v).toMatchObject({ ok: false });
    expect(v.reason).toMatch(/types differ: BOOLEAN/);
  });
  it("accepts an open array from a fixed one and refuses a taken out-port", () => {
    const k = PNP.body!.dataflow.nodes.filter((n) => n.kind === "constant")[0]!.id;
    // the constant already feeds OpenF.goal; MoveP2 … goal is taken too, so check types only
    expect(attempt(byName("Grasp"), "out:wrist", byName("xAxis"), "in:pos").ok).toBe(true);
    expect(k).toBeTruthy();
    const start = PNP.body!.controlflow.nodes.find((n) => n.kind === "start")!.id;
    const end = PNP.body!.controlflow.nodes.find((n) => n.kind === "terminal")!.id;
    const v = editor.validate({ source: id(cf, start), sourceHandle: "out:out", target: id(cf, end), targetHandle: "in" });
    expect(v.reason).toMatch(/already leads somewhere/);
  });
  it("the connecting tool keeps the reason while dragging and forgets it after", () => {
    const tool = selectTool(editor);
    tool.send({ type: "connect_start", node: id(df, byName("touch")), handle: "out:left" });
    expect(tool.current.id).toBe("connecting");
    expect(tool.send({ type: "connect_over", source: id(df, byName("touch")), sourceHandle: "out:left", target: id(df, byName("MoveP1")), targetHandle: "in:goal" })).toBe(false);
    expect(editor.store.session.connecting?.reason).toMatch(/types differ/);
    tool.send({ type: "connect_end" });
    expect(tool.current.id).toBe("idle");
    expect(editor.store.session.connecting).toBeNull();
  });
});

describe("commands send logical operations", () => {
  it("connect sends connect; a second sink joins the connection", async () => {
    const expr = { kind: "function" as const, ref: "std.Expr", library: "std", generic: true, label: "Expr", doc: "" };
    await editor.drop(expr, df, { x: 10.4, y: 20.6 });
    const ops = api.sent.at(-1)!.ops;
    expect(ops.map((o) => o.op)).toEqual(["add_instance", "set_box", "set_box"]);
    const ids = new IdPredictor(PNP);
    expect(ops[1]).toMatchObject({ element: ids.take("i"), box: { x: 10, y: 21 } });
    // its counterpart, the action, gets a place in the control flow: below the lowest node
    const cfBoxes = Object.values(PNP.layout[cf]!);
    const lowest = Math.max(...cfBoxes.map((b) => b.y));
    expect(ops[2]).toMatchObject({ op: "set_box", view: cf, element: ids.take("a") });
    expect((ops[2] as { box: { y: number } }).box.y).toBeGreaterThan(lowest);
    expect((ops[0] as { generic: { outputs: { formula: string }[] } }).generic.outputs[0]!.formula).toBe("x");

    await editor.connect({ source: id(df, byName("Grasp")), sourceHandle: "out:wrist", target: id(df, byName("yAxis")), targetHandle: "in:pos" });
    expect(api.sent.at(-1)!.ops[0]).toMatchObject({ op: "add_sink", sink: { node: byName("yAxis"), path: ["pos"] } });
  });

  it("a flow node dropped on the data-flow view is refused with the reason", async () => {
    await editor.drop(STANDARD_FLOW[0]!, df, { x: 0, y: 0 });
    expect(api.sent).toHaveLength(0);
    expect(editor.store.session.status?.text).toMatch(/control-flow view/);
    await editor.drop(STANDARD_FLOW[0]!, cf, { x: 5, y: 5 });
    expect(api.sent[0]!.ops[0]).toMatchObject({ op: "add_flow_node", node: { kind: "source" } });
  });

  it("delete sends remove_node, disconnect and disconnect_flow", async () => {
    const conn = PNP.body!.dataflow.connections[0]!;
    const flow = PNP.body!.controlflow.connections[0]!;
    editor.select([id(df, byName("Release")), `${id(df, conn.id)}#0`, `${id(cf, flow.id)}#0`]);
    await editor.deleteSelection();
    expect(api.sent[0]!.ops.map((o) => o.op).sort()).toEqual(["disconnect", "disconnect_flow", "remove_node"]);
  });

  it("insert variable sends insert_variable with the source's type", async () => {
    const c = PNP.body!.dataflow.connections.find((x) => x.source.node === byName("Grasp"))!;
    await editor.insertVariable(`${id(df, c.id)}#0`);
    expect(api.sent[0]!.ops[0]).toMatchObject({ op: "insert_variable", connection: c.id, type: "REAL" });
  });

  it("moving a node stores its box, one gesture", async () => {
    await editor.move(df, [{ element: byName("OpenF"), x: 1.2, y: 3.7 }]);
    expect(api.sent[0]!.ops).toEqual([{ op: "set_box", view: df, element: byName("OpenF"), box: { x: 1, y: 4, w: null, h: null } }]);
    expect(editor.history.labels().undo).toBe("move");
  });

  it("copy and paste a group: new names, predicted ids, connections and boxes", async () => {
    const k = PNP.body!.dataflow.connections.find((c) => c.sinks.some((s) => s.node === byName("OpenF")))!.source.node;
    editor.select([id(df, byName("OpenF")), id(df, k)]);
    expect(editor.copy(df)).toBe(true);
    await editor.paste(df);
    const ops = api.sent[0]!.ops;
    expect(ops.map((o) => o.op)).toEqual(["add_instance", "add_constant", "connect", "set_box", "set_box", "set_box"]);
    const ids = new IdPredictor(PNP);
    const inst = ids.take("i");
    const action = ids.take("a");
    const konst = ids.take("k");
    expect(ops[0]).toMatchObject({ name: "OpenF2", function: "std.Move" });
    expect(ops[2]).toMatchObject({ source: { node: konst }, sinks: [{ node: inst, path: ["goal"] }] });
    // the copy lands below the group, not on it; its action next to the original's
    const orig = PNP.layout[df]![byName("OpenF")]!;
    const copy = (ops[3] as { box: { x: number; y: number } }).box;
    expect(copy.y).toBeGreaterThanOrEqual(orig.y + 100);
    expect(ops[5]).toMatchObject({ op: "set_box", view: cf, element: action });
  });
});

describe("a large program's diagnostics", () => {
  const diagnostic: Diagnostic = { code: "T001", severity: "error", message: "a type error", ref: { document: "PickAndPlace", view: df, element: byName("OpenF") }, related: [] };

  it("pending ones are asked for and shown once the check answers", async () => {
    editor.store.setDiagnostics([]);
    api.checked = [diagnostic];
    api.next.push({ status: "pending" });
    const result = await editor.run("move", [{ op: "set_box", view: df, element: byName("OpenF"), box: { x: 1, y: 2 } }]);
    await new Promise((r) => setTimeout(r, 0));
    expect(api.checks).toContain(result!.revision);
    expect(editor.store.diagnostics).toEqual([diagnostic]);
  });

  it("on-request ones are not asked for, and the page says how to get them", async () => {
    api.checks = [];
    api.next.push({ status: "on_request" });
    await editor.run("move", [{ op: "set_box", view: df, element: byName("OpenF"), box: { x: 1, y: 2 } }]);
    expect(api.checks).toEqual([]);
    expect(editor.store.session.status?.text).toMatch(/on request/);
  });
});

describe("history", () => {
  it("undo sends the inverted diff, redo the diff again", async () => {
    const diff: Diff = { changes: [{ kind: "replace", path: ["body", "dataflow", "nodes", "i8", "name"], old: "OpenF", new: "Open" }] };
    api.next.push({ diff });
    await editor.rename(df, byName("OpenF"), "Open");
    expect(editor.history.labels().undo).toBe("rename to Open");
    await editor.undo();
    expect(api.sent[1]!.ops).toEqual([{ op: "apply_diff", diff: invert(diff) }]);
    expect(api.sent[1]!.base).toBe(2);
    expect(editor.history.labels()).toEqual({ undo: null, redo: "rename to Open" });
    await editor.redo();
    expect(api.sent[2]!.ops).toEqual([{ op: "apply_diff", diff }]);
    expect(editor.history.labels()).toEqual({ undo: "rename to Open", redo: null });
  });

  it("an undo that no longer applies drops the entry", async () => {
    await editor.rename(df, byName("OpenF"), "Open");
    api.reject = "diff_mismatch";
    await editor.undo();
    expect(editor.history.canUndo).toBe(false);
    expect(editor.store.session.status?.tone).toBe("error");
  });
});

describe("conflicts", () => {
  it("a stale write is rebased at once when no field clashes: the same operations on the new base", async () => {
    api.stale = true;
    await editor.rename(df, byName("OpenF"), "Open");
    await editor.idle();
    expect(api.sent).toHaveLength(2);
    expect(api.sent[1]).toEqual({ base: 2, ops: api.sent[0]!.ops });
    expect(editor.store.session.conflict).toBeNull();
    expect(editor.store.revision).toBe(3);
    expect(editor.history.labels().undo).toBe("rename to Open");
    expect(editor.store.session.status?.text).toMatch(/rebased on revision 2/);
  });

  it("a field both editors set is a question: keep theirs sends nothing, keep mine re-applies", async () => {
    // the other editor renamed OpenF to Theirs before our rename reached the server
    const theirs = structuredClone(PNP);
    (theirs.body!.dataflow.nodes.find((n) => n.id === byName("OpenF")) as { name: string }).name = "Theirs";
    api.doc = theirs;
    api.stale = true;
    await editor.rename(df, byName("OpenF"), "Mine");
    await editor.idle();
    const c = editor.store.session.conflict!;
    expect(c.clashes).toEqual([{ what: "name of Theirs", theirs: "Theirs", mine: "Mine" }]);
    expect(api.sent).toHaveLength(1);
    await editor.rename(df, byName("Grasp"), "G"); // refused while the question is open
    expect(api.sent).toHaveLength(1);
    await editor.resolveConflict(false); // keep theirs
    expect(api.sent).toHaveLength(1);
    expect(editor.store.revision).toBe(2);
    expect(editor.store.session.conflict).toBeNull();

    api.doc = structuredClone(PNP);
    (api.doc.body!.dataflow.nodes.find((n) => n.id === byName("OpenF")) as { name: string }).name = "Theirs2";
    api.stale = true;
    await editor.rename(df, byName("OpenF"), "Mine");
    await editor.idle();
    expect(editor.store.session.conflict?.clashes).toHaveLength(1);
    await editor.resolveConflict(true); // keep mine
    expect(api.sent.at(-1)!.ops).toEqual([{ op: "rename", view: df, element: byName("OpenF"), name: "Mine" }]);
  });
});

describe("tabs and reveal", () => {
  it("opens an instance's implementation from the library, read-only", () => {
    const rec = editor.store.node(id(df, byName("MoveP1")))!;
    const tab = editor.implementationTab(rec)!;
    expect(tab).toMatch(/^lib:std:function:/);
    editor.openTab(tab);
    expect(editor.store.session.activeTab).toBe(tab);
    const part = editor.store.activePart()!;
    expect(part.name).toBe("Move");
    expect(editor.store.view(part.dataflow.id).nodes.every((n) => n.readOnly)).toBe(true);
  });

  it("a diagnostic selects and reveals its element in the right tab", () => {
    editor.openTab(editor.implementationTab(editor.store.node(id(df, byName("MoveP1")))!)!);
    editor.reveal({ code: "C010", severity: "error", message: "x", ref: { document: "PickAndPlace", view: df, element: byName("OpenF") }, related: [] });
    expect(editor.store.session.activeTab).toBe("program");
    expect([...editor.store.session.selection]).toEqual([id(df, byName("OpenF"))]);
    expect(editor.store.session.reveal).toMatchObject({ view: df, element: byName("OpenF") });
  });
});

describe("auto-layout", () => {
  it("lays out a view with ELK, ports in fixed order, and stores the boxes as one gesture", async () => {
    const graph = elkGraph(editor.store, df);
    expect(graph.children![0]!.layoutOptions!["elk.portConstraints"]).toBe("FIXED_ORDER");
    const elk = new ELK();
    const result = (await elk.layout(graph as never)) as unknown as ElkNode;
    const positions = positionsOf(result, editor.store);
    expect(positions.size).toBe(PNP.body!.dataflow.nodes.length);
    await editor.applyLayout(df, positions);
    expect(api.sent[0]!.ops.every((o) => o.op === "set_box")).toBe(true);
    expect(editor.history.labels().undo).toBe("auto-layout");
    const cfGraph = elkGraph(editor.store, cf);
    const cfResult = (await elk.layout(cfGraph as never)) as unknown as ElkNode;
    expect(positionsOf(cfResult, editor.store).size).toBe(PNP.body!.controlflow.nodes.length);
  });
});
