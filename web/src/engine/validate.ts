// Connection rules checked while the user drags (docs/language.md §7, docs/language.md §8): the answer carries
// the reason a connection is refused. The server checks again; this is for the hand.
import type { Store } from "./store";
import { typeEntry, typesMatch, type TypeKey, type Workspace } from "./workspace";
import type { Document } from "./model";
import type { NodeRecord, PortRecord } from "./records";

/** An element connection offered when a structured port meets a port of one of its
 * element types (docs/language.md §7.4): `pos[0]` of a source (expansion) or `goal[1]`
 * of a sink (compression). `path` is below the port. */
export interface SubPort {
  side: "source" | "sink";
  path: (string | number)[];
  label: string;
}

export interface Verdict {
  ok: boolean;
  reason: string | null;
  /** When the whole ports' types differ but elements fit: the user picks one. */
  choices?: SubPort[];
}

const yes: Verdict = { ok: true, reason: null };
const no = (reason: string): Verdict => ({ ok: false, reason });

export interface Attempt {
  source: string; // node record id
  sourceHandle: string;
  target: string;
  targetHandle: string;
}

/** Whether `attempt` may become a connection (in whichever direction it was drawn). */
export function validateConnection(store: Store, attempt: Attempt): Verdict {
  let { source, sourceHandle, target, targetHandle } = attempt;
  if (sourceHandle.startsWith("in") && targetHandle.startsWith("out")) {
    [source, sourceHandle, target, targetHandle] = [target, targetHandle, source, sourceHandle];
  }
  const a = store.node(source);
  const b = store.node(target);
  const pa = store.port(source, sourceHandle);
  const pb = store.port(target, targetHandle);
  if (!a || !b || !pa || !pb) return no("not a port");
  if (a.readOnly || b.readOnly) return no("this part is read-only");
  if (pa.dir !== "out" || pb.dir !== "in") return no("connect an output to an input");
  if (a.id === b.id) return no("a block cannot feed itself: insert a variable to close a loop");
  const ws = store.ws!;
  const part = store.part(a.part)!;
  const home = ws.home(part);

  if (a.viewKind === "controlflow") {
    const view = store.view(a.view);
    if (view.connections.some((c) => c.source.node === a.id && c.source.handle === sourceHandle)) {
      return no(`the event '${pa.label}' already leads somewhere: an out-port has one connection`);
    }
    if (b.kind === "start" || b.kind === "source") return no(`nothing leads into a ${b.kind}`);
    if (a.scope !== b.scope) return no("a connection stays inside its scope: leave a path through an end");
    if (a.kind === "source" && b.kind !== "action") return no("an event source runs an action");
    return yes;
  }

  const roleful = (k: string) => k === "instance" || k === "port";
  if (!roleful(a.kind) && !roleful(b.kind)) {
    return no(`a ${a.kind} and a ${b.kind} are never connected directly: one end must be a function instance`);
  }
  const view = store.view(a.view);
  let choices: SubPort[] | undefined;
  if (!typesMatch(ws, home, pa.typeKey, pb.typeKey)) {
    choices = subPorts(store, ws, home, a, pa, b, pb);
    if (!choices.length) return no(`types differ: ${pa.type} does not flow into ${pb.type} (no implicit conversions)`);
  }
  if (pa.flow && pb.flow && pa.flow !== pb.flow) {
    return no(`kinds differ: a ${pa.flow} output cannot feed a ${pb.flow} input`);
  }
  if ((b.kind === "instance" || b.kind === "port") && !choices?.some((c) => c.side === "sink")) {
    const taken = view.connections.some((c) => c.sinks.some((s) => s.node === b.id && s.handle === targetHandle));
    if (taken) {
      const what = b.kind === "instance" ? `input '${pb.name}' of '${b.label}'` : `output '${b.label}'`;
      return no(`${what} already has a source: it has at most one`);
    }
  }
  return choices ? { ok: true, reason: null, choices } : yes;
}

const fmt = (name: string, path: readonly (string | number)[]) =>
  name + path.map((s) => (typeof s === "number" ? `[${s}]` : `.${s}`)).join("");

/** The elements (fields) of a structured type, one level down, from the server's types
 * table (docs/api.md, "Types"); an open array takes its length from `open` (null:
 * unknown, nothing offered). */
export function parts(ws: Workspace, home: Document, type: TypeKey | null, open: number | null): { step: string | number; type: TypeKey }[] {
  const e = typeEntry(ws, home, type);
  if (e?.kind === "record") return (e.fields ?? []).map((f) => ({ step: f.name, type: f.type }));
  if (e?.kind === "array" && e.element) {
    const n = e.length ?? open;
    const element = e.element;
    return n === null || n === undefined ? [] : Array.from({ length: Math.min(n, 64) }, (_, i) => ({ step: i, type: element }));
  }
  return [];
}

/** The length an instance's open arrays take, as the server's checker infers it (its
 * `array_length`, else from what is connected to them; docs/language.md §2.3), from the
 * ports table of the answer that brought the document (docs/api.md, "Ports"); null when
 * it is not known. */
export function openLength(ws: Workspace, home: Document, inst: NodeRecord): number | null {
  return ws.ports(home)?.open_lengths[inst.view]?.[inst.element] ?? null;
}

function subPorts(store: Store, ws: Workspace, home: Document, a: NodeRecord, pa: PortRecord, b: NodeRecord, pb: PortRecord): SubPort[] {
  const out: SubPort[] = [];
  const view = store.view(a.view);
  // Expansion: elements of the source that fit the sink.
  for (const e of parts(ws, home, pa.typeKey, a.kind === "instance" ? openLength(ws, home, a) : null)) {
    if (typesMatch(ws, home, e.type, pb.typeKey)) out.push({ side: "source", path: [e.step], label: fmt(pa.name, [e.step]) });
  }
  if (out.length) return out;
  // Compression: elements of the sink that the source fits and nothing feeds yet.
  const fed = new Set(
    view.connections.flatMap((c) =>
      c.sinks.filter((k) => k.node === b.id && k.handle === pb.handle).map((k) => JSON.stringify(pb.name ? k.path.slice(1) : k.path)),
    ),
  );
  if (fed.has("[]")) return [];
  for (const e of parts(ws, home, pb.typeKey, b.kind === "instance" ? openLength(ws, home, b) : null)) {
    if (typesMatch(ws, home, pa.typeKey, e.type) && !fed.has(JSON.stringify([e.step]))) {
      out.push({ side: "sink", path: [e.step], label: fmt(pb.name, [e.step]) });
    }
  }
  return out;
}
