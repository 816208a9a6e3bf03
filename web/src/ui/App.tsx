// The editor's page: menu bar, palette, tabs, both views of the open part side by side,
// inspector, diagnostics; a start page when no program is open.
import { useCallback, useEffect, useMemo, useState, type ReactNode } from "react";
import type { DocumentSummary, RevisionInfo } from "../api/client";
import { paletteOf, type PaletteItem } from "../engine/palette";
import { useEditor, useVersion } from "./context";
import { Diagnostics } from "./Diagnostics";
import { ImportCFunction } from "./ImportC";
import { Dock, type DockTab } from "./Dock";
import { FlowView, type Menu } from "./FlowView";
import { Inspector } from "./Inspector";
import { MenuBar, useMenus, useShortcuts } from "./MenuBar";
import { Palette, viewCentre } from "./Palette";
import { SubPortPicker } from "./SubPortPicker";
import { Tabs } from "./Tabs";

type Dialog =
  | { kind: "new" }
  | { kind: "open" }
  | { kind: "import" }
  | { kind: "cimport" }
  | { kind: "revisions" }
  | { kind: "about" }
  | { kind: "shortcuts" }
  | { kind: "insert"; what: "function" | "device" };

function Modal({ title, children, onClose }: { title: string; children: ReactNode; onClose: () => void }) {
  // Esc closes the dialog (a field inside that handles Esc itself stops it first).
  useEffect(() => {
    const onKey = (e: KeyboardEvent) => e.key === "Escape" && onClose();
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, [onClose]);
  return (
    <div className="modal-back" onClick={onClose}>
      <div className="modal" role="dialog" aria-label={title} onClick={(e) => e.stopPropagation()}>
        <header>
          {title}
          <button className="close" onClick={onClose} aria-label="Close">×</button>
        </header>
        {children}
      </div>
    </div>
  );
}

export function programPath(name: string) {
  return `/edit/${encodeURIComponent(name)}`;
}

function NewProgram({ onDone }: { onDone: () => void }) {
  const { editor } = useEditor();
  const [name, setName] = useState("");
  const [error, setError] = useState("");
  const create = async () => {
    try {
      await editor.create(name.trim());
      window.history.pushState(null, "", programPath(name.trim()));
      onDone();
    } catch (e) {
      setError(e instanceof Error ? e.message : String(e));
    }
  };
  return (
    <form onSubmit={(e) => { e.preventDefault(); void create(); }}>
      <label className="field">
        <span>name</span>
        <input autoFocus value={name} onChange={(e) => setName(e.target.value)} placeholder="MyProgram" data-testid="new-program-name" />
      </label>
      {error && <p className="error">{error}</p>}
      <button type="submit" data-testid="new-program-create" disabled={!/^[A-Za-z_][A-Za-z0-9_]*$/.test(name.trim())}>Create</button>
    </form>
  );
}

function ProgramList({ onDone }: { onDone: () => void }) {
  const { editor } = useEditor();
  const [list, setList] = useState<DocumentSummary[] | null>(null);
  useEffect(() => {
    void editor.api.listPrograms().then(setList);
  }, [editor]);
  return (
    <ul className="programs" data-testid="program-list">
      {list === null && <li>loading…</li>}
      {list?.map((p) => (
        <li key={p.name}>
          <a href={programPath(p.name)} onClick={(e) => {
            e.preventDefault();
            window.history.pushState(null, "", programPath(p.name));
            void editor.open(p.name).then(onDone);
          }}>{p.name}</a>{" "}
          <span className="muted">revision {p.latest_revision}</span>
        </li>
      ))}
      {list?.length === 0 && <li>no programs yet</li>}
    </ul>
  );
}

function ImportJson({ onDone }: { onDone: () => void }) {
  const { editor } = useEditor();
  const [error, setError] = useState("");
  return (
    <div>
      <input type="file" accept=".json,application/json" onChange={async (e) => {
        const file = e.target.files?.[0];
        if (!file) return;
        try {
          const name = await editor.importDocument(JSON.parse(await file.text()) as Record<string, unknown>);
          window.history.pushState(null, "", programPath(name));
          onDone();
        } catch (err) {
          setError(err instanceof Error ? err.message : String(err));
        }
      }} />
      {error && <p className="error">{error}</p>}
    </div>
  );
}

function Revisions({ onDone }: { onDone: () => void }) {
  const { editor } = useEditor();
  const s = editor.store;
  const [list, setList] = useState<RevisionInfo[] | null>(null);
  useEffect(() => {
    void editor.api.listRevisions("program", s.name).then((l) => setList([...l].reverse()));
  }, [editor, s.name]);
  return (
    <table className="revisions" data-testid="revision-list">
      <tbody>
        {list?.map((r) => (
          <tr key={r.revision} className={r.revision === s.revision ? "current" : ""} data-revision={r.revision}>
            <td>{r.revision}</td>
            <td>{r.change}{r.restored_from ? ` of ${r.restored_from}` : ""}</td>
            <td>{r.operation_count} op(s)</td>
            <td className="muted">{new Date(r.created_at).toLocaleString()}</td>
            <td>
              <button onClick={() => void editor.viewRevision(r.revision).then(onDone)}>View</button>{" "}
              <button onClick={() => void editor.restore(r.revision).then(onDone)} data-testid={`restore-${r.revision}`}>Restore</button>
            </td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}

function InsertPicker({ what, onDone }: { what: "function" | "device"; onDone: () => void }) {
  const { editor } = useEditor();
  const s = editor.store;
  const [query, setQuery] = useState("");
  const q = query.trim().toLowerCase();
  const items = (s.ws ? paletteOf(s.ws).flatMap((g) => g.items).filter((i) => i.kind === what) : [])
    .filter((i) => !q || ("ref" in i ? i.ref : i.label).toLowerCase().includes(q) || i.doc.toLowerCase().includes(q));
  const place = (item: PaletteItem) => {
    const part = s.activePart();
    if (!part) return;
    const view = part.dataflow.id;
    void editor.drop(item, view, viewCentre(view));
    onDone();
  };
  return (
    <>
      <input type="search" className="picker-search" placeholder="Search…" autoFocus value={query} data-testid="picker-search"
        onChange={(e) => setQuery(e.target.value)}
        onKeyDown={(e) => {
          if (e.key === "Enter" && items[0]) place(items[0]);
        }} />
      <ul className="picker">
        {items.map((i) => (
          <li key={"ref" in i ? i.ref : i.label}><button onClick={() => place(i)}>{"ref" in i ? i.ref : i.label}</button> <span className="muted">{i.doc}</span></li>
        ))}
      </ul>
    </>
  );
}

function Shortcuts({ menus }: { menus: ReturnType<typeof useMenus> }) {
  return (
    <table className="shortcuts">
      <tbody>
        {menus.flatMap(([m, items]) => items.filter((i) => i.shortcut).map((i) => (
          <tr key={`${m}-${i.label}`}><td>{m}</td><td>{i.label}</td><td><kbd>{i.shortcut}</kbd></td></tr>
        )))}
      </tbody>
    </table>
  );
}

function Banners() {
  const { editor } = useEditor();
  useVersion();
  const s = editor.store;
  const c = s.session.conflict;
  return (
    <>
      {c && (
        c.clashes && c.clashes.length ? (
          <div className="banner conflict" role="alert" data-testid="conflict" data-clash="true">
            Another editor changed the same {c.clashes.length === 1 ? "field" : "fields"} (now revision {c.currentRevision}):
            {c.clashes.map((k) => (
              <span key={k.what} className="clash" data-testid="clash"> {k.what}: theirs <b data-testid="clash-theirs">{k.theirs}</b>, mine <b data-testid="clash-mine">{k.mine}</b>.</span>
            ))}
            <button data-testid="conflict-keep-mine" onClick={() => void editor.resolveConflict(true)}>Keep mine</button>
            <button data-testid="conflict-keep-theirs" onClick={() => void editor.resolveConflict(false)}>Keep theirs</button>
          </div>
        ) : (
          <div className="banner conflict" role="alert" data-testid="conflict">
            The program changed elsewhere (now revision {c.currentRevision}); your change “{c.label}” was not saved.
            <button data-testid="conflict-reapply" onClick={() => void editor.resolveConflict(true)}>Re-apply my change on revision {c.currentRevision}</button>
            <button data-testid="conflict-discard" onClick={() => void editor.resolveConflict(false)}>Discard it and reload</button>
          </div>
        )
      )}
      {s.viewingRevision !== null && (
        <div className="banner revision" data-testid="viewing-revision">
          Revision {s.viewingRevision}, read-only.
          <button onClick={() => void editor.restore(s.viewingRevision!)}>Restore this revision</button>
          <button onClick={() => void editor.backToLatest()}>Back to the latest</button>
        </div>
      )}
    </>
  );
}

function Status() {
  const { editor } = useEditor();
  useVersion();
  const s = editor.store;
  return (
    <footer className="status">
      <span data-testid="revision">{s.doc ? `${s.name} · revision ${s.revision}` : ""}</span>
      <span data-testid="status" className={s.session.status?.tone ?? ""}>{s.session.busy ? "saving…" : (s.session.status?.text ?? "")}</span>
      {!s.session.busy && s.session.status?.undo && editor.history.canUndo && (
        <button className="link" data-testid="status-undo" onClick={() => void editor.undo()}>Undo</button>
      )}
    </footer>
  );
}

export function App() {
  const { editor } = useEditor();
  useVersion();
  const s = editor.store;
  const [dialog, setDialog] = useState<Dialog | null>(null);
  const [menu, setMenu] = useState<Menu | null>(null);
  const [dock, setDock] = useState<DockTab | null>(null);
  const [dockTab, setDockTab] = useState<DockTab | null>(null); // the last one shown
  if (dock && dock !== dockTab) setDockTab(dock);
  const close = useCallback(() => setDialog(null), []);
  const dialogs = useMemo(
    () => ({
      newProgram: () => setDialog({ kind: "new" }),
      open: () => setDialog({ kind: "open" }),
      importJson: () => setDialog({ kind: "import" }),
      importC: () => setDialog({ kind: "cimport" }),
      revisions: () => setDialog({ kind: "revisions" }),
      about: () => setDialog({ kind: "about" }),
      shortcuts: () => setDialog({ kind: "shortcuts" }),
      insertFunction: () => setDialog({ kind: "insert", what: "function" }),
      insertDevice: () => setDialog({ kind: "insert", what: "device" }),
      generate: () => setDock("code"),
      run: () => setDock("run"),
    }),
    [],
  );
  const menus = useMenus(dialogs);
  useShortcuts(menus);
  useEffect(() => {
    const onPop = () => {
      const m = /^\/edit\/([^/]+)/.exec(window.location.pathname);
      if (m) void editor.open(decodeURIComponent(m[1]!));
    };
    window.addEventListener("popstate", onPop);
    return () => window.removeEventListener("popstate", onPop);
  }, [editor]);
  // Esc closes the context menu.
  useEffect(() => {
    if (!menu) return;
    const onKey = (e: KeyboardEvent) => e.key === "Escape" && setMenu(null);
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, [menu]);
  const part = s.activePart();
  return (
    <div className="app" onClick={() => setMenu(null)}>
      <MenuBar menus={menus} />
      {s.doc && part ? (
        <div className="main">
          <Palette />
          <div className="center">
            <Tabs />
            <Banners />
            <div className="views">
              <FlowView key={part.dataflow.id} view={part.dataflow.id} title="Data flow" onMenu={setMenu} onInsert={dialogs.insertFunction} />
              <FlowView key={part.controlflow.id} view={part.controlflow.id} title="Control flow" onMenu={setMenu} onInsert={dialogs.insertFunction} />
            </div>
            <Diagnostics />
          </div>
          <Inspector />
        </div>
      ) : (
        <div className="start">
          <h1>Dualflow</h1>
          <p>Draw each program part twice — what is computed from what, and when — and keep both views consistent.</p>
          <button onClick={dialogs.newProgram} data-testid="start-new">New program…</button>
          <h2>Programs</h2>
          <ProgramList onDone={close} />
        </div>
      )}
      {/* The dock spans the width under palette, views and inspector, like an IDE's. */}
      {s.doc && part && dockTab && (
        <Dock key={s.name} tab={dockTab} open={dock !== null} onTab={setDock} onClose={() => setDock(null)} />
      )}
      <Status />
      <SubPortPicker />
      {menu && (
        <div className="context-menu" style={{ left: menu.x, top: menu.y }} role="menu" onClick={(e) => e.stopPropagation()}>
          {menu.items.map((it) => (
            <button key={it.label} role="menuitem" disabled={it.disabled} data-testid={`context-${it.label.toLowerCase().replace(/[^a-z]+/g, "-").replace(/-+$/, "")}`} onClick={() => { setMenu(null); it.run(); }}>{it.label}</button>
          ))}
        </div>
      )}
      {dialog?.kind === "new" && <Modal title="New program" onClose={close}><NewProgram onDone={close} /></Modal>}
      {dialog?.kind === "open" && <Modal title="Open a program" onClose={close}><ProgramList onDone={close} /></Modal>}
      {dialog?.kind === "import" && <Modal title="Import a program (JSON)" onClose={close}><ImportJson onDone={close} /></Modal>}
      {dialog?.kind === "cimport" && <Modal title="Import C functions" onClose={close}><ImportCFunction onDone={close} /></Modal>}
      {dialog?.kind === "revisions" && <Modal title={`Revisions of ${s.name}`} onClose={close}><Revisions onDone={close} /></Modal>}
      {dialog?.kind === "shortcuts" && <Modal title="Keyboard shortcuts" onClose={close}><Shortcuts menus={menus} /></Modal>}
      {dialog?.kind === "insert" && <Modal title={`Insert a ${dialog.what}`} onClose={close}><InsertPicker what={dialog.what} onDone={close} /></Modal>}
      {dialog?.kind === "about" && (
        <Modal title="About Dualflow" onClose={close}>
          <p>Graphical programming of real-time control for mechanical systems, after G. E. Maier (1988).</p>
          <p>Every edit is a logical operation applied by the server to both views; the API is documented at <a href="/docs">/docs</a>.</p>
        </Modal>
      )}
    </div>
  );
}
