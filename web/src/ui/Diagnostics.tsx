// The diagnostics of the shown revision; a click selects and reveals the element in its
// view and tab.
import { refName } from "../engine/names";
import { useEditor, useVersion } from "./context";

export function Diagnostics() {
  const { editor } = useEditor();
  useVersion();
  const list = editor.store.diagnostics;
  const errors = list.filter((d) => d.severity === "error").length;
  return (
    <section className="diagnostics" data-testid="diagnostics">
      <header>
        Diagnostics{" "}
        <span data-testid="diagnostic-count" className={list.length ? (errors ? "error" : "warning") : "ok"}>
          {list.length ? `${errors} error(s), ${list.length - errors} warning(s)` : "none"}
        </span>
      </header>
      <ul>
        {list.map((d, i) => (
          <li key={i} className={d.severity} data-code={d.code} data-element={d.ref.element ?? ""} onClick={() => editor.reveal(d)}>
            <b>{d.code}</b> <span className="where" title={[d.ref.view, d.ref.element, d.ref.port].filter(Boolean).join(" · ")}>{refName(editor.store.ws, d.ref)}</span> {d.message}
          </li>
        ))}
      </ul>
    </section>
  );
}
