// From the stored document to records: the nodes, ports, connections and layout of every
// open part. Pure functions of (workspace, part); the store keeps unchanged records
// identical between two derivations, so the views redraw only what changed.
import type { ControlFlowNode, DataFlowNode, Document, Flow, PortDecl } from "./model";
import {
  layoutKey,
  nodeKey,
  portKey,
  type AnyRecord,
  type ConnectionRecord,
  type LayoutRecord,
  type NodeRecord,
  type PortRecord,
} from "./records";
import { isStructured, typeAtPath, typeOf, type Part, type Workspace, partId } from "./workspace";

export const ROW = 18;
export const HEADER = 30;

/** A data-flow node of a part by id. The index is built once per nodes array (the
 * document's arrays are replaced, never mutated), so deriving a control flow of n actions
 * is linear instead of n × the data-flow size. */
const dfIndex = new WeakMap<readonly DataFlowNode[], Map<string, DataFlowNode>>();
export function dfNode(part: Part, id: string): DataFlowNode | undefined {
  const nodes = part.dataflow.nodes;
  let index = dfIndex.get(nodes);
  if (!index) {
    index = new Map(nodes.map((n) => [n.id, n]));
    dfIndex.set(nodes, index);
  }
  return index.get(id);
}

export interface OutPort {
  name: string;
  kind: NonNullable<PortRecord["eventKind"]>;
}

/** The interface of an instance: its ports (generic ones from the instance). */
export function instanceInterface(ws: Workspace, home: Document, node: DataFlowNode) {
  if (node.kind !== "instance") return null;
  const fn = ws.func(home, node.function);
  if (!fn) return null;
  const generic = fn.decl.generic && node.generic;
  const inputs: PortDecl[] = generic ? node.generic!.inputs : fn.decl.inputs;
  const outputs: PortDecl[] = generic ? node.generic!.outputs.map((o) => o.port) : fn.decl.outputs;
  // where the ports' type texts are written: the instance's document, or the function's
  return { fn, inputs, outputs, writtenIn: generic ? home : fn.home };
}

/** The out-ports of a control-flow node in order, as the server's checker gives them in
 * the ports table of the answer that brought the part's document (docs/api.md, "Ports";
 * the rule is blocks/_rules.py): the editor does not derive them again. Null when they
 * are not known (an instance or function that does not resolve, or no table). */
export function outPorts(ws: Workspace, home: Document, part: Part, node: ControlFlowNode): OutPort[] | null {
  const got = ws.ports(home)?.out_ports[part.controlflow.id]?.[node.id];
  return got ? got.map((p) => ({ name: p.name, kind: p.role })) : null;
}

const fmtPath = (path: readonly (string | number)[]) =>
  path.map((s, i) => (typeof s === "number" ? `[${s}]` : i === 0 ? s : `.${s}`)).join("");

export function formatValue(v: unknown): string {
  return typeof v === "string" ? v : JSON.stringify(v);
}

export function dfLabel(node: DataFlowNode): string {
  switch (node.kind) {
    case "instance":
    case "device":
      return node.name;
    case "variable":
      return node.name ?? "(variable)";
    case "constant":
      return formatValue(node.value);
    case "port":
      return node.port;
  }
}

export function cfLabel(node: ControlFlowNode, part: Part): string {
  switch (node.kind) {
    case "action": {
      const names = node.instances.map((id) => {
        const n = dfNode(part, id);
        return n && n.kind === "instance" ? n.name : id;
      });
      return names.join(", ");
    }
    case "source":
      return node.trigger.kind === "timer" ? `timer(${node.trigger.period})` : `interrupt(${node.trigger.condition})`;
    case "terminal":
      return node.event;
    case "parallel":
      return `parallel (${node.join ?? "all"})`;
    default:
      return node.kind;
  }
}

export function outLabel(node: ControlFlowNode, port: string): string {
  if (node.kind === "case") return port === "else" ? "else" : (node.branches.find((b) => b.id === port)?.condition ?? port);
  if (node.kind === "wait") {
    const c = node.conditions.find((x) => x.id === port);
    return c ? (c.condition ?? `event of ${c.source}`) : port;
  }
  return port;
}

interface Box {
  x: number;
  y: number;
  w: number;
  h: number;
}

