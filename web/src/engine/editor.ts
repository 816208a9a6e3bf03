// The editor engine: commands that turn a user gesture into logical operations, send them
// to the server with the revision they are based on, and apply its answer (document,
// diff, diagnostics) to the store. Undo/redo go through the inverted diffs; a stale write
// (409) becomes a conflict that is resolved by re-sending the same operations on the new
// revision. No React here.
import { ApiError, type Api, type Diagnostic, type LiveEvent, type Operation, type OperationsResult } from "../api/client";
import { concat, invert, isEmpty } from "./diff";
import { fieldClashes } from "./rebase";
import { History } from "./history";
import { FLOW_PREFIX, IdPredictor } from "./ids";
import type { ControlFlowNode, DataFlowNode, Document, Endpoint, GenericSpec } from "./model";
import type { PaletteItem } from "./palette";
import type { ConnectionRecord, NodeRecord } from "./records";
import { Store } from "./store";
import { openLength, parts, validateConnection, type Attempt, type SubPort } from "./validate";
import { partId, typeAtPath } from "./workspace";

export interface Point {
  x: number;
  y: number;
}

export interface ClipboardGroup {
  nodes: DataFlowNode[];
  connections: { source: Endpoint; sinks: Endpoint[] }[];
  boxes: Record<string, Point>;
  flow: { kind: string; spec: Record<string, unknown>; at: Point }[];
  /** Cut only: the connections between the cut elements and the ones left in place,
   * restored by the first paste (a cut and paste moves, it does not unwire). */
  external?: { source: Endpoint; sinks: Endpoint[] }[];
  /** Pastes so far: each lands a step further, never on the originals. */
  pasted?: number;
}

/** The default spec of a new expression evaluator: one input, one output, `y = x`. */
export function defaultGeneric(ids: IdPredictor): GenericSpec {
  return {
    inputs: [{ id: ids.fresh("g"), name: "x", type: "REAL", flow: "discrete", bidirectional: false, doc: "" }],
    outputs: [{ port: { id: ids.fresh("g"), name: "y", type: "REAL", flow: "discrete", bidirectional: false, doc: "" }, formula: "x" }],
  };
}

const endpoint = (node: string, handle: string): Endpoint => {
  const name = handle.slice(handle.indexOf(":") + 1);
  return { node, path: name ? [name] : [] };
};

/** A performance mark (load phases, read by bench/editor_bench.py); no-op without the API. */
const mark = (name: string) => globalThis.performance?.mark?.(name);

const elementOf = (recordId: string) => recordId.slice(recordId.indexOf("/") + 1);

export class Editor {
  readonly store = new Store();
  readonly history = new History();
  clipboard: ClipboardGroup | null = null;
  private queue: Promise<unknown> = Promise.resolve();

  constructor(readonly api: Api) {}

  // ---- opening ----------------------------------------------------------------------

  /** This page's name in the revisions it writes (`author`), so that the other pages
   * can say who changed the program. */
  readonly author = pageAuthor();
  private unfollow: (() => void) | null = null;
  /** Resolves when every write sent so far has been answered (rebases included). */
  async idle(): Promise<void> {
    let q: Promise<unknown>;
    do {
      q = this.queue;
      await q;
    } while (q !== this.queue);
  }

  async open(name: string, revision?: number): Promise<void> {
    this.unfollow?.();
    this.unfollow = null;
    const rev = await this.api.getDocument("program", name, revision);
    mark("dualflow:document");
    const doc = rev.document as unknown as Document;
    await this.loadLibraries(doc);
    mark("dualflow:libraries");
    const s = this.store;
    const reopened = s.name !== name;
    if (reopened) {
      this.history.clear();
      s.session = { ...s.session, tabs: ["program"], activeTab: "program", selection: new Set(), conflict: null };
    }
    s.kind = "program";
    s.name = name;
    s.viewingRevision = revision !== undefined && revision !== rev.latest_revision ? rev.revision : null;
    s.setDiagnostics([]);
    s.setDocument(doc, rev.revision, null, rev.ports);
    mark("dualflow:records");
    s.session = { ...s.session, status: { text: "checking…", tone: "info" } };
    s.emit();
    mark("dualflow:rendered");
    if (s.viewingRevision === null && this.api.follow) {
      this.unfollow = this.api.follow("program", name, rev.revision, (e) => void this.onLive(name, e));
    }
    // Undo and redo survive a reload: the server replays this page's revisions.
    if (reopened && s.viewingRevision === null) void this.restoreHistory(name, rev.revision);
    // The views are drawn at once; the diagnostics follow when the checker answers.
    const check = await this.api.check("program", name, rev.revision);
    if (s.name === name && s.revision === rev.revision) {
      s.setDiagnostics(check.diagnostics);
      s.session = { ...s.session, status: null };
      s.emit();
    }
  }

  private async restoreHistory(name: string, revision: number) {
    const got = await this.api.history?.("program", name, this.author).catch(() => null);
    const s = this.store;
    // Only if nothing was done meanwhile (an edit of this page starts a history of its own).
    if (!got || s.name !== name || s.revision !== revision || this.history.canUndo || this.history.canRedo) return;
    this.history.restore(
      got.undo.map((e) => ({ label: e.label, diff: e.diff })),
      got.redo.map((e) => ({ label: e.label, diff: e.diff })),
    );
    s.emit();
  }

  /** A library stored meanwhile (File ▸ Import C function), loaded again so that its
   * functions are in the palette; dropping one adds the import. */
  async loadLibrary(name: string): Promise<void> {
    const s = this.store;
    const rev = await this.api.getDocument("library", name);
    s.addLibrary(name, rev.document as unknown as Document, rev.ports);
    if (s.doc) s.setDocument(s.doc, s.revision, null);
    s.emit();
  }

