// A gesture that met 409 (another editor's revision landed first) is rebased on the new
// revision: its logical operations are sent again. Only when it sets a field that the
// other editor changed too, since the gesture's base, is the user asked which value stays
// (never a silent last-writer-wins). docs/editor.md, "Live changes".
import type { Operation } from "../api/client";
import type { Document } from "./model";

export interface Clash {
  what: string; // "name of Grasp", "attribute channel of xAxis"
  theirs: string;
  mine: string;
}

type Obj = Record<string, unknown>;

/** The object with this id anywhere in the document (nodes, declarations, ports). */
function byId(doc: unknown, id: string): Obj | null {
  const stack: unknown[] = [doc];
  while (stack.length) {
    const v = stack.pop();
    if (Array.isArray(v)) stack.push(...v);
    else if (v && typeof v === "object") {
      const o = v as Obj;
      if (o.id === id) return o;
      for (const [k, x] of Object.entries(o)) if (k !== "layout") stack.push(x);
    }
  }
  return null;
}

const text = (v: unknown) => (v === undefined || v === null ? "(none)" : typeof v === "string" ? v : JSON.stringify(v));
const same = (a: unknown, b: unknown) => JSON.stringify(a ?? null) === JSON.stringify(b ?? null);

/** The fields a gesture's operations set: [element id, field path, the value set]. */
function fieldsSet(op: Operation): [string, string[], unknown][] {
  const o = op as unknown as Obj;
  switch (o.op) {
    case "rename":
      return [[String(o.element), ["name"], o.name]];
    case "set_attribute":
      return [[String(o.node), ["attributes", String(o.name)], o.value]];
    case "update_constant":
      return [
        ...(o.type !== undefined && o.type !== null ? [[String(o.node), ["type"], o.type] as [string, string[], unknown]] : []),
        ...("value" in o ? [[String(o.node), ["value"], o.value] as [string, string[], unknown]] : []),
      ];
    case "update_variable":
    case "update_flow_node":
      return Object.entries(o)
        .filter(([k]) => !["op", "view", "node"].includes(k))
        .map(([k, v]) => [String(o.node), [k], v] as [string, string[], unknown]);
    default:
      return [];
  }
}

const at = (o: Obj | null, path: string[]): unknown => path.reduce<unknown>((v, k) => (v && typeof v === "object" ? (v as Obj)[k] : undefined), o);

/** The fields this gesture sets that another editor changed between `base` and `latest`
 * to something else than this gesture sets them to. */
export function fieldClashes(base: Document, latest: Document, ops: readonly Operation[]): Clash[] {
  const out: Clash[] = [];
  for (const op of ops) {
    const o = op as unknown as Obj;
    if (o.op === "set_box") {
      // a position is a field too: both moved the same element
      const view = String(o.view);
      const el = String(o.element);
      const before = base.layout?.[view]?.[el];
      const now = latest.layout?.[view]?.[el];
      const mine = o.box as { x: number; y: number };
      if (now && !same(before, now) && (now.x !== mine.x || now.y !== mine.y)) {
        const named = byId(latest, el);
        const name = named && typeof named.name === "string" ? named.name : "an element";
        out.push({ what: `position of ${name}`, theirs: `(${now.x}, ${now.y})`, mine: `(${mine.x}, ${mine.y})` });
      }
      continue;
    }
    for (const [id, path, mine] of fieldsSet(op)) {
      const before = at(byId(base, id), path);
      const now = at(byId(latest, id), path);
      if (!same(before, now) && !same(now, mine)) {
        const el = byId(latest, id) ?? byId(base, id);
        const name = el && typeof el.name === "string" ? el.name : el && "value" in el ? `constant ${text(el.value)}` : String(el?.kind ?? "element");
        const field = path[0] === "attributes" ? `attribute ${path[1]}` : path.join(".");
        out.push({ what: `${field} of ${name}`, theirs: text(now), mine: text(mine) });
      }
    }
  }
  return out;
}
