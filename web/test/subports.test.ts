// Structured connections by gestures (docs/language.md §7.4): a Move's `pos` (an open
// array, two long once its goal is fed) dropped on a Servo's `pos` (REAL) offers pos[0]
// and pos[1]; picking one sends the element connection. A REAL dropped on an array input
// offers its free elements (compression). The lengths of the open arrays are the server's
// (the ports table it answers with each document, ./server.ts): the documents whose
// lengths matter are the ones it answered, built by tests/test_web_fixtures.py.
import { describe, expect, it } from "vitest";
import type { Api, Operation } from "../src/api/client";
import { Editor } from "../src/engine/editor";
import type { Document } from "../src/engine/model";
import { answer, portsOf } from "./server";

const STD = answer("std").document;
const PNP = answer("PickAndPlace").document;

function api(doc: Document, sent: Operation[][]): Api {
  let revision = 1;
  return {
    listPrograms: async () => [],
    createProgram: async () => { throw new Error("no"); },
    getDocument: async (kind, name) => {
      const document = kind === "library" ? STD : doc;
      return { kind, name, revision, latest_revision: revision, document, ports: portsOf(document) } as never;
    },
    listRevisions: async () => [],
    applyOperations: async (_k, _n, body) => {
      sent.push(body.operations as Operation[]);
      revision++;
      return { name: "P", kind: "program", revision, document: doc, ports: portsOf(doc), diagnostics: [], diff: { changes: [] }, created: [] } as never;
    },
    restoreRevision: async () => { throw new Error("no"); },
    importDocument: async () => { throw new Error("no"); },
    check: async (_k, name) => ({ name, kind: "program", revision, errors: 0, warnings: 0, diagnostics: [] }) as never,
  };
}

const byName = (doc: Document, name: string) => doc.body!.dataflow.nodes.find((n) => "name" in n && n.name === name)!.id;

describe("sub-port picker", () => {
  it("expansion: Move.pos onto Servo.pos asks for pos[0] or pos[1]", async () => {
    // PickAndPlace without the connections into xAxis
    const { document: doc, ports } = answer("SubportExpansion");
    const mp1 = byName(doc, "MoveP1");
    const x = byName(doc, "xAxis");
    expect(ports.open_lengths.df1?.[mp1]).toBe(2); // as the server infers it from the goal
    const sent: Operation[][] = [];
    const editor = new Editor(api(doc, sent));
    await editor.open("P");
    const attempt = { source: `df1/${mp1}`, sourceHandle: "out:pos", target: `df1/${x}`, targetHandle: "in:pos" };
    expect(editor.validate(attempt).choices?.map((c) => c.label)).toEqual(["pos[0]", "pos[1]"]);
    await editor.connect(attempt);
    expect(sent).toHaveLength(0);
    expect(editor.store.session.subport?.choices.map((c) => c.label)).toEqual(["pos[0]", "pos[1]"]);
    await editor.pickSubPort(editor.store.session.subport!.choices[0]!);
    expect(editor.store.session.subport).toBeNull();
    expect(sent[0]![0]).toMatchObject({ op: "connect", source: { node: mp1, path: ["pos", 0] }, sinks: [{ node: x, path: ["pos"] }] });
  });

  it("compression: a REAL output onto an array input offers its free elements", async () => {
    // MoveP2's goal loses its constant and has a length of 2 set in the inspector; a REAL
    // element of MoveP1.pos fills goal[0]: goal[1] is what is left to offer.
    const { document: doc } = answer("SubportCompression");
    const mp2 = byName(doc, "MoveP2");
    const mp1 = byName(doc, "MoveP1");
    const sent: Operation[][] = [];
    const editor = new Editor(api(doc, sent));
    await editor.open("P");
    const attempt = { source: `df1/${mp1}`, sourceHandle: "out:pos", target: `df1/${mp2}`, targetHandle: "in:goal" };
    // the whole pos fits the whole goal type (no offer), but goal is already fed element
    // by element; a REAL source (a constant made REAL) is offered the free element
    expect(editor.validate(attempt).choices).toBeUndefined();
    const real = answer("SubportCompressionReal").document; // the first constant made REAL
    const k = real.body!.dataflow.nodes.find((n) => n.kind === "constant")!;
    expect(k).toMatchObject({ type: "REAL", value: 0.5 });
    const e2 = new Editor(api(real, sent));
    await e2.open("P");
    const v = e2.validate({ source: `df1/${k.id}`, sourceHandle: "out:", target: `df1/${mp2}`, targetHandle: "in:goal" });
    expect(v.choices?.map((c) => c.label)).toEqual(["goal[1]"]);
    await e2.connect({ source: `df1/${k.id}`, sourceHandle: "out:", target: `df1/${mp2}`, targetHandle: "in:goal" });
    // the constant already feeds another input: the element joins its connection
    expect(sent.at(-1)![0]).toMatchObject({ op: "add_sink", sink: { node: mp2, path: ["goal", 1] } });
  });
});

describe("expand and compress", () => {
  it("a structured connection expands into one per element, and compresses back", async () => {
    const doc = structuredClone(PNP);
    const mp1 = byName(doc, "MoveP1");
    const conn = doc.body!.dataflow.connections.find((c) => c.sinks.some((k) => k.node === mp1 && k.path?.[0] === "goal"))!;
    const sent: Operation[][] = [];
    const editor = new Editor(api(doc, sent));
    await editor.open("P");
    await editor.expand(`df1/${conn.id}#0`);
    const ops = sent[0]!;
    expect(ops[0]).toMatchObject({ op: "disconnect", connection: conn.id });
    expect(ops.slice(1)).toMatchObject([
      { op: "connect", source: { node: conn.source.node, path: [0] }, sinks: [{ node: mp1, path: ["goal", 0] }] },
      { op: "connect", source: { node: conn.source.node, path: [1] }, sinks: [{ node: mp1, path: ["goal", 1] }] },
    ]);

    // the expanded form, as the server stored and answered it (with the types of its
    // texts: which elements there are is the server's), compresses back to the whole
    const expanded = answer("SubportExpanded").document;
    expect(expanded.body!.dataflow.connections.filter((c) => c.id === "e0" || c.id === "e1")).toMatchObject([
      { source: { node: conn.source.node, path: [0] }, sinks: [{ node: mp1, path: ["goal", 0] }] },
      { source: { node: conn.source.node, path: [1] }, sinks: [{ node: mp1, path: ["goal", 1] }] },
    ]);
    const sent2: Operation[][] = [];
    const e2 = new Editor(api(expanded, sent2));
    await e2.open("P");
    await e2.compress("df1/e1#0");
    expect(sent2[0]).toMatchObject([
      { op: "disconnect", connection: "e0" },
      { op: "disconnect", connection: "e1" },
      { op: "connect", source: { node: conn.source.node, path: [] }, sinks: [{ node: mp1, path: ["goal"] }] },
    ]);
  });
});