  private async loadLibraries(doc: Document) {
    const want = [...doc.imports.map((i) => i.library)];
    while (want.length) {
      const lib = want.shift()!;
      if (this.store.libraries.has(lib)) continue;
      try {
        const rev = await this.api.getDocument("library", lib);
        const libDoc = rev.document as unknown as Document;
        this.store.addLibrary(lib, libDoc, rev.ports);
        want.push(...libDoc.imports.map((i) => i.library));
      } catch {
        // An unknown library: the checker reports the import.
      }
    }
  }

  /** A new program that imports `std`, opened. */
  async create(name: string): Promise<void> {
    const made = await this.api.createProgram({ name });
    await this.api.applyOperations("program", name, {
      base_revision: made.revision,
      operations: [{ op: "add_import", library: "std", version: "1.0" }],
      comment: "new program",
    });
    this.history.clear();
    await this.open(name);
  }

  async importDocument(document: Record<string, unknown>): Promise<string> {
    const made = await this.api.createProgram({ document });
    await this.open(made.name);
    return made.name;
  }

  // ---- the core: send operations, apply the answer -----------------------------------

  /** Send one gesture's operations; on success record a history entry. Serialised, so
   * every request is based on the answer to the one before. */
  run(label: string, build: Operation[] | (() => Operation[] | null), record = true): Promise<OperationsResult | null> {
    const job = this.queue.then(() => this.send(label, typeof build === "function" ? build : () => build, record));
    this.queue = job.catch(() => undefined);
    return job;
  }

  private async send(label: string, build: () => Operation[] | null, record: boolean): Promise<OperationsResult | null> {
    const s = this.store;
    if (s.readOnly) {
      s.say(s.viewingRevision !== null ? `revision ${s.viewingRevision} is shown read-only: go back to the latest to edit` : "read-only", "error");
      return null;
    }
    if (s.session.conflict) {
      s.say("resolve the conflict first: re-apply or discard your change", "error");
      return null;
    }
    let operations = s.doc ? build() : null;
    if (!operations || !operations.length) return null;
    let base = s.doc!;
    let rebasedOn: number | null = null;
    s.patchSession({ busy: true });
    // A write that meets 409 (another editor's revision landed first) is rebased here, in
    // the queue, so the gestures behind it wait for it instead of being refused: the
    // latest revision is shown and the gesture's operations are built again on it and
    // sent. Only a field both editors set stops it: the user is asked (engine/rebase.ts).
    for (let attempt = 0; ; attempt++) {
      try {
        const result = await this.api.applyOperations("program", s.name, {
          base_revision: s.revision,
          operations,
          author: this.author,
          // The label is the revision's comment: the server rebuilds the history from it.
          comment: label.slice(0, 2000),
        });
        this.accept(result);
        if (record && !isEmpty(result.diff)) this.history.push({ label, diff: result.diff });
        s.session = { ...s.session, status: null, busy: false };
        if (result.diagnostics_status === "on_request") {
          s.session = { ...s.session, status: { text: "a large program: its diagnostics are computed on request (Check)", tone: "info" } };
        }
        if (rebasedOn !== null) {
          s.session = { ...s.session, status: { text: `"${label}" rebased on revision ${rebasedOn} (changed in another editor): now revision ${result.revision}`, tone: "info" } };
        }
        s.emit();
        return result;
      } catch (err) {
        if (!(err instanceof ApiError && err.stale)) {
          s.session = { ...s.session, busy: false };
          s.say(err instanceof ApiError ? `refused: ${err.info.message}` : String(err), "error");
          throw err;
        }
        const latest = await this.api.getDocument("program", s.name).catch(() => null);
        const clashes = latest ? fieldClashes(base, latest.document as unknown as Document, operations) : [];
        if (!latest || clashes.length || attempt >= 100) {
          s.session = {
            ...s.session,
            busy: false,
            conflict: { label, operations, rebuild: build, currentRevision: latest?.revision ?? err.info.current_revision ?? s.revision + 1, clashes },
            status: { text: `not saved: the program changed elsewhere (now revision ${latest?.revision ?? err.info.current_revision})`, tone: "error" },
          };
          s.emit();
          return null;
        }
        s.setDocument(latest.document as unknown as Document, latest.revision, null, latest.ports);
        this.history.dropRedo();
        rebasedOn = latest.revision;
        const again = build();
        if (!again || !again.length) {
          s.session = { ...s.session, busy: false };
          s.say(`"${label}" no longer applies to revision ${latest.revision}; it was dropped`, "error");
          return null;
        }
        operations = again;
        base = s.doc!;
      }
    }
  }

  private accept(result: OperationsResult) {
    const doc = result.document as unknown as Document;
    const s = this.store;
    const libsBefore = s.libraries.size;
    // A large program's diagnostics are not in the answer (docs/api.md, "Large
    // documents"): `pending` ones are being computed, and GET …/check answers with them
    // when they are; `on_request` ones only come from Program ▸ Check.
    const status = result.diagnostics_status ?? "included";
    s.setDocument(doc, result.revision, status === "included" ? result.diagnostics : null, result.ports ?? undefined);
    if (status === "pending") void this.pendingDiagnostics(s.name, result.revision);
    if (doc.imports.some((i) => !s.libraries.has(i.library))) {
      void this.loadLibraries(doc).then(() => {
        if (s.libraries.size !== libsBefore) {
          s.setDocument(s.doc!, s.revision, null);
          s.emit();
        }
      });
    }
  }

  // ---- live changes from other editors ------------------------------------------------

