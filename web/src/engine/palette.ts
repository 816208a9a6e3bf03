// What can be dragged onto a view: the imported libraries' functions and device types, the
// document's own, and the standard nodes of both views.
import type { Schemas } from "../api/client";
import type { Workspace } from "./workspace";

export type NewFlowNode = Schemas["AddFlowNode"]["node"];

export type PaletteItem =
  | { kind: "function"; ref: string; library: string | null; generic: boolean; label: string; doc: string }
  | { kind: "device"; ref: string; library: string | null; label: string; doc: string }
  | { kind: "variable"; label: string; doc: string }
  | { kind: "constant"; label: string; doc: string }
  | { kind: "flow"; node: NewFlowNode; label: string; doc: string };

export interface PaletteGroup {
  title: string;
  items: PaletteItem[];
}

export const STANDARD_DATA: PaletteItem[] = [
  { kind: "variable", label: "Variable", doc: "Holds a value between executions; breaks data triggering" },
  { kind: "constant", label: "Constant", doc: "A literal value of a type" },
];

export const STANDARD_FLOW: PaletteItem[] = [
  { kind: "flow", node: { kind: "source", trigger: { kind: "timer", period: "0.01", phase: "0.0" } }, label: "Timer", doc: "Event source: runs an action periodically" },
  { kind: "flow", node: { kind: "source", trigger: { kind: "interrupt", condition: "FALSE" } }, label: "Interrupt", doc: "Event source: rising edge of a condition" },
  { kind: "flow", node: { kind: "case", branches: ["TRUE"] }, label: "Case", doc: "Ordered branches and else" },
  { kind: "flow", node: { kind: "wait", conditions: [{ condition: "TRUE" }] }, label: "Wait", doc: "Waits until a condition holds" },
  { kind: "flow", node: { kind: "parallel", join: "all", paths: ["a", "b"] }, label: "Parallel block", doc: "Paths that run at once" },
  { kind: "flow", node: { kind: "terminal", event: "done" }, label: "Terminal done", doc: "Ends the part with done" },
  { kind: "flow", node: { kind: "terminal", event: "error" }, label: "Terminal error", doc: "Ends the part with error" },
  { kind: "flow", node: { kind: "end" }, label: "End", doc: "Ends the enclosing path" },
];

export function paletteOf(ws: Workspace): PaletteGroup[] {
  const groups: PaletteGroup[] = [];
  const own = ws.document;
  const fromDoc = (title: string, library: string | null, doc: typeof own) => {
    const prefix = library ? `${library}.` : "";
    const items: PaletteItem[] = [
      ...doc.functions.map((f): PaletteItem => ({
        kind: "function", ref: prefix + f.name, library, generic: !!f.generic, label: f.name, doc: f.doc ?? "",
      })),
      ...doc.device_types.map((d): PaletteItem => ({
        kind: "device", ref: prefix + d.name, library, label: d.name, doc: d.doc ?? "",
      })),
    ];
    if (items.length) groups.push({ title, items });
  };
  fromDoc(`${own.name} (this ${own.kind})`, null, own);
  for (const [name, lib] of ws.libraries) fromDoc(`library ${name}`, name, lib);
  groups.push({ title: "Data flow", items: STANDARD_DATA });
  groups.push({ title: "Control flow", items: STANDARD_FLOW });
  return groups;
}

export const paletteKey = (item: PaletteItem) =>
  item.kind === "function" || item.kind === "device" ? `${item.kind}:${item.ref}` : `${item.kind}:${item.label}`;
