// The one adapter between the engine's records and React Flow (STYLE 11): records of a
// view become React Flow nodes and edges. Unchanged records give the identical node and
// edge objects as before, so React Flow re-processes only what changed.
import type { Edge, Node } from "@xyflow/react";
import type { Diagnostic } from "./api/client";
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
      let node: FlowNode;
      if (
        old &&
        old.data.record === rec &&
        old.position.x === x &&
        old.position.y === y &&
        !!old.selected === selected &&
        sameList(old.data.ports, ports) &&
        sameDiagnostics(old.data.diagnostics, diagnostics)
      ) {
        node = old;
      } else {
        const background = rec.kind === "path" || rec.kind === "parallel";
        node = {
          id: rec.id,
          type: NODE_TYPE[rec.kind] ?? "flow",
          position: { x, y },
          data: { record: rec, ports: old && sameList(old.data.ports, ports) ? old.data.ports : ports, diagnostics },
          width: rec.width,
          height: rec.height,
          selected,
          draggable: !rec.readOnly && rec.kind !== "path",
          selectable: true,
          connectable: !rec.readOnly,
          zIndex: background ? (rec.kind === "path" ? -1 : -2) : 0,
          className: diagnostics.length ? `has-${diagnostics.some((d) => d.severity === "error") ? "error" : "warning"}` : undefined,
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