  /** A revision accepted by the server (another page, another server process): an idle
   * editor shows it at once and says who made it and when; a page with a change in flight
   * leaves it to that write, which meets 409 and goes through the conflict below. */
  private async onLive(name: string, e: LiveEvent) {
    const s = this.store;
    if (s.name !== name || s.viewingRevision !== null || e.revision <= s.revision) return;
    await this.queue; // after our own writes (their answers carry their revisions)
    if (s.name !== name || e.revision <= s.revision || s.session.busy || s.session.conflict) return;
    const rev = await this.api.getDocument("program", name);
    if (s.name !== name || rev.revision <= s.revision || s.session.busy || s.session.conflict) return;
    s.setDocument(rev.document as unknown as Document, rev.revision, null, rev.ports);
    this.history.dropRedo();
    const who = e.event === "revision" && e.author ? e.author : "another editor";
    const at = e.event === "revision" ? new Date(e.created_at).toLocaleTimeString() : "";
    s.say(`revision ${rev.revision} by ${who}${at ? ` at ${at}` : ""}`);
    const check = await this.api.check("program", name, rev.revision);
    if (s.name === name && s.revision === rev.revision) {
      s.setDiagnostics(check.diagnostics);
      s.emit();
    }
  }

  // ---- conflicts (409) ----------------------------------------------------------------

  /** Re-read the latest revision and re-send the pending operations on top of it:
   * operations are logical, so rebasing is sending them again with the new base. */
  async resolveConflict(reapply: boolean): Promise<void> {
    const s = this.store;
    const conflict = s.session.conflict;
    if (!conflict) return;
    const rev = await this.api.getDocument("program", s.name);
    s.session = { ...s.session, conflict: null };
    s.setDocument(rev.document as unknown as Document, rev.revision, null, rev.ports);
    this.history.dropRedo();
    const check = await this.api.check("program", s.name, rev.revision);
    s.setDiagnostics(check.diagnostics);
    s.emit();
    if (!reapply) {
      s.say(`discarded "${conflict.label}"; showing revision ${rev.revision}`);
      return;
    }
    const isUndo = conflict.operations.length === 1 && conflict.operations[0]!.op === "apply_diff";
    try {
      // The same logical operations on the new base; ids the gesture predicted (a new
      // node's box) are predicted again from the new document.
      const result = await this.run(conflict.label, conflict.rebuild ?? conflict.operations, !isUndo);
      if (result) s.say(`"${conflict.label}" re-applied on revision ${rev.revision}: now revision ${result.revision}`);
    } catch {
      s.say(`"${conflict.label}" no longer applies to revision ${rev.revision}; it was dropped`, "error");
    }
  }

  // ---- history ----------------------------------------------------------------------

  async undo(): Promise<void> {
    const entry = this.history.peekUndo();
    if (!entry) return this.store.say("nothing to undo");
    try {
      const r = await this.run(`undo ${entry.label}`, [{ op: "apply_diff", diff: invert(entry.diff) }], false);
      if (r) this.history.undone();
    } catch (err) {
      if (err instanceof ApiError && err.info.rule === "diff_mismatch") {
        this.history.dropUndoTop();
        this.history.dropRedo();
        this.store.say(`cannot undo "${entry.label}": the program changed since`, "error");
      }
    }
  }

  async redo(): Promise<void> {
    const entry = this.history.peekRedo();
    if (!entry) return this.store.say("nothing to redo");
    try {
      const r = await this.run(`redo ${entry.label}`, [{ op: "apply_diff", diff: entry.diff }], false);
      if (r) this.history.redone();
    } catch (err) {
      if (err instanceof ApiError && err.info.rule === "diff_mismatch") this.history.dropRedo();
    }
  }

  /** The diagnostics of a large program's revision, once the server's background check
   * has them; dropped when another revision is shown meanwhile. */
  private async pendingDiagnostics(name: string, revision: number): Promise<void> {
    const check = await this.api.check("program", name, revision).catch(() => null);
    const s = this.store;
    if (check && s.name === name && s.revision === revision) {
      s.setDiagnostics(check.diagnostics);
      s.emit();
    }
  }

  /** Ask the server for the diagnostics of the shown revision. */
  async recheck(): Promise<void> {
    const s = this.store;
    const check = await this.api.check("program", s.name, s.revision);
    s.setDiagnostics(check.diagnostics);
    s.say(check.errors || check.warnings ? `${check.errors} error(s), ${check.warnings} warning(s)` : "no diagnostics");
  }

  // ---- revisions --------------------------------------------------------------------

  async viewRevision(revision: number) {
    await this.open(this.store.name, revision);
  }

  async backToLatest() {
    await this.open(this.store.name);
  }

  async restore(revision: number) {
    const s = this.store;
    const latest = await this.api.getDocument("program", s.name);
    const result = await this.api.restoreRevision("program", s.name, revision, { base_revision: latest.revision });
    this.history.clear();
    s.viewingRevision = null;
    s.setDocument(result.document as unknown as Document, result.revision, result.diagnostics, result.ports);
    s.say(`revision ${revision} restored as revision ${result.revision}`);
  }

  // ---- tabs and selection -----------------------------------------------------------

  openTab(tab: string) {
    const s = this.store;
    if (!s.part(tab)) return;
    const tabs = s.session.tabs.includes(tab) ? s.session.tabs : [...s.session.tabs, tab];
    s.session = { ...s.session, tabs, activeTab: tab, selection: new Set() };
    s.rederive();
    s.emit();
  }

  closeTab(tab: string) {
    const s = this.store;
    if (tab === "program") return;
    const tabs = s.session.tabs.filter((t) => t !== tab);
    s.session = { ...s.session, tabs, activeTab: s.session.activeTab === tab ? "program" : s.session.activeTab };
    s.rederive();
    s.emit();
  }

