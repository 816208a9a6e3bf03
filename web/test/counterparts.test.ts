// The two views linked (engine/counterparts.ts) on the reference program: every
// data-flow instance lights exactly the actions that run it, every action its instances,
// devices and values the actions of the instances they are wired to.
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import { describe, expect, it } from "vitest";
import { counterparts, counterpartsOf } from "../src/engine/counterparts";
import type { Document } from "../src/engine/model";
import { Workspace } from "../src/engine/workspace";

const root = resolve(__dirname, "../..");
const load = (p: string) => JSON.parse(readFileSync(resolve(root, p), "utf-8")) as Document;
const PNP = load("examples/pick_and_place.json");
const STD = load("blocks/stdlib/std.json");

const part = new Workspace(PNP, new Map([["std", STD]])).part("program")!;
const df = part.dataflow;
const cf = part.controlflow;
const byName = (name: string) => df.nodes.find((n) => "name" in n && n.name === name)!;
const actionOf = (instance: string) => cf.nodes.find((n) => n.kind === "action" && n.instances.includes(instance))!;

describe("counterparts", () => {
  it("an instance lights the actions that run it, and an action its instances", () => {
    for (const n of df.nodes.filter((x) => x.kind === "instance")) {
      const actions = cf.nodes.filter((a) => a.kind === "action" && a.instances.includes(n.id)).map((a) => `${cf.id}/${a.id}`);
      expect(actions.length).toBeGreaterThan(0);
      expect(counterparts(part, `${df.id}/${n.id}`)).toEqual(actions);
    }
    for (const a of cf.nodes) {
      const got = counterparts(part, `${cf.id}/${a.id}`);
      expect(got).toEqual(a.kind === "action" ? a.instances.map((i) => `${df.id}/${i}`) : []);
    }
  });

  it("a device lights the actions of the instances wired to it", () => {
    const x = byName("xAxis");
    const got = counterparts(part, `${df.id}/${x.id}`);
    const move = actionOf(byName("MoveP1").id);
    expect(got).toContain(`${cf.id}/${move.id}`);
    expect(got.every((id) => id.startsWith(`${cf.id}/`))).toBe(true);
  });

  it("a connection lights the actions at its ends; a selection is the union", () => {
    const mp1 = byName("MoveP1");
    const conn = df.connections.find((c) => c.source.node === mp1.id)!;
    expect(counterparts(part, `${df.id}/${conn.id}#0`)).toContain(`${cf.id}/${actionOf(mp1.id).id}`);
    const both = counterpartsOf(part, [`${df.id}/${mp1.id}`, `${df.id}/${byName("Grasp").id}`]);
    expect(both).toEqual(new Set([`${cf.id}/${actionOf(mp1.id).id}`, `${cf.id}/${actionOf(byName("Grasp").id).id}`]));
  });
});
