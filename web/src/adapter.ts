// The one adapter between the engine's records and React Flow: records of a
// view become React Flow nodes and edges. Unchanged records give the identical node and
// edge objects as before, so React Flow re-processes only what changed.
import { Position, type Edge, type Node } from "@xyflow/react";
import type { Diagnostic } from "./api/client";
import { HEADER, ROW } from "./engine/derive";
import type { ConnectionRecord, LayoutRecord, NodeRecord, PortRecord } from "./engine/records";
import type { Store } from "./engine/store";

export interface NodeData extends Record<string, unknown> {
  record: NodeRecord;
  ports: PortRecord[];
  diagnostics: Diagnostic[];
}

export interface EdgeData extends Record<string, unknown> {
  record: ConnectionRecord;
  sink: number;
  diagnostics: Diagnostic[];
}

export type FlowNode = Node<NodeData>;
export type FlowEdge = Edge<EdgeData>;

const NODE_TYPE: Record<string, string> = {
  instance: "block", device: "block", variable: "value", constant: "value", port: "value",
  path: "lane", parallel: "parallel",
};

function sameList<T>(a: readonly T[], b: readonly T[]): boolean {
  return a.length === b.length && a.every((x, i) => x === b[i]);
}

function sameDiagnostics(a: readonly Diagnostic[], b: readonly Diagnostic[]): boolean {
  return a.length === b.length && a.every((x, i) => x.code === b[i]!.code && x.message === b[i]!.message && x.ref.port === b[i]!.ref.port);
}

// Handle geometry, as ui/nodes.tsx and ui/styles.css draw it. React Flow renders (and
// measures) every node it has no handle bounds for, even with onlyRenderVisibleElements,
// so a large view would first mount all of its blocks; giving each node its handles and
// size up front lets it draw only what is on screen. Nodes on screen are still measured;
// these figures only have to agree with the CSS (sizes: .react-flow__handle.port…,
// box-sizing border-box; the handles sit in the padding box of `.node`).
const BORDER: Record<string, number> = { block: 1.5, value: 1.5, flow: 1.5, parallel: 2, lane: 1 };
const TERMINAL_BORDER = 3;

/** The vertical centre of a block's port row, from the top of its padding box. */
export const portTop = (index: number) => HEADER + index * ROW + ROW / 2;
/** The horizontal centre of the i-th of n event handles, as a fraction of the width. */
export const eventLeft = (i: number, n: number) => (i + 0.5) / n;

function handleSize(p: PortRecord | null): [number, number] {
  if (!p || p.role === "entry") return [12, 6];
  if (p.role === "event") return [10, 8];
  return p.structured ? [10, 10] : [9, 9];
}

/** The handles of one node, relative to the node, as React Flow would measure them. */
export function handlesOf(type: string, rec: NodeRecord, ports: readonly PortRecord[]): NonNullable<Node["handles"]> {
  const b = rec.kind === "terminal" ? TERMINAL_BORDER : (BORDER[type] ?? 1.5);
  const W = rec.width;
  const H = rec.height;
  const side = (p: PortRecord, position: Position, cx: number, cy: number) => {
    const [w, h] = handleSize(p);
    return { id: p.handle, type: p.dir === "in" ? ("target" as const) : ("source" as const), position, x: cx - w / 2, y: cy - h / 2, width: w, height: h };
  };
  if (type === "lane") return [];
  if (type === "block" || type === "value") {
    // Inputs centred on the left border, outputs on the right one.
    return ports.map((p) => {
      const cy = type === "block" ? b + portTop(p.index) : H / 2;
      return p.dir === "in" ? side(p, Position.Left, b, cy) : side(p, Position.Right, W - b, cy);
    });
  }
  // Control flow: the entry centred on the top border, the events spread along the bottom.
  const outs = ports.filter((p) => p.dir === "out");
  // (A parallel block always draws its entry; other nodes only when they have one.)
  const out: NonNullable<Node["handles"]> = [];
  if (type === "parallel" || ports.some((p) => p.dir === "in")) {
    const [w, h] = handleSize(null);
    out.push({ id: "in", type: "target", position: Position.Top, x: W / 2 - w / 2, y: b - h / 2, width: w, height: h });
  }
  outs.forEach((p, i) => out.push(side(p, Position.Bottom, b + eventLeft(i, outs.length) * (W - 2 * b), H - b)));
  return out;
}

