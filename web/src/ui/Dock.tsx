// The bottom dock under both views: the code view and the run panel as tabs, resizable
// by its top edge, closable. A tab once opened stays mounted, so switching keeps its state.
import { useEffect, useMemo, useRef, useState } from "react";
import { httpCodegenApi, httpRunApi, httpSweepApi, httpView3DApi } from "../api/client";
import { RunSession } from "../engine/run";
import { CodeView } from "./CodeView";
import { useEditor } from "./context";
import { RunPanel } from "./RunPanel";
import { SweepPanel } from "./SweepPanel";
import { View3D } from "./View3D";

export type DockTab = "code" | "run" | "sweep";

/** Closed, the dock is hidden but kept, so a run goes on and its plots stay. */
export function Dock({ tab, open, onTab, onClose }: { tab: DockTab; open: boolean; onTab: (t: DockTab) => void; onClose: () => void }) {
  const { editor } = useEditor();
  const s = editor.store;
  const [height, setHeight] = useState(() => Math.round(window.innerHeight * 0.45));
  const [opened, setOpened] = useState<Set<DockTab>>(() => new Set([tab]));
  if (!opened.has(tab)) setOpened(new Set([...opened, tab]));
  const codegen = useMemo(() => httpCodegenApi(), []);
  const view3d = useMemo(() => httpView3DApi(), []);
  const sweeps = useMemo(() => httpSweepApi(), []);
  const runApi = useMemo(() => httpRunApi(), []);
  // One run session per open program (the dock is keyed by the program's name).
  const session = useMemo(() => new RunSession(runApi, () => editor.store.doc), [editor, runApi]);
  useEffect(() => () => session.dispose(), [session]);
  const drag = useRef<{ y: number; h: number } | null>(null);
  const revision = s.viewingRevision ?? (s.revision || undefined);
  return (
    <section className="dock" data-testid="dock" style={{ height }} hidden={!open}>
      <div className="dock-resize" title="Drag to resize"
        onPointerDown={(e) => {
          drag.current = { y: e.clientY, h: height };
          (e.target as HTMLElement).setPointerCapture(e.pointerId);
        }}
        onPointerMove={(e) => {
          if (!drag.current) return;
          const h = drag.current.h + drag.current.y - e.clientY;
          setHeight(Math.max(160, Math.min(window.innerHeight - 200, h)));
        }}
        onPointerUp={() => (drag.current = null)} />
      <header className="dock-tabs">
        <button className={tab === "code" ? "active" : ""} data-testid="dock-tab-code" onClick={() => onTab("code")}>Code</button>
        <button className={tab === "run" ? "active" : ""} data-testid="dock-tab-run" onClick={() => onTab("run")}>Run</button>
        <button className={tab === "sweep" ? "active" : ""} data-testid="dock-tab-sweep" onClick={() => onTab("sweep")}>Sweep</button>
        <span className="muted">{s.name}{revision !== undefined ? ` · revision ${revision}` : ""}</span>
        <button className="close" data-testid="dock-close" aria-label="Close the dock" onClick={onClose}>×</button>
      </header>
      <div className="dock-body">
        {opened.has("code") && (
          <div hidden={tab !== "code"} className="dock-page"><CodeView api={codegen} program={s.name} revision={revision} /></div>
        )}
        {opened.has("run") && (
          <div hidden={tab !== "run"} className="dock-page"><RunPanel session={session} program={s.name} revision={revision}
            beside={(at, onTime) => <View3D api={view3d} at={at} onTime={onTime} />} /></div>
        )}
        {opened.has("sweep") && (
          <div hidden={tab !== "sweep"} className="dock-page"><SweepPanel api={sweeps} scenarios={runApi.scenarios}
            program={s.name} revision={revision}
            onOpenRun={(scenario) => {
              // the run alone, with its trace: the run panel's plots and 3D view show it
              void session.start({ program: s.name, revision: revision ?? null, language: "c", mapping: "single", scenario });
              onTab("run");
            }} /></div>
        )}
      </div>
    </section>
  );
}
