// Tabs: the program and every opened implementation (function or device type, of the
// document or of an imported library, the latter read-only).
import { useEditor, useVersion } from "./context";

export function Tabs() {
  const { editor } = useEditor();
  useVersion();
  const s = editor.store;
  const own = s.ws?.parts() ?? [];
  return (
    <div className="tabs" role="tablist">
      {s.session.tabs.map((t) => {
        const p = s.part(t);
        if (!p) return null;
        const label = p.kind === "program" ? `${p.name}` : `${p.kind === "function" ? "function" : "device type"} ${p.doc ? `${p.doc}.` : ""}${p.name}`;
        return (
          <div key={t} role="tab" className={`tab ${t === s.session.activeTab ? "active" : ""}`} data-testid={`tab-${t}`}
            onClick={() => editor.openTab(t)}>
            {label}
            {p.doc && <span className="ro"> (read-only)</span>}
            {t !== "program" && (
              <button className="close" onClick={(e) => { e.stopPropagation(); editor.closeTab(t); }} title="Close">×</button>
            )}
          </div>
        );
      })}
      {own.length > 1 && (
        <select className="open-part" value="" onChange={(e) => e.target.value && editor.openTab(e.target.value)} title="Open a part of this program">
          <option value="">open part…</option>
          {own.filter((p) => p.key !== "program").map((p) => (
            <option key={p.key} value={p.key}>{p.kind === "function" ? "function" : "device type"} {p.name}</option>
          ))}
        </select>
      )}
    </div>
  );
}
