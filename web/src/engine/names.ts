// Elements by the names a control engineer reads (`MoveP1.goal`, `Grasp`, `timer(0.001)`),
// for diagnostics, messages and the inspector; the id stays available as a tooltip.
import type { Diagnostic } from "../api/client";
import { cfLabel, dfLabel, outLabel } from "./derive";
import type { Workspace } from "./workspace";

type Ref = Diagnostic["ref"];

const step = (s: string | number, first: boolean) => (typeof s === "number" ? `[${s}]` : first ? s : `.${s}`);

/** A path into a port: `pos[0]`, `goal.x`. */
export const pathText = (path: readonly (string | number)[]) => path.map((s, i) => step(s, i === 0)).join("");

/** The element of a reference by name (with its port), or null when it is not in the
 * open document (a library's element keeps its reference text). */
export function refName(ws: Workspace | null, ref: Ref): string {
  const fallback = [ref.view, ref.element, ref.port].filter(Boolean).join(" · ") || ref.document;
  if (!ws || !ref.view) return ref.element ? fallback : ref.document;
  const part = ws.partOfView(ref.view);
  if (!part) return fallback;
  const isDf = ref.view === part.dataflow.id;
  const where = `${part.kind === "program" ? "" : `${part.name} `}${isDf ? "data flow" : "control flow"}`;
  if (!ref.element) return where;
  const port = ref.port ? `.${ref.port}` : "";
  if (isDf) {
    const n = part.dataflow.nodes.find((x) => x.id === ref.element);
    if (n) return `${n.kind === "constant" ? `constant ${dfLabel(n)}` : dfLabel(n)}${port}`;
    const c = part.dataflow.connections.find((x) => x.id === ref.element);
    if (c) {
      const end = (e: { node: string; path?: (string | number)[] }) => {
        const m = part.dataflow.nodes.find((x) => x.id === e.node);
        const p = pathText(e.path ?? []);
        return `${m ? dfLabel(m) : "?"}${p ? `.${p}` : ""}`;
      };
      return `connection ${end(c.source)} → ${c.sinks.map(end).join(", ")}`;
    }
    return where;
  }
  const n = part.controlflow.nodes.find((x) => x.id === ref.element);
  if (n) return ref.port ? `${cfLabel(n, part)} ▸ ${outLabel(n, ref.port)}` : cfLabel(n, part);
  const c = part.controlflow.connections.find((x) => x.id === ref.element);
  if (c) {
    const from = part.controlflow.nodes.find((x) => x.id === c.source.node);
    const to = part.controlflow.nodes.find((x) => x.id === c.target);
    return `${from ? cfLabel(from, part) : "?"}.${c.source.port} → ${to ? cfLabel(to, part) : "?"}`;
  }
  return where;
}

/** A run's element or transition text (`PickAndPlace:t37`, `PickAndPlace:a20.missed`,
 * `PickAndPlace/Grasp`) with control-flow node ids replaced by what the node shows. */
export function runElementName(ws: Workspace | null, text: string): string {
  const m = /^([^:/]+):([A-Za-z_][\w]*)(?:\.([\w.]+))?$/.exec(text);
  if (!ws || !m) return text;
  for (const part of ws.parts()) {
    if (part.name !== m[1]) continue;
    const n = part.controlflow.nodes.find((x) => x.id === m[2]);
    if (n) return `${m[1]}: ${cfLabel(n, part)}${m[3] ? ` ▸ ${outLabel(n, m[3])}` : ""}`;
  }
  return text;
}

/** A reference as the server writes it in errors (`PickAndPlace/df1:i12.goal`, the
 * diagnostics' `document/view:element.port`), or null for other text. */
export function parseRef(text: string): Ref | null {
  const m = /^([^/:\s]+)(?:\/([^:\s]+))?(?::([^.\s]+)(?:\.(\S+))?)?$/.exec(text);
  if (!m) return null;
  return { document: m[1]!, view: m[2] ?? null, element: m[3] ?? null, port: m[4] ?? null } as Ref;
}

/** Server text that names an element by reference, by name instead. */
export function refTextName(ws: Workspace | null, text: string): string {
  const ref = parseRef(text);
  return ref && ref.view ? refName(ws, ref) : text;
}
