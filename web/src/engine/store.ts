// The store: the open document (what the server answered last), the records derived from
// it, the diagnostics, and the session state (selection, tabs, tool state, messages) that
// is never saved. No React here: views subscribe and read snapshots.
import type { Diagnostic, DocumentPorts, Kind, Operation } from "../api/client";
import { counterpartsOf } from "./counterparts";
import type { Clash } from "./rebase";
import type { Attempt, SubPort } from "./validate";
import { derivePart } from "./derive";
import type { Document } from "./model";
import type { AnyRecord, ConnectionRecord, LayoutRecord, NodeRecord, PortRecord } from "./records";
import { Workspace, partId, type Part } from "./workspace";

export interface ViewRecords {
  nodes: NodeRecord[];
  ports: Map<string, PortRecord[]>; // node record id → its ports
  connections: ConnectionRecord[];
  layout: Map<string, LayoutRecord>; // element → box
}

export interface Conflict {
  label: string;
  operations: Operation[];
  /** Builds the gesture's operations again on the latest document (predicted ids). */
  rebuild?: () => Operation[] | null;
  currentRevision: number;
  /** Fields both editors set (engine/rebase.ts): the user picks which value stays. */
  clashes?: Clash[];
}

export interface Session {
  tabs: string[]; // part ids
  activeTab: string;
  selection: ReadonlySet<string>; // node/connection record ids
  hover: string | null; // the node or edge under the pointer (its counterparts are lit)
  focusView: string | null; // the view that had the last pointer interaction
  status: { text: string; tone: "info" | "error"; undo?: boolean } | null; // undo: offer Undo
  connecting: { from: string; reason: string | null } | null;
  /** A connection waiting for the user to pick an element of a structured port. */
  subport: { attempt: Attempt; choices: SubPort[] } | null;
  reveal: { view: string; element: string; seq: number } | null;
  conflict: Conflict | null;
  busy: boolean;
}

function equal(a: unknown, b: unknown): boolean {
  if (a === b) return true;
  if (typeof a !== "object" || typeof b !== "object" || !a || !b) return false;
  if (Array.isArray(a)) {
    if (!Array.isArray(b) || a.length !== b.length) return false;
    return a.every((x, i) => equal(x, b[i]));
  }
  const ka = Object.keys(a);
  const kb = Object.keys(b);
  if (ka.length !== kb.length) return false;
  return ka.every((k) => equal((a as Record<string, unknown>)[k], (b as Record<string, unknown>)[k]));
}

export class Store {
  kind: Kind = "program";
  name = "";
  doc: Document | null = null;
  revision = 0;
  /** Set while an old revision is shown: nothing can be edited. */
  viewingRevision: number | null = null;
  libraries = new Map<string, Document>();
  /** The ports table each document came with (docs/api.md, "Ports"), by the document
   * object of that answer: the program's and every library's. */
  private ports = new WeakMap<Document, DocumentPorts>();
  ws: Workspace | null = null;
  records = new Map<string, AnyRecord>();
  diagnostics: Diagnostic[] = [];
  private diagIndex = new Map<string, Diagnostic[]>();
  private viewCache = new Map<string, ViewRecords>();
  session: Session = {
    tabs: [],
    activeTab: "program",
    selection: new Set(),
    hover: null,
    focusView: null,
    status: null,
    connecting: null,
    subport: null,
    reveal: null,
    conflict: null,
    busy: false,
  };
  version = 0;
  private listeners = new Set<() => void>();

  subscribe = (fn: () => void) => {
    this.listeners.add(fn);
    return () => this.listeners.delete(fn);
  };
  getVersion = () => this.version;
  emit() {
    this.version++;
    for (const fn of this.listeners) fn();
  }

  get readOnly(): boolean {
    return this.viewingRevision !== null || this.kind !== "program";
  }

  // ---- the document ---------------------------------------------------------------

  /** `ports`: the table of the answer that brought `doc` (kept when the same document is
   * set again, e.g. after its libraries arrived). */
  setDocument(doc: Document, revision: number, diagnostics: Diagnostic[] | null, ports?: DocumentPorts) {
    if (ports) this.ports.set(doc, ports);
    this.doc = doc;
    this.revision = revision;
    this.ws = new Workspace(doc, this.libraries, (d) => this.ports.get(d));
    if (diagnostics) this.setDiagnostics(diagnostics);
    const parts = new Set(this.ws.parts().map(partId));
    const tabs = this.session.tabs.filter((t) => parts.has(t) || (t.startsWith("lib:") && this.ws!.part(t)));
    if (!tabs.includes("program") && parts.has("program")) tabs.unshift("program");
    const activeTab = tabs.includes(this.session.activeTab) ? this.session.activeTab : (tabs[0] ?? "program");
    this.session = { ...this.session, tabs, activeTab };
    this.rederive();
  }

