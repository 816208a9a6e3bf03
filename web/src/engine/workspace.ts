// A document with its imported libraries: the parts (program body, composite functions and
// device types), and resolution of `Name` / `lib.Name` references (blocks/_workspace.py).
import type { DocumentPorts } from "../api/client";
import type {
  ControlFlowView,
  DataFlowView,
  DeviceTypeDecl,
  Document,
  FunctionDecl,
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
  home: Document; // the document that declares it (where its types are written)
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
   * control-flow nodes' out-ports, its instances' open-array lengths, its types. */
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
    return doc && decl ? { decl, library, home: doc } : null;
  }

  deviceType(home: Document, ref: string): Resolved<DeviceTypeDecl> | null {
    const [doc, name, library] = this.split(home, ref);
    const decl = doc?.device_types.find((d) => d.name === name);
    return doc && decl ? { decl, library, home: doc } : null;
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
// What a type text means, its structure and what it may be connected to are the server's
// checker's (blocks/_check/_typetable.py): the ports table of the home document carries
// them (docs/api.md, "Types"). The editor looks them up and decides nothing itself: a
// text the table does not hold (typed since the last answer, or beyond its bounds) is
// unknown, neither structured nor refused (docs/editor.md, "How it works", types from the server).

/** A type's key in its home document's table (docs/api.md, "Types"). */
export type TypeKey = string;
export type TypeEntry = DocumentPorts["types"]["types"][string];

/** The key of the type `text` denotes, `text` being written in `writtenIn` (the home
 * document itself, or the library declaring the function or device type whose port or
 * field it is); null: not known. */
export function typeOf(ws: Workspace, home: Document, text: string | null, writtenIn: Document = home): TypeKey | null {
  if (text === null) return null;
  const scope = writtenIn === home ? "" : writtenIn.name;
  return ws.ports(home)?.types.texts[scope]?.[text] ?? null;
}

export function typeEntry(ws: Workspace, home: Document, key: TypeKey | null): TypeEntry | null {
  return key === null ? null : (ws.ports(home)?.types.types[key] ?? null);
}

/** The type at a path below a type (`pos`, [0] → the element type). */
export function typeAtPath(ws: Workspace, home: Document, key: TypeKey | null, path: readonly (string | number)[]): TypeKey | null {
  let cur = key;
  for (const step of path) {
    const e = typeEntry(ws, home, cur);
    if (typeof step === "number" && e?.kind === "array") cur = e.element ?? null;
    else if (typeof step === "string" && e?.kind === "record") cur = e.fields?.find((f) => f.name === step)?.type ?? null;
    else return null;
  }
  return cur;
}

export function isStructured(ws: Workspace, home: Document, key: TypeKey | null): boolean {
  const k = typeEntry(ws, home, key)?.kind;
  return k === "array" || k === "record";
}

/** Whether a value of type `a` may flow into `b`, as the table says; an unknown type
 * (no key, or a key the table lacks) matches anything: the checker says why not. */
export function typesMatch(ws: Workspace, home: Document, a: TypeKey | null, b: TypeKey | null): boolean {
  const e = typeEntry(ws, home, a);
  if (!e || b === null || !typeEntry(ws, home, b)) return true;
  return a === b || (e.into ?? []).includes(b);
}