/** Every record of one part. */
export function derivePart(ws: Workspace, part: Part, readOnly: boolean): AnyRecord[] {
  const home = ws.home(part);
  const tab = partId(part);
  const out: AnyRecord[] = [];
  const layout = home.layout;
  deriveDataflow(ws, home, part, tab, readOnly, layout[part.dataflow.id] ?? {}, out);
  deriveControlflow(ws, home, part, tab, readOnly, layout[part.controlflow.id] ?? {}, out);
  return out;
}

function box(
  out: AnyRecord[],
  view: string,
  element: string,
  stored: Document["layout"][string][string] | undefined,
  fallback: { x: number; y: number },
): LayoutRecord {
  const rec: LayoutRecord = {
    typeName: "layout",
    id: layoutKey(view, element),
    view,
    element,
    x: stored ? stored.x : fallback.x,
    y: stored ? stored.y : fallback.y,
    w: stored?.w ?? null,
    h: stored?.h ?? null,
    stored: !!stored,
  };
  out.push(rec);
  return rec;
}

function deriveDataflow(
  ws: Workspace,
  home: Document,
  part: Part,
  tab: string,
  readOnly: boolean,
  boxes: Document["layout"][string],
  out: AnyRecord[],
) {
  const view = part.dataflow.id;
  const portsOf = new Map<string, PortRecord[]>();
  let unplaced = 0;
  const maxY = Math.max(0, ...Object.values(boxes).map((b) => b.y));
  part.dataflow.nodes.forEach((node) => {
    const id = nodeKey(view, node.id);
    const ports: PortRecord[] = [];
    let writtenIn = home; // the document the ports' type texts are written in
    const add = (dir: "in" | "out", name: string, type: string | null, flow: Flow | null, bidirectional = false) => {
      const index = ports.filter((p) => p.dir === dir).length;
      const key = typeOf(ws, home, type, writtenIn);
      ports.push({
        typeName: "port",
        id: portKey(id, `${dir}:${name}`),
        node: id,
        handle: `${dir}:${name}`,
        dir,
        name,
        label: name,
        role: "data",
        type,
        typeKey: key,
        flow,
        structured: isStructured(ws, home, key),
        bidirectional,
        index,
      });
    };
    let detail = "";
    if (node.kind === "instance") {
      const iface = instanceInterface(ws, home, node);
      detail = node.function;
      writtenIn = iface?.writtenIn ?? home;
      for (const p of iface?.inputs ?? []) add("in", p.name, p.type, p.flow ?? "discrete");
      for (const p of iface?.outputs ?? []) add("out", p.name, p.type, p.flow ?? "discrete", !!p.bidirectional);
    } else if (node.kind === "device") {
      detail = node.device_type;
      const dt = ws.deviceType(home, node.device_type);
      writtenIn = dt?.home ?? home;
      for (const f of dt?.decl.fields ?? []) {
        const d = f.direction ?? "inout";
        if (d !== "out") add("in", f.name, f.type, null);
        if (d !== "in") add("out", f.name, f.type, null);
      }
    } else if (node.kind === "variable") {
      detail = node.type;
      add("in", "", node.type, null);
      add("out", "", node.type, null);
    } else if (node.kind === "constant") {
      detail = node.type;
      add("out", "", node.type, null);
    } else if (node.kind === "port") {
      const decl = part.decl;
      if (decl && "inputs" in decl) {
        const input = decl.inputs.find((p) => p.name === node.port);
        const output = decl.outputs.find((p) => p.name === node.port);
        if (input) add("out", "", input.type, null);
        if (output) {
          add("in", "", output.type, null);
          if (output.bidirectional) add("out", "", output.type, null);
        }
        detail = input ? "input" : output ? "output" : "?";
      } else if (decl) {
        const field = decl.fields.find((f) => f.name === node.port);
        const d = field?.direction ?? "inout";
        if (field && d !== "out") add("out", "", field.type, null);
        if (field && d !== "in") add("in", "", field.type, null);
        detail = field ? `field (${d})` : "?";
      }
    }
    const label = dfLabel(node);
    const rows = Math.max(1, ...["in", "out"].map((d) => ports.filter((p) => p.dir === d).length));
    const small = node.kind === "variable" || node.kind === "constant" || node.kind === "port";
    const width = small
      ? Math.max(80, label.length * 7 + 30)
      : Math.max(150, label.length * 8 + 40, detail.length * 7 + 24);
    const height = small ? 40 : HEADER + rows * ROW + 8;
    const rec: NodeRecord = {
      typeName: "node",
      id,
      view,
      viewKind: "dataflow",
      part: tab,
      element: node.id,
      kind: node.kind,
      label,
      detail,
      scope: null,
      parent: null,
      width,
      height,
      readOnly,
    };
    out.push(rec, ...ports);
    portsOf.set(node.id, ports);
    const stored = boxes[node.id];
    box(out, view, node.id, stored, stored ? { x: 0, y: 0 } : { x: 40 + (unplaced % 4) * 220, y: maxY + 120 + Math.floor(unplaced / 4) * 110 });
    if (!stored) unplaced++;
  });
  for (const c of part.dataflow.connections) {
    const srcPath = c.source.path ?? [];
    const srcHandle = `out:${typeof srcPath[0] === "string" ? srcPath[0] : ""}`;
    const srcPort = portsOf.get(c.source.node)?.find((p) => p.handle === srcHandle);
    const sinks = c.sinks.map((s) => {
      const p = s.path ?? [];
      return { node: nodeKey(view, s.node), handle: `in:${typeof p[0] === "string" ? p[0] : ""}`, path: p };
    });
    const flows = [srcPort?.flow, ...c.sinks.map((s, k) => portsOf.get(s.node)?.find((p) => p.handle === sinks[k]!.handle)?.flow)];
    const type = srcPort ? typeAtPath(ws, home, srcPort.typeKey, srcPort.name ? srcPath.slice(1) : srcPath) : null;
    const deep = srcPath.length > 1 || c.sinks.some((s) => (s.path ?? []).length > 1);
    const rec: ConnectionRecord = {
      typeName: "connection",
      id: nodeKey(view, c.id),
      view,
      element: c.id,
      control: false,
      source: { node: nodeKey(view, c.source.node), handle: srcHandle, path: srcPath },
      sinks,
      flow: flows.includes("continuous") ? "continuous" : "discrete",
      structured: isStructured(ws, home, type),
      label: deep ? [fmtPath(srcPath), ...c.sinks.map((s) => fmtPath(s.path ?? []))].filter(Boolean).join(" → ") : "",
    };
    out.push(rec);
  }
}

