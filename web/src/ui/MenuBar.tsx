// The menu bar. Every entry is one line: a label, a shortcut, one editor call.
import { useEffect, useState } from "react";
import { links } from "../api/client";
import { STANDARD_FLOW, type PaletteItem } from "../engine/palette";
import { useEditor, useVersion } from "./context";
import { viewApis } from "./FlowView";
import { UserBadge } from "./Login";
import { viewCentre } from "./Palette";

export interface MenuItem {
  label: string;
  shortcut?: string;
  keys?: string[]; // e.g. "mod+z", "shift+mod+z", "delete"
  run?: () => void;
  disabled?: boolean;
  tip?: string;
  separator?: boolean;
  testid?: string;
}

export interface Dialogs {
  newProgram: () => void;
  open: () => void;
  importJson: () => void;
  importC: () => void;
  revisions: () => void;
  about: () => void;
  shortcuts: () => void;
  insertFunction: () => void;
  insertDevice: () => void;
  generate: () => void;
  run: () => void;
}

export function useMenus(d: Dialogs): [string, MenuItem[]][] {
  const { editor, layout } = useEditor();
  useVersion();
  const s = editor.store;
  const part = s.activePart();
  const focus = () => {
    const f = s.session.focusView;
    if (f && part && (f === part.dataflow.id || f === part.controlflow.id)) return f;
    return part?.dataflow.id ?? "";
  };
  const cfView = part?.controlflow.id ?? "";
  const hasDoc = !!s.doc;
  const isProgram = hasDoc && s.kind === "program";
  const ro = s.readOnly || !!part?.doc;
  const insert = (item: PaletteItem, view: string) => () => void editor.drop(item, view, viewCentre(view));
  const flow = (label: string) => STANDARD_FLOW.find((i) => i.label === label)!;
  const { undo, redo } = editor.history.labels();
  const drawing = (format: "svg" | "pdf") => () => {
    if (!part) return;
    // Both views of the shown part, drawn by the server from the stored layout.
    const url = part.doc
      ? links.drawing("library", part.doc, format, part.key)
      : links.drawing("program", s.name, format, part.key, s.viewingRevision ?? undefined);
    window.location.assign(url);
  };
  const zoom = (f: (api: NonNullable<ReturnType<typeof viewApis.get>>) => void) => () => {
    const api = viewApis.get(focus());
    if (api) f(api);
  };
  return [
    ["File", [
      { label: "New program…", keys: ["alt+n"], shortcut: "Alt+N", run: d.newProgram, testid: "menu-new" },
      { label: "Open…", keys: ["mod+o"], shortcut: "Ctrl+O", run: d.open },
      { label: "Import JSON…", run: d.importJson },
      { label: "Import C function…", run: d.importC, testid: "menu-import-c", tip: "C functions as blocks of a library (docs/language.md §13)" },
      {
        label: "Save",
        keys: ["mod+s"],
        shortcut: "Ctrl+S",
        testid: "menu-save",
        tip: "Every change is saved as it is made",
        disabled: !hasDoc,
        run: () =>
          s.say(
            s.session.busy
              ? "saving… every change is saved as it is made"
              : `all changes are saved: ${s.name} revision ${s.revision}`,
          ),
      },
      { separator: true, label: "" },
      { label: "Export JSON", run: () => window.location.assign(links.exportJson(s.name, s.viewingRevision ?? undefined)), disabled: !hasDoc },
      { label: "Export SVG (this part)", run: drawing("svg"), disabled: !hasDoc, testid: "menu-export-svg" },
      { label: "Export PDF (this part)", run: drawing("pdf"), disabled: !hasDoc, testid: "menu-export-pdf" },
      { separator: true, label: "" },
      { label: "Revisions…", run: d.revisions, disabled: !hasDoc, testid: "menu-revisions" },
    ]],
    ["Edit", [
      { label: undo ? `Undo ${undo}` : "Undo", keys: ["mod+z"], shortcut: "Ctrl+Z", run: () => void editor.undo(), disabled: !editor.history.canUndo || ro },
      { label: redo ? `Redo ${redo}` : "Redo", keys: ["shift+mod+z", "mod+y"], shortcut: "Ctrl+Shift+Z", run: () => void editor.redo(), disabled: !editor.history.canRedo || ro },
      { separator: true, label: "" },
      { label: "Cut", keys: ["mod+x"], shortcut: "Ctrl+X", run: () => void editor.cut(focus()), disabled: ro },
      { label: "Copy", keys: ["mod+c"], shortcut: "Ctrl+C", run: () => editor.copy(focus()) },
      { label: "Paste", keys: ["mod+v"], shortcut: "Ctrl+V", run: () => void editor.paste(focus()), disabled: ro },
      { label: "Delete", keys: ["delete", "backspace"], shortcut: "Del", run: () => void editor.deleteSelection(), disabled: ro },
      { label: "Select all", keys: ["mod+a"], shortcut: "Ctrl+A", run: () => editor.selectAll(focus()) },
    ]],
    ["Insert", [
      { label: "Function instance…", keys: ["alt+f"], shortcut: "Alt+F", run: d.insertFunction, disabled: ro },
      { label: "Device…", run: d.insertDevice, disabled: ro },
      { label: "Variable", run: insert({ kind: "variable", label: "Variable", doc: "" }, part?.dataflow.id ?? ""), disabled: ro },
      { label: "Constant", run: insert({ kind: "constant", label: "Constant", doc: "" }, part?.dataflow.id ?? ""), disabled: ro },
      { label: "Event source (timer)", run: insert(flow("Timer"), cfView), disabled: ro },
      { label: "Event source (interrupt)", run: insert(flow("Interrupt"), cfView), disabled: ro },
      { label: "Case", run: insert(flow("Case"), cfView), disabled: ro },
      { label: "Wait", run: insert(flow("Wait"), cfView), disabled: ro },
      { label: "Parallel block", run: insert(flow("Parallel block"), cfView), disabled: ro },
      { label: "Terminal", run: insert(flow("Terminal done"), cfView), disabled: ro },
    ]],
    ["View", [
      { label: "Auto-layout", keys: ["shift+l"], shortcut: "Shift+L", run: () => void layout(focus()), disabled: ro, testid: "menu-layout" },
      { label: "Auto-layout both views", run: () => void layout(part?.dataflow.id ?? "").then(() => layout(cfView)), disabled: ro },
      { separator: true, label: "" },
      { label: "Zoom in", keys: ["mod+="], shortcut: "Ctrl+=", run: zoom((a) => void a.zoomIn()) },
      { label: "Zoom out", keys: ["mod+-"], shortcut: "Ctrl+-", run: zoom((a) => void a.zoomOut()) },
      { label: "Fit", keys: ["shift+f"], shortcut: "Shift+F", run: zoom((a) => void a.fitView()) },
    ]],
    ["Program", [
      { label: "Check", keys: ["f7"], shortcut: "F7", run: () => void editor.recheck(), disabled: !hasDoc, testid: "menu-check" },
      // Ctrl+F9 / F9 as in Delphi and Lazarus (compile, run); F5 would reload the page.
      { label: "Generate code…", keys: ["mod+f9"], shortcut: "Ctrl+F9", run: d.generate, disabled: !isProgram, testid: "menu-generate" },
      { label: "Run…", keys: ["f9"], shortcut: "F9", run: d.run, disabled: !isProgram, testid: "menu-run" },
    ]],
    ["Help", [
      { label: "Keyboard shortcuts", keys: ["shift+?"], shortcut: "?", run: d.shortcuts },
      { label: "Language reference", run: () => window.open("/docs", "_blank") },
      { label: "About Dualflow", run: d.about },
    ]],
  ];
}

