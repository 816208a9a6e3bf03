// The palette: drag an item onto either view (HTML drag and drop), or double-click it to
// place it in the middle of the matching view.
import { paletteKey, paletteOf } from "../engine/palette";
import { useEditor, useVersion } from "./context";

export function Palette() {
  const { editor } = useEditor();
  useVersion();
  const ws = editor.store.ws;
  if (!ws) return <aside className="palette" />;
  return (
    <aside className="palette" data-testid="palette">
      {paletteOf(ws).map((g) => (
        <section key={g.title}>
          <h3>{g.title}</h3>
          {g.items.map((item) => (
            <div
              key={paletteKey(item)}
              className={`pitem ${item.kind}`}
              draggable
              title={item.doc}
              data-testid={`palette-${paletteKey(item)}`}
              onDragStart={(e) => {
                e.dataTransfer.setData("application/x-dualflow", paletteKey(item));
                e.dataTransfer.effectAllowed = "copy";
              }}
            >
              {item.label}
            </div>
          ))}
        </section>
      ))}
    </aside>
  );
}