function deriveControlflow(
  ws: Workspace,
  home: Document,
  part: Part,
  tab: string,
  readOnly: boolean,
  boxes: Document["layout"][string],
  out: AnyRecord[],
) {
  const cf = part.controlflow;
  const view = cf.id;
  const byScope = new Map<string | null, ControlFlowNode[]>();
  for (const n of cf.nodes) {
    const s = n.scope ?? null;
    if (!byScope.has(s)) byScope.set(s, []);
    byScope.get(s)!.push(n);
  }
  const placed = new Map<string, Box>();
  const sizes = new Map<string, { w: number; h: number }>();
  const portsFor = new Map<string, PortRecord[]>();
  const texts = new Map<string, { label: string; detail: string }>();

  // Records of every node but parallel blocks' sizes (known once their paths are placed).
  for (const node of cf.nodes) {
    const id = nodeKey(view, node.id);
    const ports: PortRecord[] = [];
    if (node.kind !== "start" && node.kind !== "source") {
      ports.push({
        typeName: "port", id: portKey(id, "in"), node: id, handle: "in", dir: "in", name: "", label: "",
        role: "entry", type: null, typeKey: null, flow: null, structured: false, bidirectional: false, index: 0,
      });
    }
    let outs = outPorts(ws, home, part, node);
    if (!outs) {
      const names = cf.connections.filter((c) => c.source.node === node.id).map((c) => c.source.port);
      outs = [...new Set(names)].map((name) => ({ name, kind: "event" as const }));
    }
    outs.forEach((p, index) => {
      ports.push({
        typeName: "port", id: portKey(id, `out:${p.name}`), node: id, handle: `out:${p.name}`, dir: "out",
        name: p.name, label: outLabel(node, p.name), role: "event", type: null, typeKey: null, flow: null, structured: false,
        bidirectional: false, index, eventKind: p.kind,
      });
    });
    portsFor.set(node.id, ports);
    const label = cfLabel(node, part);
    const detail = node.kind === "action" ? sizesDetail(node, part) : node.kind === "terminal" ? "terminal" : "";
    texts.set(node.id, { label, detail });
    const round = node.kind === "start" || node.kind === "end" || node.kind === "body";
    const outW = Math.max(0, ...ports.filter((p) => p.dir === "out").map((p) => p.label.length * 6 + 16));
    const nOut = ports.filter((p) => p.dir === "out").length;
    const w = round ? 70 : Math.max(120, label.length * 8 + 28, detail.length * 7 + 20, nOut * Math.max(56, outW));
    const h = round ? 36 : node.kind === "action" ? 56 : 44;
    sizes.set(node.id, { w, h });
  }

  // Positions: stored boxes, else a default place in the scope; then the boxes of
  // parallel blocks and their paths around what they hold.
  const laneBoxes = new Map<string, Box>();
  const place = (scope: string | null, origin: { x: number; y: number }): Box | null => {
    const nodes = byScope.get(scope) ?? [];
    let bbox: Box | null = null;
    let unplaced = 0;
    const lowest = Math.max(origin.y, ...nodes.map((n) => boxes[n.id]?.y ?? -Infinity));
    const anyStored = nodes.some((m) => boxes[m.id]);
    for (const n of nodes) {
      const stored = boxes[n.id];
      const size = sizes.get(n.id)!;
      let b: Box;
      if (stored) b = { x: stored.x, y: stored.y, ...size };
      else {
        b = { x: origin.x + (unplaced % 3) * 190, y: (anyStored ? lowest + 100 : origin.y) + Math.floor(unplaced / 3) * 90, ...size };
        unplaced++;
      }
      if (n.kind === "parallel") {
        // Lanes side by side below the block's header.
        let x = b.x + 12;
        let bottom = b.y + 40;
        const lanes: Box[] = [];
        for (const p of n.paths) {
          const inner = place(p.id, { x: x + 12, y: b.y + 62 }) ?? { x: x + 12, y: b.y + 62, w: 80, h: 36 };
          const lane = { x: inner.x - 12, y: inner.y - 28, w: inner.w + 24, h: inner.h + 40 };
          laneBoxes.set(p.id, lane);
          lanes.push(lane);
          x = lane.x + lane.w + 12;
          bottom = Math.max(bottom, lane.y + lane.h);
        }
        const left = Math.min(b.x, ...lanes.map((l) => l.x - 12));
        const top = Math.min(b.y, ...lanes.map((l) => l.y - 34));
        const right = Math.max(b.x + size.w, ...lanes.map((l) => l.x + l.w + 12));
        b = { x: left, y: top, w: right - left, h: Math.max(bottom + 12, top + 60) - top };
      }
      placed.set(n.id, b);
      bbox = bbox ? union(bbox, b) : b;
    }
    return bbox;
  };
  place(null, { x: 40, y: 40 });

  for (const node of cf.nodes) {
    const id = nodeKey(view, node.id);
    const b = placed.get(node.id)!;
    const rec: NodeRecord = {
      typeName: "node", id, view, viewKind: "controlflow", part: tab, element: node.id, kind: node.kind,
      ...texts.get(node.id)!,
      scope: node.scope ?? null, parent: null, width: b.w, height: b.h, readOnly,
    };
    out.push(rec, ...portsFor.get(node.id)!);
    const stored = boxes[node.id];
    const lr = box(out, view, node.id, stored, { x: b.x, y: b.y });
    if (node.kind === "parallel") {
      lr.x = b.x;
      lr.y = b.y;
    }
    if (node.kind === "parallel") {
      for (const p of node.paths) {
        const lane = laneBoxes.get(p.id)!;
        out.push({
          typeName: "node", id: nodeKey(view, p.id), view, viewKind: "controlflow", part: tab, element: p.id,
          kind: "path", label: p.name ?? "", detail: "", scope: node.scope ?? null, parent: id,
          width: lane.w, height: lane.h, readOnly,
        });
        out.push({ typeName: "layout", id: layoutKey(view, p.id), view, element: p.id, x: lane.x, y: lane.y, w: lane.w, h: lane.h, stored: false });
      }
    }
  }
  for (const c of cf.connections) {
    out.push({
      typeName: "connection", id: nodeKey(view, c.id), view, element: c.id, control: true,
      source: { node: nodeKey(view, c.source.node), handle: `out:${c.source.port}`, path: [] },
      sinks: [{ node: nodeKey(view, c.target), handle: "in", path: [] }],
      flow: "discrete", structured: false, label: "",
    });
  }
}

function sizesDetail(node: ControlFlowNode & { kind: "action" }, part: Part): string {
  return node.instances
    .map((i) => dfNode(part, i))
    .map((n) => (n && n.kind === "instance" ? n.function : "?"))
    .join(", ");
}

function union(a: Box, b: Box): Box {
  const x = Math.min(a.x, b.x);
  const y = Math.min(a.y, b.y);
  return { x, y, w: Math.max(a.x + a.w, b.x + b.w) - x, h: Math.max(a.y + a.h, b.y + b.h) - y };
}