  /** The tab of the implementation of an instance, device or action (its function or
   * device type, in the document or an imported library), if it is composite. */
  implementationTab(node: NodeRecord): string | null {
    const s = this.store;
    const part = s.part(node.part);
    if (!part || !s.ws) return null;
    const home = s.ws.home(part);
    let el: DataFlowNode | undefined;
    if (node.kind === "action") {
      const action = part.controlflow.nodes.find((n) => n.id === node.element);
      const first = action && action.kind === "action" ? action.instances[0] : undefined;
      el = part.dataflow.nodes.find((n) => n.id === first);
    } else el = part.dataflow.nodes.find((n) => n.id === node.element);
    if (!el || (el.kind !== "instance" && el.kind !== "device")) return null;
    const resolved = el.kind === "instance" ? s.ws.func(home, el.function) : s.ws.deviceType(home, el.device_type);
    if (!resolved || resolved.decl.implementation?.kind !== "composite") return null;
    const key = `${el.kind === "instance" ? "function" : "device_type"}:${resolved.decl.id}`;
    const lib = resolved.library;
    return lib ? `lib:${lib}:${key}` : key;
  }

  select(ids: Iterable<string>) {
    this.store.select(ids);
  }

  selectAll(view: string) {
    const v = this.store.view(view);
    this.store.select([
      ...v.nodes.filter((n) => n.kind !== "path").map((n) => n.id),
      ...v.connections.flatMap((c) => c.sinks.map((_, k) => `${c.id}#${k}`)),
    ]);
  }

  /** Select and reveal the element a diagnostic is about, in its view and tab. */
  reveal(d: Diagnostic) {
    const s = this.store;
    const view = d.ref.view;
    const element = d.ref.element;
    if (!view || !element || !s.ws) return;
    const part = s.ws.partOfView(view);
    if (!part) return;
    const tab = partId(part);
    if (!s.session.tabs.includes(tab)) this.openTab(tab);
    const id = `${view}/${element}`;
    const rec = s.records.get(id);
    const sel = rec?.typeName === "connection" ? rec.sinks.map((_, k) => `${id}#${k}`) : [id];
    s.session = {
      ...s.session,
      activeTab: tab,
      selection: new Set(sel),
      reveal: { view, element, seq: (s.session.reveal?.seq ?? 0) + 1 },
    };
    s.emit();
  }

  // ---- connecting (the tool state lives in tools/; this is the rule and the command) --

  validate(attempt: Attempt) {
    return validateConnection(this.store, attempt);
  }

  async connect(attempt: Attempt, choice?: SubPort): Promise<void> {
    const verdict = this.validate(attempt);
    const s = this.store;
    if (!verdict.ok) {
      s.say(`connection refused: ${verdict.reason}`, "error");
      return;
    }
    if (verdict.choices && !choice) {
      // A structured port met one of its element types: the user picks the element
      // (the sub-port picker, ui/SubPortPicker.tsx), or the only one is taken.
      if (verdict.choices.length === 1) return this.connect(attempt, verdict.choices[0]);
      s.patchSession({ subport: { attempt, choices: verdict.choices } });
      return;
    }
    let { source, sourceHandle, target, targetHandle } = attempt;
    if (sourceHandle.startsWith("in")) [source, sourceHandle, target, targetHandle] = [target, targetHandle, source, sourceHandle];
    const a = s.node(source)!;
    const b = s.node(target)!;
    if (a.viewKind === "controlflow") {
      await this.run(`connect ${a.label}`, [
        { op: "connect_flow", view: a.view, source: { node: a.element, port: sourceHandle.slice(4) }, target: b.element },
      ]);
      return;
    }
    const src = endpoint(a.element, sourceHandle);
    const sink = endpoint(b.element, targetHandle);
    if (choice?.side === "source") src.path = [...(src.path ?? []), ...choice.path];
    if (choice?.side === "sink") sink.path = [...(sink.path ?? []), ...choice.path];
    const existing = s.view(a.view).connections.find(
      (c) => c.source.node === a.id && JSON.stringify(c.source.path) === JSON.stringify(src.path),
    );
    const op: Operation = existing
      ? { op: "add_sink", view: a.view, connection: existing.element, sink }
      : { op: "connect", view: a.view, source: src, sinks: [sink] };
    await this.run(`connect ${a.label} → ${b.label}`, [op]);
  }

  /** Expand (docs/language.md §7.4): a connection of a structured type becomes one
   * connection per element or field, same source and sinks one step deeper. */
  async expand(edgeId: string) {
    const s = this.store;
    const rec = s.records.get(edgeId.split("#")[0]!);
    if (!rec || rec.typeName !== "connection" || rec.control) return;
    const ws = s.ws!;
    const part = ws.partOfView(rec.view)!;
    const home = ws.home(part);
    const port = s.port(rec.source.node, rec.source.handle);
    const srcNode = s.node(rec.source.node)!;
    const type = port ? typeAtPath(ws, home, port.typeKey, port.name ? rec.source.path.slice(1) : rec.source.path) : null;
    const elements = type ? parts(ws, home, type, srcNode.kind === "instance" ? openLength(ws, home, srcNode) : null) : [];
    if (!elements.length) return s.say("only a connection of a record or array type (of known length) expands", "error");
    const el = (e: string) => e.slice(e.indexOf("/") + 1);
    const ops: Operation[] = [{ op: "disconnect", view: rec.view, connection: rec.element }];
    for (const e of elements) {
      ops.push({
        op: "connect",
        view: rec.view,
        source: { node: el(rec.source.node), path: [...rec.source.path, e.step] },
        sinks: rec.sinks.map((k) => ({ node: el(k.node), path: [...k.path, e.step] })),
      });
    }
    await this.run(`expand ${rec.label || "connection"}`, ops);
  }

