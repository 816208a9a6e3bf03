// Types in the editor come from the server's table (docs/api.md, "Types";
// blocks/_check/_typetable.py): what a port's type text means, whether it is structured,
// what lies below it and what it may be connected to. These tests read the tables the
// server answered (./server.ts, fixtures/answers.json) and show that the editor follows
// them, including where a table says what no rule of the editor's own would.
import { describe, expect, it } from "vitest";
import type { Api, DocumentPorts } from "../src/api/client";
import { Editor } from "../src/engine/editor";
import type { Document } from "../src/engine/model";
import { isStructured, typeAtPath, typeOf, typesMatch } from "../src/engine/workspace";
import { answer, portsOf } from "./server";

const STD = answer("std").document;
const PNP = answer("PickAndPlace");

/** An API answering `doc` (with `ports`, else the server's table for it) and std. */
function api(doc: Document, ports?: DocumentPorts): Api {
  return {
    listPrograms: async () => [],
    createProgram: async () => { throw new Error("no"); },
    getDocument: async (kind, name) => {
      const document = kind === "library" ? STD : doc;
      const table = kind === "library" ? portsOf(STD) : (ports ?? portsOf(doc));
      return { kind, name, revision: 1, latest_revision: 1, document, ports: table } as never;
    },
    listRevisions: async () => [],
    applyOperations: async () => { throw new Error("no"); },
    restoreRevision: async () => { throw new Error("no"); },
    importDocument: async () => { throw new Error("no"); },
    check: async (_k, name) => ({ name, kind: "program", revision: 1, errors: 0, warnings: 0, diagnostics: [] }) as never,
  };
}

async function opened(doc: Document, ports?: DocumentPorts): Promise<Editor> {
  const editor = new Editor(api(doc, ports));
  await editor.open("P");
  return editor;
}

const byName = (doc: Document, name: string) => doc.body!.dataflow.nodes.find((n) => "name" in n && n.name === name)!.id;

describe("types from the server's table", () => {
  it("gives every typed port the key of its text, read where the text is written", async () => {
    const editor = await opened(PNP.document);
    const ports = [...editor.store.records.values()].filter((r) => r.typeName === "port" && r.type !== null);
    expect(ports.length).toBeGreaterThan(10);
    for (const p of ports) expect(p.typeName === "port" && p.typeKey).toBeTruthy(); // the table is complete here
    // Move's goal is std's `ARRAY OF REAL`, a text the program itself never writes
    const goal = editor.store.port(`df1/${byName(PNP.document, "MoveP1")}`, "in:goal")!;
    expect(PNP.ports.types.texts[""]?.["ARRAY OF REAL"]).toBeUndefined();
    expect(PNP.ports.types.texts.std?.["ARRAY OF REAL"]).toBe("ARRAY OF REAL");
    expect(goal).toMatchObject({ type: "ARRAY OF REAL", typeKey: "ARRAY OF REAL", structured: true });
    const ws = editor.store.ws!;
    const std = ws.libraries.get("std")!;
    expect(typeOf(ws, PNP.document, "ARRAY OF REAL", std)).toBe("ARRAY OF REAL");
    expect(typeAtPath(ws, PNP.document, "ARRAY OF REAL", [0])).toBe("REAL");
    expect(typeAtPath(ws, PNP.document, "ARRAY OF REAL", ["x"])).toBeNull();
    expect(isStructured(ws, PNP.document, "REAL")).toBe(false);
  });

  it("matches exactly as the table says, for every pair of its keys", async () => {
    const editor = await opened(PNP.document);
    const ws = editor.store.ws!;
    const table = PNP.ports.types.types;
    const keys = Object.keys(table);
    expect(keys).toContain("ARRAY 2 OF REAL");
    for (const a of keys) {
      for (const b of keys) {
        expect(typesMatch(ws, PNP.document, a, b)).toBe(a === b || (table[a]!.into ?? []).includes(b));
      }
    }
    expect(typesMatch(ws, PNP.document, "ARRAY 2 OF REAL", "ARRAY OF REAL")).toBe(true); // open: any length
    expect(typesMatch(ws, PNP.document, "ARRAY 2 OF REAL", "ARRAY 1 OF REAL")).toBe(false);
    expect(typesMatch(ws, PNP.document, "BOOLEAN", "REAL")).toBe(false);
  });

  it("refuses what the table refuses, even where the types look alike", async () => {
    // The table, changed: a fixed array no longer flows into std's open one. The editor
    // has no rule of its own to overrule it.
    const doc = PNP.document;
    const k = doc.body!.dataflow.nodes.find((n) => n.kind === "constant" && n.type === "ARRAY 2 OF REAL")!;
    const ports: DocumentPorts = structuredClone(PNP.ports);
    ports.types.types["ARRAY 2 OF REAL"]!.into = [];
    ports.types.types["ARRAY OF REAL"]!.into = ports.types.types["ARRAY OF REAL"]!.into!.filter((x) => x !== "ARRAY 2 OF REAL");
    const attempt = { source: `df1/${k.id}`, sourceHandle: "out:", target: `df1/${byName(doc, "MoveP2")}`, targetHandle: "in:goal" };
    const asAnswered = await opened(doc);
    expect(asAnswered.validate(attempt).reason ?? "").not.toMatch(/types differ/);
    const changed = await opened(doc, ports);
    expect(changed.validate(attempt)).toMatchObject({ ok: false });
    expect(changed.validate(attempt).reason).toMatch(/types differ: ARRAY 2 OF REAL does not flow into ARRAY OF REAL/);
  });

  it("a text the table does not hold yet is unknown: not structured, refused by nothing", async () => {
    // A constant's type just typed (ARRAY 9 OF REAL), before the server answered with it.
    const doc = structuredClone(PNP.document);
    const k = doc.body!.dataflow.nodes.find((n) => n.kind === "constant" && n.type === "ARRAY 2 OF REAL")!;
    if (k.kind === "constant") k.type = "ARRAY 9 OF REAL";
    const editor = await opened(doc, PNP.ports);
    const out = editor.store.port(`df1/${k.id}`, "out:")!;
    expect(out).toMatchObject({ type: "ARRAY 9 OF REAL", typeKey: null, structured: false });
    const v = editor.validate({ source: `df1/${k.id}`, sourceHandle: "out:", target: `df1/${byName(doc, "xAxis")}`, targetHandle: "in:pos" });
    expect(v.reason ?? "").not.toMatch(/types differ/);
    expect(v.choices).toBeUndefined(); // no elements offered: the server has not said there are any
  });
});
