// Connection rules checked while the user drags (DESIGN §1.5, §1.6): the answer carries
// the reason a connection is refused. The server checks again; this is for the hand.
import type { Store } from "./store";
import { typesMatch } from "./workspace";

export interface Verdict {
  ok: boolean;
  reason: string | null;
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
  if (pa.type && pb.type && !typesMatch(ws, home, pa.type, pb.type)) {
    return no(`types differ: ${pa.type} does not flow into ${pb.type} (no implicit conversions)`);
  }
  if (pa.flow && pb.flow && pa.flow !== pb.flow) {
    return no(`kinds differ: a ${pa.flow} output cannot feed a ${pb.flow} input`);
  }
  if (b.kind === "instance" || b.kind === "port") {
    const taken = view.connections.some((c) => c.sinks.some((s) => s.node === b.id && s.handle === targetHandle));
    if (taken) {
      const what = b.kind === "instance" ? `input '${pb.name}' of '${b.label}'` : `output '${b.label}'`;
      return no(`${what} already has a source: it has at most one`);
    }
  }
  return yes;
}
