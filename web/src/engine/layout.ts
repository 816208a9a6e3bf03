// Auto-layout of one view with ELK (layered, ports in fixed order). The graph is built
// from the records; the ELK instance is injected (a worker in the browser, the bundled
// engine in tests), so the engine stays free of the DOM.
import type { Point } from "./editor";
import type { Store } from "./store";

export interface ElkNode {
  id: string;
  width?: number;
  height?: number;
  x?: number;
  y?: number;
  layoutOptions?: Record<string, string>;
  ports?: { id: string; width: number; height: number; layoutOptions: Record<string, string> }[];
  children?: ElkNode[];
  edges?: { id: string; sources: string[]; targets: string[] }[];
}

export interface ElkLike {
  layout(graph: ElkNode): Promise<ElkNode>;
}

/** The ELK graph of a view: nodes with their ports (fixed order, inputs west/north,
 * outputs east/south), parallel blocks as nested graphs of their paths. */
export function elkGraph(store: Store, view: string): ElkNode {
  const v = store.view(view);
  const control = v.nodes[0]?.viewKind === "controlflow";
  const direction = control ? "DOWN" : "RIGHT";
  const inSide = control ? "NORTH" : "WEST";
  const outSide = control ? "SOUTH" : "EAST";
  const elk = (id: string) => {
    const n = store.node(id)!;
    const ports = (v.ports.get(id) ?? []).map((p) => {
      const side = p.dir === "in" ? inSide : outSide;
      // The index runs clockwise: on WEST and SOUTH a higher index sits higher/further left.
      const count = (v.ports.get(id) ?? []).filter((q) => q.dir === p.dir).length;
      const index = side === "WEST" || side === "SOUTH" ? count - 1 - p.index : p.index;
      return { id: p.id, width: 8, height: 8, layoutOptions: { "elk.port.side": side, "elk.port.index": String(index) } };
    });
    const node: ElkNode = {
      id,
      width: n.width,
      height: n.height,
      layoutOptions: { "elk.portConstraints": "FIXED_ORDER" },
      ports,
    };
    return node;
  };
  const scopeOf = new Map<string, string | null>();
  for (const n of v.nodes) if (n.kind !== "path") scopeOf.set(n.id, n.scope ? `${view}/${n.scope}` : null);
  const containers = new Map<string | null, ElkNode>();
  const root: ElkNode = {
    id: "root",
    layoutOptions: {
      "elk.algorithm": "layered",
      "elk.direction": direction,
      "elk.edgeRouting": "ORTHOGONAL",
      "elk.spacing.nodeNode": "40",
      "elk.layered.spacing.nodeNodeBetweenLayers": "60",
    },
    children: [],
    edges: [],
  };
  containers.set(null, root);
  // Parallel blocks hold their paths, each a graph of its own.
  const build = (scope: string | null, into: ElkNode) => {
    for (const n of v.nodes) {
      if (n.kind === "path" || (scopeOf.get(n.id) ?? null) !== scope) continue;
      const e = elk(n.id);
      if (n.kind === "parallel") {
        e.width = undefined;
        e.height = undefined;
        e.layoutOptions = { ...e.layoutOptions, "elk.algorithm": "layered", "elk.direction": "RIGHT", "elk.padding": "[top=40,left=12,bottom=12,right=12]" };
        e.children = [];
        for (const path of v.nodes.filter((p) => p.kind === "path" && p.parent === n.id)) {
          const lane: ElkNode = {
            id: path.id,
            layoutOptions: { "elk.algorithm": "layered", "elk.direction": direction, "elk.padding": "[top=28,left=12,bottom=12,right=12]" },
            children: [],
            edges: [],
          };
          containers.set(path.id, lane);
          build(path.id, lane);
          e.children.push(lane);
        }
      }
      into.children!.push(e);
    }
  };
  build(null, root);
  for (const c of v.connections) {
    c.sinks.forEach((s, k) => {
      const container = containers.get(scopeOf.get(c.source.node) ?? null) ?? root;
      container.edges!.push({ id: `${c.id}#${k}`, sources: [`${c.source.node}/${c.source.handle}`], targets: [`${s.node}/${s.handle}`] });
    });
  }
  return root;
}

/** Absolute positions of the laid-out nodes, by element id (paths and blocks are
 * derived from what they hold, so only the leaves and blocks' own boxes are kept). */
export function positionsOf(result: ElkNode, store: Store, offset: Point = { x: 40, y: 40 }): Map<string, Point> {
  const out = new Map<string, Point>();
  const walk = (n: ElkNode, ox: number, oy: number) => {
    for (const c of n.children ?? []) {
      const x = ox + (c.x ?? 0);
      const y = oy + (c.y ?? 0);
      const rec = store.node(c.id);
      if (rec && rec.kind !== "path") out.set(rec.element, { x, y });
      walk(c, x, y);
    }
  };
  walk(result, offset.x, offset.y);
  return out;
}