/** Remembers the last objects handed to React Flow for one view. */
export class ViewAdapter {
  private nodes = new Map<string, FlowNode>();
  private edges = new Map<string, FlowEdge>();
  private lastNodes: FlowNode[] = [];
  private lastEdges: FlowEdge[] = [];

  constructor(readonly view: string) {}

  flowNodes(store: Store): FlowNode[] {
    const v = store.view(this.view);
    const sel = store.session.selection;
    const linked = store.linked();
    const out: FlowNode[] = [];
    const next = new Map<string, FlowNode>();
    for (const rec of v.nodes) {
      const box = v.layout.get(rec.element) as LayoutRecord | undefined;
      const ports = v.ports.get(rec.id) ?? [];
      const diagnostics = store.diagnosticsOf(this.view, rec.element);
      const selected = sel.has(rec.id);
      const old = this.nodes.get(rec.id);
      const x = box?.x ?? 0;
      const y = box?.y ?? 0;
      const lit = linked.has(rec.id);
      const cls = [diagnostics.length ? `has-${diagnostics.some((d) => d.severity === "error") ? "error" : "warning"}` : "", lit ? "counterpart" : ""].filter(Boolean).join(" ") || undefined;
      let node: FlowNode;
      if (
        old &&
        old.data.record === rec &&
        old.position.x === x &&
        old.position.y === y &&
        !!old.selected === selected &&
        old.className === cls &&
        sameList(old.data.ports, ports) &&
        sameDiagnostics(old.data.diagnostics, diagnostics)
      ) {
        node = old;
      } else {
        const background = rec.kind === "path" || rec.kind === "parallel";
        const type = NODE_TYPE[rec.kind] ?? "flow";
        node = {
          id: rec.id,
          type,
          position: { x, y },
          data: { record: rec, ports: old && sameList(old.data.ports, ports) ? old.data.ports : ports, diagnostics },
          width: rec.width,
          height: rec.height,
          // Measured by construction (the CSS draws a node at exactly this size): React
          // Flow's fitView counts only nodes with a measured size, and a node object made
          // anew after an edit would otherwise count as unmeasured until it resizes.
          measured: { width: rec.width, height: rec.height },
          handles: handlesOf(type, rec, ports),
          selected,
          draggable: !rec.readOnly && rec.kind !== "path",
          selectable: true,
          connectable: !rec.readOnly,
          zIndex: background ? (rec.kind === "path" ? -1 : -2) : 0,
          className: cls,
        };
      }
      next.set(rec.id, node);
      out.push(node);
    }
    this.nodes = next;
    if (sameList(out, this.lastNodes)) return this.lastNodes;
    this.lastNodes = out;
    return out;
  }

  flowEdges(store: Store): FlowEdge[] {
    const v = store.view(this.view);
    const sel = store.session.selection;
    const out: FlowEdge[] = [];
    const next = new Map<string, FlowEdge>();
    for (const rec of v.connections) {
      const diagnostics = store.diagnosticsOf(this.view, rec.element);
      rec.sinks.forEach((sink, k) => {
        const id = `${rec.id}#${k}`;
        const selected = sel.has(id);
        const old = this.edges.get(id);
        let edge: FlowEdge;
        if (old && old.data!.record === rec && !!old.selected === selected && sameDiagnostics(old.data!.diagnostics, diagnostics)) {
          edge = old;
        } else {
          edge = {
            id,
            type: rec.control ? "control" : "data",
            source: rec.source.node,
            sourceHandle: rec.source.handle,
            target: sink.node,
            targetHandle: sink.handle,
            selected,
            data: { record: rec, sink: k, diagnostics },
            className: diagnostics.length ? "has-error" : undefined,
          };
        }
        next.set(id, edge);
        out.push(edge);
      });
    }
    this.edges = next;
    if (sameList(out, this.lastEdges)) return this.lastEdges;
    this.lastEdges = out;
    return out;
  }
}

/** The node record id and handle of a React Flow connection end. */
export const recordOf = (node: FlowNode | Node) => (node.data as NodeData).record;
