// A document with its imported libraries: the parts (program body, composite functions and
// device types), and resolution of `Name` / `lib.Name` references (blocks/_workspace.py).
import type { DocumentPorts } from "../api/client";
import type {
  ControlFlowView,
  DataFlowView,
  DeviceTypeDecl,
  Document,
  FunctionDecl,
  TypeDecl,
} from "./model";

export type PartKind = "program" | "function" | "device_type";

/** One part with its two views. `key` is the server's part key (`program`,
 * `function:<id>`, `device_type:<id>`); `doc` names the document that holds it. */
export interface Part {
  key: string;
  doc: string; // "" for the open document, else the library's name
  kind: PartKind;
  name: string;
  decl: FunctionDecl | DeviceTypeDecl | null;
  dataflow: DataFlowView;
  controlflow: ControlFlowView;
}

export interface Resolved<T> {
  decl: T;
  library: string | null; // the library that declares it, null: the document itself
}

export function partsOf(doc: Document, library = ""): Part[] {
  const out: Part[] = [];
  if (doc.body) {
    out.push({ key: "program", doc: library, kind: "program", name: doc.name, decl: null, ...doc.body });
  }
  for (const fn of doc.functions) {
    const impl = fn.implementation;
    if (impl && impl.kind === "composite") {
      out.push({
        key: `function:${fn.id}`,
        doc: library,
        kind: "function",
        name: fn.name,
        decl: fn,
        dataflow: impl.dataflow,
        controlflow: impl.controlflow,
      });
    }
  }
  for (const dt of doc.device_types) {
    const impl = dt.implementation;
    if (impl && impl.kind === "composite") {
      out.push({
        key: `device_type:${dt.id}`,
        doc: library,
        kind: "device_type",
        name: dt.name,
        decl: dt,
        dataflow: impl.dataflow,
        controlflow: impl.controlflow,
      });
    }
  }
  return out;
}

export class Workspace {
  /** `portsOf`: the ports table the server sent with each document (docs/api.md,
   * "Ports"); none for a document it did not come with. */
  constructor(
    readonly document: Document,
    readonly libraries: ReadonlyMap<string, Document>,
    private readonly portsOf: (doc: Document) => DocumentPorts | undefined = () => undefined,
  ) {}

  /** What the server's checker makes of the ports of a part's home document: its
   * control-flow nodes' out-ports, its instances' open-array lengths. */
  ports(home: Document): DocumentPorts | null {
    return this.portsOf(home) ?? null;
  }

  /** The document a part's references resolve in. */
  home(part: Part): Document {
    return part.doc ? (this.libraries.get(part.doc) ?? this.document) : this.document;
  }

  private split(home: Document, ref: string): [Document | undefined, string, string | null] {
    const dot = ref.indexOf(".");
    if (dot >= 0) {
      const lib = ref.slice(0, dot);
      return [this.libraries.get(lib), ref.slice(dot + 1), lib];
    }
    return [home, ref, home === this.document ? null : home.name];
  }

  func(home: Document, ref: string): Resolved<FunctionDecl> | null {
    const [doc, name, library] = this.split(home, ref);
    const decl = doc?.functions.find((f) => f.name === name);
    return decl ? { decl, library } : null;
  }

  deviceType(home: Document, ref: string): Resolved<DeviceTypeDecl> | null {
    const [doc, name, library] = this.split(home, ref);
    const decl = doc?.device_types.find((d) => d.name === name);
    return decl ? { decl, library } : null;
  }

  /** A named type: the home document's own, else an imported one (qualified or not). */
  typeDecl(home: Document, name: string): TypeDecl | null {
    const dot = name.indexOf(".");
    if (dot >= 0) {
      const lib = this.libraries.get(name.slice(0, dot));
      return lib?.types.find((t) => t.name === name.slice(dot + 1)) ?? null;
    }
    const own = home.types.find((t) => t.name === name);
    if (own) return own;
    for (const imp of home.imports) {
      const t = this.libraries.get(imp.library)?.types.find((x) => x.name === name);
      if (t) return t;
    }
    return null;
  }

  parts(): Part[] {
    return partsOf(this.document);
  }

  libraryParts(): Part[] {
    return [...this.libraries.entries()].flatMap(([name, doc]) => partsOf(doc, name));
  }

