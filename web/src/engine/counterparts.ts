// Counterparts: the elements of one view that stand, in the other view of the same part,
// for a selected or hovered element (docs/editor.md, "The two views linked").
//   data flow → control flow: an instance runs in the actions that list it; a device,
//     variable, constant or interface port is used by the actions of the instances it is
//     connected to; a connection by the actions of the instances at its ends.
//   control flow → data flow: an action runs its instances.
// Pure: a function of the part's document; ids are node record ids (`view/element`).
import type { Part } from "./workspace";

const elementOf = (recordId: string) => recordId.slice(recordId.indexOf("/") + 1);

/** The data-flow instances a data-flow element is connected to (itself for an instance). */
function instancesOf(part: Part, element: string): Set<string> {
  const df = part.dataflow;
  const kind = new Map(df.nodes.map((n) => [n.id, n.kind]));
  const out = new Set<string>();
  if (kind.get(element) === "instance") out.add(element);
  else {
    for (const c of df.connections) {
      const ends = [c.source.node, ...c.sinks.map((s) => s.node)];
      if (!ends.includes(element)) continue;
      for (const e of ends) if (kind.get(e) === "instance") out.add(e);
    }
  }
  return out;
}

/** The actions of the control flow that run any of `instances`. */
function actionsRunning(part: Part, instances: Set<string>): string[] {
  const cf = part.controlflow;
  return cf.nodes
    .filter((n) => n.kind === "action" && n.instances.some((i) => instances.has(i)))
    .map((n) => `${cf.id}/${n.id}`);
}

/**
 * The counterparts in the other view of one selected record: a node record id
 * (`view/element`) or a data-flow edge (`view/connection#sink`). Empty when the element
 * has none (a start node, a constant no instance reads).
 */
export function counterparts(part: Part, recordId: string): string[] {
  const [view] = recordId.split("/", 1);
  const element = elementOf(recordId);
  if (view === part.dataflow.id) {
    const [connection, sink] = element.split("#");
    const conn = sink !== undefined ? part.dataflow.connections.find((c) => c.id === connection) : undefined;
    if (conn) {
      const k = Number(sink);
      const ends = [conn.source.node, conn.sinks[k]?.node ?? ""];
      const kind = new Map(part.dataflow.nodes.map((n) => [n.id, n.kind]));
      return actionsRunning(part, new Set(ends.filter((e) => kind.get(e) === "instance")));
    }
    if (!part.dataflow.nodes.some((n) => n.id === element)) return [];
    return actionsRunning(part, instancesOf(part, element));
  }
  if (view === part.controlflow.id) {
    const node = part.controlflow.nodes.find((n) => n.id === element);
    if (node?.kind !== "action") return [];
    return node.instances.map((i) => `${part.dataflow.id}/${i}`);
  }
  return [];
}

/** The counterparts of a whole selection (and of a hovered element), as one set. */
export function counterpartsOf(part: Part | null, ids: Iterable<string>): Set<string> {
  const out = new Set<string>();
  if (!part) return out;
  for (const id of ids) for (const c of counterparts(part, id)) out.add(c);
  return out;
}