export function MenuBar({ menus }: { menus: [string, MenuItem[]][] }) {
  const [open, setOpen] = useState<string | null>(null);
  useEffect(() => {
    const close = () => setOpen(null);
    const onKey = (e: KeyboardEvent) => e.key === "Escape" && setOpen(null);
    window.addEventListener("click", close);
    window.addEventListener("keydown", onKey);
    return () => {
      window.removeEventListener("click", close);
      window.removeEventListener("keydown", onKey);
    };
  }, []);
  return (
    <nav className="menubar" role="menubar">
      <span className="brand">Dualflow</span>
      {menus.map(([name, items]) => (
        <div key={name} className="menu">
          <button
            role="menuitem"
            className={open === name ? "open" : ""}
            onClick={(e) => {
              e.stopPropagation();
              setOpen(open === name ? null : name);
            }}
            onMouseEnter={() => open && setOpen(name)}
          >
            {name}
          </button>
          {open === name && (
            <div className="dropdown" role="menu">
              {items.map((it, i) =>
                it.separator ? (
                  <hr key={i} />
                ) : (
                  <button key={i} role="menuitem" disabled={it.disabled} title={it.tip} data-testid={it.testid}
                    onClick={() => {
                      setOpen(null);
                      it.run?.();
                    }}>
                    <span>{it.label}</span>
                    <span className="shortcut">{it.shortcut}</span>
                  </button>
                ),
              )}
            </div>
          )}
        </div>
      ))}
      <UserBadge />
    </nav>
  );
}

/** Keyboard shortcuts of the menus (not while typing in a field). */
export function useShortcuts(menus: [string, MenuItem[]][]) {
  useEffect(() => {
    const onKey = (e: KeyboardEvent) => {
      const t = e.target as HTMLElement | null;
      if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") {
        // Everything is saved as it is made: Ctrl+S says so instead of saving the page.
        e.preventDefault();
        for (const [, items] of menus) items.find((it) => it.keys?.includes("mod+s"))?.run?.();
        return;
      }
      if (t && (t.tagName === "INPUT" || t.tagName === "TEXTAREA" || t.tagName === "SELECT" || t.isContentEditable)) return;
      const parts = [e.shiftKey ? "shift" : "", e.altKey ? "alt" : "", e.ctrlKey || e.metaKey ? "mod" : "", e.key.toLowerCase()];
      const combo = parts.filter(Boolean).join("+");
      for (const [, items] of menus) {
        for (const it of items) {
          if (it.keys?.includes(combo) || (e.key === "?" && it.keys?.includes("shift+?"))) {
            e.preventDefault();
            if (!it.disabled) it.run?.();
            return;
          }
        }
      }
    };
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, [menus]);
}
