// The sub-port picker: a connection between a structured port and a port of one of its
// element types asks which element (docs/language.md §7.4: `MoveP1.pos[0] → xAxis.pos` is
// an expansion, `kx → goal[0]` a compression). Shown next to the port it was dropped on;
// Esc or a click elsewhere cancels.
import { useEffect } from "react";
import { useEditor, useVersion } from "./context";

export function SubPortPicker() {
  const { editor } = useEditor();
  useVersion();
  const pending = editor.store.session.subport;
  useEffect(() => {
    if (!pending) return;
    const onKey = (e: KeyboardEvent) => e.key === "Escape" && void editor.pickSubPort(null);
    window.addEventListener("keydown", onKey);
    return () => window.removeEventListener("keydown", onKey);
  }, [editor, pending]);
  if (!pending) return null;
  const { attempt, choices } = pending;
  const side = choices[0]!.side;
  // next to the port the element belongs to
  const [node, handle] = side === "source" && attempt.sourceHandle.startsWith("out")
    ? [attempt.source, attempt.sourceHandle]
    : side === "sink" && attempt.targetHandle.startsWith("in")
      ? [attempt.target, attempt.targetHandle]
      : [attempt.target, attempt.targetHandle];
  const el = document.querySelector(`.react-flow__node[data-id="${CSS.escape(node)}"] [data-handleid="${CSS.escape(handle)}"]`);
  const box = el?.getBoundingClientRect();
  const style = box ? { left: box.right + 6, top: box.top - 6 } : { left: "40%", top: "40%" };
  return (
    <div className="context-menu subport-picker" role="menu" style={style} data-testid="subport-picker" onClick={(e) => e.stopPropagation()}>
      <div className="muted">connect which element?</div>
      {choices.map((c) => (
        <button key={c.label} role="menuitem" data-testid={`subport-${c.label}`} onClick={() => void editor.pickSubPort(c)}>
          {c.label}
        </button>
      ))}
      <button role="menuitem" className="muted" onClick={() => void editor.pickSubPort(null)}>cancel</button>
    </div>
  );
}