  /** Compress: the element connections from one structured source into the same sinks,
   * covering every element, become one connection of the whole. */
  async compress(edgeId: string) {
    const s = this.store;
    const rec = s.records.get(edgeId.split("#")[0]!);
    if (!rec || rec.typeName !== "connection" || rec.control || !rec.source.path.length) return;
    const parent = rec.source.path.slice(0, -1);
    const last = (p: readonly (string | number)[]) => JSON.stringify(p.slice(0, -1));
    const siblings = s.view(rec.view).connections.filter(
      (c) =>
        c.source.node === rec.source.node &&
        last(c.source.path) === JSON.stringify(parent) &&
        c.sinks.length === rec.sinks.length &&
        c.sinks.every((k, i) => k.node === rec.sinks[i]!.node && last(k.path) === last(rec.sinks[i]!.path) && k.path.at(-1) === c.source.path.at(-1)),
    );
    const ws = s.ws!;
    const part = ws.partOfView(rec.view)!;
    const home = ws.home(part);
    const port = s.port(rec.source.node, rec.source.handle);
    const srcNode = s.node(rec.source.node)!;
    const type = port ? typeAtPath(ws, home, port.typeKey, port.name ? parent.slice(1) : parent) : null;
    const elements = type ? parts(ws, home, type, srcNode.kind === "instance" ? openLength(ws, home, srcNode) : null) : [];
    const covered = new Set(siblings.map((c) => JSON.stringify(c.source.path.at(-1))));
    if (!elements.length || !elements.every((e) => covered.has(JSON.stringify(e.step)))) {
      return s.say("compress joins element connections that cover every element of the same source into the same sinks", "error");
    }
    const el = (e: string) => e.slice(e.indexOf("/") + 1);
    const ops: Operation[] = siblings.map((c) => ({ op: "disconnect", view: rec.view, connection: c.element }));
    ops.push({
      op: "connect",
      view: rec.view,
      source: { node: el(rec.source.node), path: parent },
      sinks: rec.sinks.map((k) => ({ node: el(k.node), path: k.path.slice(0, -1) })),
    });
    await this.run("compress connections", ops);
  }

  /** The element the user picked in the sub-port picker (null: cancelled). */
  async pickSubPort(choice: SubPort | null): Promise<void> {
    const pending = this.store.session.subport;
    this.store.patchSession({ subport: null });
    if (pending && choice) await this.connect(pending.attempt, choice);
  }

  // ---- adding -----------------------------------------------------------------------

  /** Drop a palette item onto a view at a point (flow coordinates). */
  async drop(item: PaletteItem, view: string, at: Point): Promise<string[] | null> {
    const s = this.store;
    const part = s.ws?.partOfView(view);
    if (!part || part.doc) {
      s.say("this part is read-only", "error");
      return null;
    }
    const inControl = part.controlflow.id === view;
    const df = part.dataflow.id;
    const cf = part.controlflow.id;
    if (item.kind === "flow" && !inControl) {
      s.say(`a ${item.label.toLowerCase()} belongs in the control-flow view: drop it there`, "error");
      return null;
    }
    const box = { x: Math.round(at.x), y: Math.round(at.y) };
    const result = await this.run(`add ${item.label}`, () => {
      const ids = new IdPredictor(s.doc!);
      const ops: Operation[] = [];
      // The element made in the other view as the counterpart of this drop gets a place
      // there too (never none): data flow grows to the right, control flow downwards.
      const start = item.kind === "function" || item.kind === "flow" ? this.placeUnplacedStart(cf, ops, inControl ? { x: box.x, y: box.y - 100 } : { x: 40, y: 40 }) : null;
      const place = (other: string, element: string) => {
        const spot = other === cf && start ? { x: start.x, y: start.y + 100 } : this.freeSpot(other, other === cf ? "below" : "right");
        ops.push({ op: "set_box", view: other, element, box: spot });
      };
      if ((item.kind === "function" || item.kind === "device") && item.library && !s.doc!.imports.some((i) => i.library === item.library)) {
        ops.push({ op: "add_import", library: item.library, version: s.libraries.get(item.library)?.version ?? "" });
      }
      if (item.kind === "function") {
        const generic = item.generic ? defaultGeneric(ids) : null;
        const inst = ids.take("i");
        const action = ids.take("a");
        ops.push({ op: "add_instance", view: df, function: item.ref, generic, attributes: {} });
        ops.push({ op: "set_box", view: inControl ? cf : df, element: inControl ? action : inst, box });
        if (inControl) place(df, inst);
        else place(cf, action);
      } else if (item.kind === "device") {
        const dev = ids.take("d");
        ops.push({ op: "add_device", view: df, device_type: item.ref, attributes: {} });
        if (!inControl) ops.push({ op: "set_box", view: df, element: dev, box });
        else place(df, dev);
      } else if (item.kind === "variable") {
        const v = ids.take("v");
        ops.push({ op: "add_variable", view: df, type: "REAL", name: this.freshName(part.dataflow.nodes, "v") });
        if (!inControl) ops.push({ op: "set_box", view: df, element: v, box });
        else place(df, v);
      } else if (item.kind === "constant") {
        const k = ids.take("k");
        ops.push({ op: "add_constant", view: df, type: "REAL", value: 0.0 });
        if (!inControl) ops.push({ op: "set_box", view: df, element: k, box });
        else place(df, k);
      } else {
        const id = ids.take(FLOW_PREFIX[item.node.kind] ?? "x");
        ops.push({ op: "add_flow_node", view: cf, node: item.node });
        ops.push({ op: "set_box", view: cf, element: id, box });
      }
      return ops;
    });
    return result ? result.created : null;
  }