  /** Any part, of the document or of a library (`lib:<library>:<key>`). */
  part(id: string): Part | null {
    if (id.startsWith("lib:")) {
      const [, lib, ...rest] = id.split(":");
      const doc = lib ? this.libraries.get(lib) : undefined;
      return doc ? (partsOf(doc, lib).find((p) => p.key === rest.join(":")) ?? null) : null;
    }
    return this.parts().find((p) => p.key === id) ?? null;
  }

  partOfView(view: string): Part | null {
    return (
      this.parts().find((p) => p.dataflow.id === view || p.controlflow.id === view) ??
      this.libraryParts().find((p) => p.dataflow.id === view || p.controlflow.id === view) ??
      null
    );
  }
}

/** The tab id of a part (library parts are prefixed with their library). */
export const partId = (p: Part) => (p.doc ? `lib:${p.doc}:${p.key}` : p.key);

// ---- types --------------------------------------------------------------------------

/** The structure of a type text, as far as drawing and validation need it. */
export type TypeShape =
  | { kind: "scalar"; name: string }
  | { kind: "array"; length: number | null; element: string }
  | { kind: "record"; name: string; fields: { name: string; type: string }[] }
  | { kind: "unknown"; text: string };

const ARRAY = /^ARRAY\s+(?:(\d+)\s+)?OF\s+(.+)$/i;
const PREDEFINED = new Set(["BOOLEAN", "INTEGER", "REAL", "CHAR", "STRING"]);

export function shapeOf(ws: Workspace, home: Document, text: string, depth = 0): TypeShape {
  const t = text.trim();
  const m = ARRAY.exec(t);
  if (m) return { kind: "array", length: m[1] ? Number(m[1]) : null, element: (m[2] ?? "").trim() };
  if (PREDEFINED.has(t)) return { kind: "scalar", name: t };
  const decl = ws.typeDecl(home, t);
  if (!decl || depth > 20) return { kind: "unknown", text: t };
  switch (decl.kind) {
    case "record":
      return { kind: "record", name: decl.name, fields: (decl.fields ?? []).map((f) => ({ name: f.name, type: f.type })) };
    case "array":
      return { kind: "array", length: decl.length ?? null, element: decl.element ?? "" };
    case "alias":
    case "subrange":
      return shapeOf(ws, home, decl.base ?? "", depth + 1);
    case "enum":
      return { kind: "scalar", name: decl.name };
  }
  return { kind: "unknown", text: t };
}

/** The type at a path below a type (`pos`, [0] → the element type). */
export function typeAtPath(ws: Workspace, home: Document, text: string, path: readonly (string | number)[]): string | null {
  let cur = text;
  for (const step of path) {
    const s = shapeOf(ws, home, cur);
    if (typeof step === "number" && s.kind === "array") cur = s.element;
    else if (typeof step === "string" && s.kind === "record") {
      const f = s.fields.find((x) => x.name === step);
      if (!f) return null;
      cur = f.type;
    } else return null;
  }
  return cur;
}

export function isStructured(ws: Workspace, home: Document, text: string | null): boolean {
  if (!text) return false;
  const k = shapeOf(ws, home, text).kind;
  return k === "array" || k === "record";
}

/** A canonical comparison key for a type (subranges and aliases compare as their base). */
export function typeKey(ws: Workspace, home: Document, text: string, depth = 0): string {
  const s = shapeOf(ws, home, text);
  switch (s.kind) {
    case "scalar":
      return s.name;
    case "array":
      return `ARRAY ${s.length ?? "*"} OF ${depth > 10 ? s.element : typeKey(ws, home, s.element, depth + 1)}`;
    case "record":
      return `RECORD ${s.name}`;
    case "unknown":
      return `?${s.text}`;
  }
}

/** Whether a value of type `a` may flow into `b` (open arrays take any length). */
export function typesMatch(ws: Workspace, home: Document, a: string, b: string): boolean {
  const ka = typeKey(ws, home, a);
  const kb = typeKey(ws, home, b);
  if (ka.startsWith("?") || kb.startsWith("?")) return true; // unknown: the checker says why
  if (ka === kb) return true;
  const sa = shapeOf(ws, home, a);
  const sb = shapeOf(ws, home, b);
  if (sa.kind === "array" && sb.kind === "array" && (sa.length === null || sb.length === null)) {
    return typesMatch(ws, home, sa.element, sb.element);
  }
  return false;
}