  /** A library document as the server answered it, with its ports table. */
  addLibrary(name: string, doc: Document, ports: DocumentPorts | undefined) {
    if (ports) this.ports.set(doc, ports);
    this.libraries.set(name, doc);
  }

  setDiagnostics(diagnostics: Diagnostic[]) {
    this.diagnostics = diagnostics;
    this.diagIndex = new Map();
    for (const d of diagnostics) {
      for (const ref of [d.ref, ...(d.related ?? [])]) {
        const key = `${ref.view ?? ""}/${ref.element ?? ""}`;
        if (!this.diagIndex.has(key)) this.diagIndex.set(key, []);
        this.diagIndex.get(key)!.push(d);
      }
    }
  }

  /** Diagnostics on an element of a view (its primary or a related reference). */
  diagnosticsOf(view: string | null, element: string): Diagnostic[] {
    return this.diagIndex.get(`${view ?? ""}/${element}`) ?? [];
  }

  /** Re-derive the records of every open part, keeping unchanged records identical. */
  rederive() {
    if (!this.ws || !this.doc) return;
    const next = new Map<string, AnyRecord>();
    const parts: Part[] = [];
    for (const tab of new Set(["program", ...this.session.tabs])) {
      const p = this.ws.part(tab);
      if (p) parts.push(p);
    }
    for (const part of parts) {
      const ro = this.readOnly || part.doc !== "";
      for (const rec of derivePart(this.ws, part, ro)) {
        const old = this.records.get(rec.id);
        next.set(rec.id, old && equal(old, rec) ? old : rec);
      }
    }
    this.records = next;
    this.viewCache.clear();
  }

  part(tab: string): Part | null {
    return this.ws?.part(tab) ?? null;
  }

  activePart(): Part | null {
    return this.part(this.session.activeTab);
  }

  /** The records of one view, grouped; the arrays are rebuilt only after a change. */
  view(view: string): ViewRecords {
    const cached = this.viewCache.get(view);
    if (cached) return cached;
    const vr: ViewRecords = { nodes: [], ports: new Map(), connections: [], layout: new Map() };
    for (const r of this.records.values()) {
      if (r.typeName === "node" && r.view === view) vr.nodes.push(r);
      else if (r.typeName === "connection" && r.view === view) vr.connections.push(r);
      else if (r.typeName === "layout" && r.view === view) vr.layout.set(r.element, r);
    }
    for (const r of this.records.values()) {
      if (r.typeName === "port") {
        const n = this.records.get(r.node);
        if (n && n.typeName === "node" && n.view === view) {
          if (!vr.ports.has(r.node)) vr.ports.set(r.node, []);
          vr.ports.get(r.node)!.push(r);
        }
      }
    }
    this.viewCache.set(view, vr);
    return vr;
  }

  node(id: string): NodeRecord | null {
    const r = this.records.get(id);
    return r && r.typeName === "node" ? r : null;
  }

  port(node: string, handle: string): PortRecord | null {
    const r = this.records.get(`${node}/${handle}`);
    return r && r.typeName === "port" ? r : null;
  }

  // ---- session ----------------------------------------------------------------------

  private linkedCache: { doc: Document | null; selection: ReadonlySet<string>; hover: string | null; tab: string; ids: Set<string> } | null = null;

  /** The counterparts, in the other view, of the selection and the hovered element
   * (engine/counterparts.ts); recomputed only when one of them or the document changed. */
  linked(): Set<string> {
    const { selection, hover, activeTab } = this.session;
    const c = this.linkedCache;
    if (c && c.doc === this.doc && c.selection === selection && c.hover === hover && c.tab === activeTab) return c.ids;
    const ids = counterpartsOf(this.activePart(), hover ? [...selection, hover] : selection);
    this.linkedCache = { doc: this.doc, selection, hover, tab: activeTab, ids };
    return ids;
  }

  patchSession(patch: Partial<Session>) {
    this.session = { ...this.session, ...patch };
    this.emit();
  }

  select(ids: Iterable<string>) {
    this.session = { ...this.session, selection: new Set(ids) };
    this.emit();
  }

  say(text: string, tone: "info" | "error" = "info") {
    this.patchSession({ status: { text, tone } });
  }
}