  /** A free place in a view for an element the user did not place: right of everything
   * at the top (data flow), or below the lowest node at its left edge (control flow). */
  freeSpot(view: string, where: "right" | "below"): { x: number; y: number } {
    const s = this.store;
    const boxes = [...s.view(view).layout.values()]
      .filter((b) => b.stored)
      .map((b) => {
        const rec = s.node(`${view}/${b.element}`);
        return { x: b.x, y: b.y, w: b.w ?? rec?.width ?? 150, h: b.h ?? rec?.height ?? 60 };
      });
    if (!boxes.length) return { x: 40, y: 40 };
    if (where === "right") {
      return { x: Math.round(Math.max(...boxes.map((b) => b.x + b.w)) + 60), y: Math.round(Math.min(...boxes.map((b) => b.y))) };
    }
    const low = boxes.reduce((a, b) => (b.y + b.h > a.y + a.h ? b : a));
    return { x: Math.round(low.x), y: Math.round(low.y + low.h + 50) };
  }

  /** A control flow whose start has no box yet (a new program) gets one at `at`, so that
   * what follows it is drawn below it; the box given, or null when it had one. */
  private placeUnplacedStart(cf: string, ops: Operation[], at: { x: number; y: number }) {
    const v = this.store.view(cf);
    const start = v.nodes.find((n) => n.kind === "start" && n.scope === null);
    if (!start || v.layout.get(start.element)?.stored || [...v.layout.values()].some((b) => b.stored)) return null;
    const box = { x: Math.round(at.x), y: Math.round(at.y) };
    ops.push({ op: "set_box", view: cf, element: start.element, box });
    return box;
  }

  private freshName(nodes: DataFlowNode[], stem: string): string {
    const names = new Set(nodes.map((n) => ("name" in n ? n.name : null)));
    for (let k = 1; ; k++) if (!names.has(`${stem}${k}`)) return `${stem}${k}`;
  }

  // ---- moving -----------------------------------------------------------------------

  /** Store the boxes of moved nodes (one gesture). Moving a parallel block moves what
   * its paths hold. */
  async move(view: string, moves: { element: string; x: number; y: number }[]) {
    const s = this.store;
    const v = s.view(view);
    const part = s.ws?.partOfView(view);
    if (!part || part.doc || !moves.length) return;
    const ops: Operation[] = [];
    const seen = new Set<string>();
    const put = (element: string, x: number, y: number) => {
      if (seen.has(element)) return;
      seen.add(element);
      const old = v.layout.get(element);
      ops.push({ op: "set_box", view, element, box: { x: Math.round(x), y: Math.round(y), w: old?.w ?? null, h: old?.h ?? null } });
    };
    for (const m of moves) {
      const old = v.layout.get(m.element);
      put(m.element, m.x, m.y);
      const node = part.controlflow.nodes.find((n) => n.id === m.element);
      if (node?.kind === "parallel" && old) {
        const dx = m.x - old.x;
        const dy = m.y - old.y;
        for (const inner of this.descendants(part.controlflow.nodes, node.id)) {
          const b = v.layout.get(inner);
          if (b) put(inner, b.x + dx, b.y + dy);
        }
      }
    }
    await this.run(moves.length === 1 ? "move" : `move ${moves.length} nodes`, ops);
  }

  private descendants(nodes: ControlFlowNode[], parallel: string): string[] {
    const out: string[] = [];
    const p = nodes.find((n) => n.id === parallel);
    if (!p || p.kind !== "parallel") return out;
    for (const path of p.paths) {
      for (const n of nodes.filter((x) => x.scope === path.id)) {
        out.push(n.id);
        if (n.kind === "parallel") out.push(...this.descendants(nodes, n.id));
      }
    }
    return out;
  }

  // ---- deleting ---------------------------------------------------------------------

  /** The operations that delete the selected elements of a view. */
  deleteOps(view: string, selection: ReadonlySet<string>): Operation[] {
    const s = this.store;
    const v = s.view(view);
    const part = s.ws?.partOfView(view);
    if (!part) return [];
    const control = part.controlflow.id === view;
    const ops: Operation[] = [];
    const removed = new Set<string>();
    for (const n of v.nodes) {
      if (!selection.has(n.id) || n.kind === "start") continue;
      if (n.kind === "path") {
        const par = n.parent ? s.node(n.parent) : null;
        if (par && !selection.has(par.id)) ops.push({ op: "remove_path", view, node: par.element, path: n.element });
        continue;
      }
      ops.push({ op: "remove_node", view, node: n.element });
      removed.add(n.id);
    }
    for (const c of v.connections) {
      const picked = c.sinks.map((_, k) => selection.has(`${c.id}#${k}`));
      if (!picked.some(Boolean)) continue;
      if (control) {
        if (!removed.has(c.source.node) && !removed.has(c.sinks[0]!.node)) ops.push({ op: "disconnect_flow", view, connection: c.element });
        continue;
      }
      if (removed.has(c.source.node)) continue;
      if (picked.every(Boolean)) ops.push({ op: "disconnect", view, connection: c.element });
      else {
        c.sinks.forEach((sink, k) => {
          if (picked[k] && !removed.has(sink.node)) {
            ops.push({ op: "remove_sink", view, connection: c.element, sink: { node: elementOf(sink.node), path: sink.path } });
          }
        });
      }
    }
    return ops;
  }

