// The palette: drag an item onto either view (HTML drag and drop), or double-click it (or
// press Enter on it) to place it in the middle of the matching view; the search box keeps
// the items whose name or description holds what is typed.
import { useState } from "react";
import { paletteKey, paletteOf, type PaletteItem } from "../engine/palette";
import { useEditor, useVersion } from "./context";
import { viewApis } from "./FlowView";

/** The middle of a view's screen, in its flow coordinates. */
export function viewCentre(view: string): { x: number; y: number } {
  const api = viewApis.get(view);
  const el = document.querySelector(`[data-view="${view}"]`)?.getBoundingClientRect();
  if (!api || !el) return { x: 100, y: 100 };
  return api.screenToFlowPosition({ x: el.left + el.width / 2, y: el.top + el.height / 2 });
}

export function Palette() {
  const { editor } = useEditor();
  useVersion();
  const [query, setQuery] = useState("");
  const ws = editor.store.ws;
  if (!ws) return <aside className="palette" />;
  const q = query.trim().toLowerCase();
  const matches = (item: PaletteItem) => !q || item.label.toLowerCase().includes(q) || (item.doc ?? "").toLowerCase().includes(q);
  const place = (item: PaletteItem) => {
    const part = editor.store.activePart();
    if (!part) return;
    const view = item.kind === "flow" ? part.controlflow.id : part.dataflow.id;
    void editor.drop(item, view, viewCentre(view));
  };
  return (
    <aside className="palette" data-testid="palette">
      <input className="palette-search" type="search" placeholder="Search…" value={query} data-testid="palette-search"
        aria-label="Search the palette" onChange={(e) => setQuery(e.target.value)}
        onKeyDown={(e) => e.key === "Escape" && setQuery("")} />
      {paletteOf(ws).map((g) => {
        const items = g.items.filter(matches);
        if (!items.length) return null;
        return (
          <section key={g.title}>
            <h3>{g.title}</h3>
            {items.map((item) => (
              <div
                key={paletteKey(item)}
                className={`pitem ${item.kind}`}
                draggable
                tabIndex={0}
                role="button"
                title={item.doc}
                data-testid={`palette-${paletteKey(item)}`}
                onDragStart={(e) => {
                  e.dataTransfer.setData("application/x-dualflow", paletteKey(item));
                  e.dataTransfer.effectAllowed = "copy";
                }}
                onDoubleClick={() => place(item)}
                onKeyDown={(e) => {
                  if (e.key === "Enter") {
                    e.preventDefault();
                    place(item);
                  }
                }}
              >
                {item.label}
              </div>
            ))}
          </section>
        );
      })}
    </aside>
  );
}
