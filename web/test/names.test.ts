// Elements by name (engine/names.ts) on the reference program: what diagnostics, errors
// and run outcomes show instead of ids.
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import { describe, expect, it } from "vitest";
import { parseRef, refName, refTextName, runElementName } from "../src/engine/names";
import type { Document } from "../src/engine/model";
import { Workspace } from "../src/engine/workspace";

const root = resolve(__dirname, "../..");
const load = (p: string) => JSON.parse(readFileSync(resolve(root, p), "utf-8")) as Document;
const PNP = load("examples/pick_and_place.json");
const ws = new Workspace(PNP, new Map([["std", load("blocks/stdlib/std.json")]]));
const part = ws.part("program")!;
const df = part.dataflow;
const cf = part.controlflow;
const id = (name: string) => df.nodes.find((n) => "name" in n && n.name === name)!.id;

describe("names instead of ids", () => {
  it("an instance's port, a connection, an action", () => {
    const ref = { document: "PickAndPlace", view: df.id, element: id("MoveP1"), port: "goal" };
    expect(refName(ws, ref as never)).toBe("MoveP1.goal");
    const conn = df.connections.find((c) => c.source.node === id("MoveP1") && c.source.path?.[1] === 0)!;
    expect(refName(ws, { document: "PickAndPlace", view: df.id, element: conn.id, port: null } as never)).toBe(
      "connection MoveP1.pos[0] → xAxis.pos",
    );
    const action = cf.nodes.find((n) => n.kind === "action" && n.instances.includes(id("Grasp")))!;
    expect(refName(ws, { document: "PickAndPlace", view: cf.id, element: action.id, port: null } as never)).toBe("Grasp");
    expect(runElementName(ws, `PickAndPlace:${action.id}.missed`)).toBe("PickAndPlace: Grasp ▸ missed");
  });

  it("server references in error texts", () => {
    const text = `PickAndPlace/${df.id}:${id("MoveP2")}.goal`;
    expect(parseRef(text)).toEqual({ document: "PickAndPlace", view: df.id, element: id("MoveP2"), port: "goal" });
    expect(refTextName(ws, text)).toBe("MoveP2.goal");
    expect(refTextName(ws, "mapping")).toBe("mapping");
  });
});