  async deleteSelection(view?: string) {
    const s = this.store;
    const sel = s.session.selection;
    const views = view ? [view] : [...new Set([...sel].map((id) => id.slice(0, id.indexOf("/"))))];
    const ops = views.flatMap((v) => this.deleteOps(v, sel));
    if (!ops.length) return s.say("nothing selected to delete");
    // What the other view loses with it (an instance's action, an action's instances):
    // said in the status bar, with Undo, never silently.
    const part = s.ws?.partOfView(views[0]!);
    const others = part ? [part.dataflow.id, part.controlflow.id].filter((v) => !views.includes(v)) : [];
    const before = new Map(others.flatMap((v) => s.view(v).nodes.map((n) => [n.id, n.label] as const)));
    const done = await this.run(ops.length === 1 ? `delete ${ops[0]!.op === "remove_node" ? "node" : "connection"}` : `delete ${ops.length} elements`, ops);
    s.select([]);
    if (!done || !others.length) return;
    const after = new Set(others.flatMap((v) => s.view(v).nodes.map((n) => n.id)));
    const gone = [...before].filter(([id]) => !after.has(id)).map(([, label]) => label || "(unnamed)");
    if (gone.length) {
      const where = others[0] === part!.controlflow.id ? "control flow" : "data flow";
      s.say(`deleted; also removed in the ${where}: ${gone.join(", ")} — Ctrl+Z undoes both`);
      s.session = { ...s.session, status: { ...s.session.status!, undo: true } };
      s.emit();
    }
  }

  // ---- data-flow editing ------------------------------------------------------------

  /** Insert a variable into a connection (an edge `conn#k`): splits data triggering. */
  async insertVariable(edgeId: string) {
    const s = this.store;
    const conn = s.records.get(edgeId.split("#")[0]!) as ConnectionRecord | undefined;
    if (!conn || conn.control) return;
    const port = s.port(conn.source.node, conn.source.handle);
    const part = s.ws!.partOfView(conn.view)!;
    const type = port?.type ?? "REAL";
    await this.run("insert variable", [
      { op: "insert_variable", view: conn.view, connection: conn.element, type, name: this.freshName(part.dataflow.nodes, "v") },
    ]);
  }

  async rename(view: string | null, element: string, name: string) {
    await this.run(`rename to ${name}`, [{ op: "rename", view, element, name }]);
  }

  async setAttribute(view: string, node: string, name: string, value: string | null) {
    await this.run(`set ${name}`, [{ op: "set_attribute", view, node, name, value }]);
  }

  // ---- copy / paste -----------------------------------------------------------------

  copy(view: string, forCut = false): boolean {
    const s = this.store;
    const part = s.ws?.partOfView(view);
    if (!part) return false;
    const sel = s.session.selection;
    const v = s.view(view);
    const boxes: Record<string, Point> = {};
    const nodes: DataFlowNode[] = [];
    const flow: ClipboardGroup["flow"] = [];
    const elements = new Set(v.nodes.filter((n) => sel.has(n.id)).map((n) => n.element));
    if (part.dataflow.id === view) {
      for (const n of part.dataflow.nodes) if (elements.has(n.id)) nodes.push(structuredClone(n));
    } else {
      for (const n of part.controlflow.nodes) {
        if (!elements.has(n.id)) continue;
        const b = v.layout.get(n.id);
        if (n.kind === "action") {
          for (const i of n.instances) {
            const inst = part.dataflow.nodes.find((x) => x.id === i);
            if (inst) nodes.push(structuredClone(inst));
          }
        } else if (n.kind === "source") flow.push({ kind: "source", spec: { kind: "source", trigger: n.trigger }, at: b ?? { x: 0, y: 0 } });
        else if (n.kind === "terminal") flow.push({ kind: "terminal", spec: { kind: "terminal", event: n.event }, at: b ?? { x: 0, y: 0 } });
        else if (n.kind === "end") flow.push({ kind: "end", spec: { kind: "end" }, at: b ?? { x: 0, y: 0 } });
        else if (n.kind === "case") flow.push({ kind: "case", spec: { kind: "case", branches: n.branches.map((x) => x.condition) }, at: b ?? { x: 0, y: 0 } });
      }
    }
    const dfLayout = s.view(part.dataflow.id).layout;
    for (const n of nodes) {
      const b = dfLayout.get(n.id);
      if (b) boxes[n.id] = { x: b.x, y: b.y };
    }
    const ids = new Set(nodes.map((n) => n.id));
    const connections = part.dataflow.connections
      .filter((c) => ids.has(c.source.node) && c.sinks.some((k) => ids.has(k.node)))
      .map((c) => ({ source: c.source, sinks: c.sinks.filter((k) => ids.has(k.node)) }));
    if (!nodes.length && !flow.length) {
      s.say("select blocks to copy");
      return false;
    }
    const external = part.dataflow.connections
      .map((c) => ({ source: c.source, sinks: c.sinks.filter((k) => ids.has(k.node) !== ids.has(c.source.node)) }))
      .filter((c) => c.sinks.length > 0); // only the sinks across the edge of the group
    this.clipboard = { nodes, connections, boxes, flow, external: forCut ? external : undefined };
    s.say(`copied ${nodes.length + flow.length} element(s)`);
    return true;
  }

  async cut(view: string) {
    if (this.copy(view, true)) await this.deleteSelection(view);
  }

  /** Paste the clipboard into the active part, offset; one request, one history entry
   * (the ids the server will hand out are predicted so connections and boxes can name
   * the new elements). */
  async paste(view: string, at?: Point) {
    const s = this.store;
    const clip = this.clipboard;
    const part = s.ws?.partOfView(view);
    if (!clip || !part || part.doc) return;
    const df = part.dataflow.id;
    const cf = part.controlflow.id;
    // Each paste lands below the group by its own height (and a little right), one step
    // further each time: never on the originals.
    const ys = [...Object.values(clip.boxes), ...clip.flow.map((f) => f.at)].map((b) => b.y);
    const height = ys.length ? Math.max(...ys) - Math.min(...ys) + 100 : 100;
    const k = (clip.pasted ?? 0) + 1;
    const offset = at ?? { x: 30 * k, y: height * k };
    const restore = clip.external && !clip.pasted ? clip.external : [];
    clip.pasted = k;
    const actionBoxes = new Map<string, Point>(); // pasted instance → its action's box
    const cfLayout = s.view(cf).layout;
    for (const n of clip.nodes) {
      const action = part.controlflow.nodes.find((a) => a.kind === "action" && a.instances.includes(n.id));
      const b = action ? cfLayout.get(action.id) : undefined;
      if (b) actionBoxes.set(n.id, { x: b.x + offset.x, y: b.y + offset.y });
    }
    await this.run("paste", () => {
      const ids = new IdPredictor(s.doc!);
      const ops: Operation[] = [];
      const map = new Map<string, string>();
      const names = new Set(part.dataflow.nodes.map((n) => ("name" in n ? n.name : null)));
      const rename = (name: string) => {
        let k = 2;
        const stem = name.replace(/\d+$/, "");
        let candidate = name;
        while (names.has(candidate)) candidate = `${stem}${k++}`;
        names.add(candidate);
        return candidate;
      };
      const actions: [string, Point][] = [];
      for (const n of clip.nodes) {
        if (n.kind === "instance") {
          map.set(n.id, ids.take("i"));
          const action = ids.take("a");
          actions.push([action, actionBoxes.get(n.id) ?? this.freeSpot(cf, "below")]);
          const generic = n.generic
            ? {
                inputs: n.generic.inputs.map((p) => ({ ...p, id: ids.fresh("g") })),
                outputs: n.generic.outputs.map((o) => ({ ...o, port: { ...o.port, id: ids.fresh("g") } })),
              }
            : null;
          ops.push({ op: "add_instance", view: df, function: n.function, name: rename(n.name), attributes: n.attributes ?? {}, array_length: n.array_length ?? null, generic });
        } else if (n.kind === "device") {
          map.set(n.id, ids.take("d"));
          ops.push({ op: "add_device", view: df, device_type: n.device_type, name: rename(n.name), attributes: n.attributes ?? {} });
        } else if (n.kind === "variable") {
          map.set(n.id, ids.take("v"));
          ops.push({ op: "add_variable", view: df, type: n.type, name: n.name ? rename(n.name) : null, initial: n.initial ?? null });
        } else if (n.kind === "constant") {
          map.set(n.id, ids.take("k"));
          ops.push({ op: "add_constant", view: df, type: n.type, value: n.value });
        }
      }
      for (const c of clip.connections) {
        const src = map.get(c.source.node);
        const sinks = c.sinks.map((k) => ({ node: map.get(k.node)!, path: k.path ?? [] }));
        if (!src || sinks.some((k) => !k.node)) continue;
        ids.take("c");
        ops.push({ op: "connect", view: df, source: { node: src, path: c.source.path ?? [] }, sinks });
      }
      // Cut and paste: the wires to what stayed in place come back (the other end still
      // exists; a sink now fed otherwise is refused by the server and the paste with it).
      const present = new Set(part.dataflow.nodes.map((n) => n.id));
      for (const c of restore) {
        const end = (e: Endpoint) => ({ node: map.get(e.node) ?? (present.has(e.node) ? e.node : ""), path: e.path ?? [] });
        const src = end(c.source);
        const sinks = c.sinks.map(end);
        if (!src.node || sinks.some((k) => !k.node)) continue;
        ids.take("c");
        ops.push({ op: "connect", view: df, source: src, sinks });
      }
      for (const [old, b] of Object.entries(clip.boxes)) {
        const id = map.get(old);
        if (id) ops.push({ op: "set_box", view: df, element: id, box: { x: Math.round(b.x + offset.x), y: Math.round(b.y + offset.y) } });
      }
      for (const [action, b] of actions) ops.push({ op: "set_box", view: cf, element: action, box: { x: Math.round(b.x), y: Math.round(b.y) } });
      for (const f of clip.flow) {
        const id = ids.take(FLOW_PREFIX[f.kind] ?? "x");
        ops.push({ op: "add_flow_node", view: cf, node: f.spec as never });
        ops.push({ op: "set_box", view: cf, element: id, box: { x: f.at.x + offset.x, y: f.at.y + offset.y } });
      }
      return ops;
    });
  }

  // ---- layout -----------------------------------------------------------------------

  async applyLayout(view: string, positions: Map<string, Point>) {
    const ops: Operation[] = [];
    for (const [element, p] of positions) {
      ops.push({ op: "set_box", view, element, box: { x: Math.round(p.x), y: Math.round(p.y) } });
    }
    await this.run("auto-layout", ops);
  }

  /** Merge two gestures' diffs into one history entry (used by composite commands). */
  mergeLast(label: string) {
    const a = this.history.peekUndo();
    if (!a) return;
    this.history.dropUndoTop();
    const b = this.history.peekUndo();
    if (!b) {
      this.history.push(a);
      return;
    }
    this.history.dropUndoTop();
    this.history.push({ label, diff: concat(b.diff, a.diff) });
  }
}

/** This page's author name: kept in the tab's session storage, so that a reload of the
 * tab is the same author (and finds its undo history) while another tab is another. */
function pageAuthor(): string {
  const fresh = `editor-${Math.random().toString(36).slice(2, 8)}`;
  try {
    const kept = globalThis.sessionStorage?.getItem("dualflow.author");
    if (kept && /^editor-[a-z0-9]{1,12}$/.test(kept)) return kept;
    globalThis.sessionStorage?.setItem("dualflow.author", fresh);
  } catch {
    // no storage (headless tests, a locked-down browser): one name per page
  }
  return fresh;
}
