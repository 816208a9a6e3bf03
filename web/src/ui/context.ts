import { createContext, useContext, useSyncExternalStore } from "react";
import type { Editor } from "../engine/editor";
import type { ToolMachine } from "../engine/tools";

export interface EditorContext {
  editor: Editor;
  tool: ToolMachine;
  layout: (view: string) => Promise<void>;
}

export const Ctx = createContext<EditorContext | null>(null);

export function useEditor(): EditorContext {
  const c = useContext(Ctx);
  if (!c) throw new Error("no editor");
  return c;
}

/** Re-render on every change of the store (panels; the canvases select narrowly). */
export function useVersion(): number {
  const { editor } = useEditor();
  return useSyncExternalStore(editor.store.subscribe, editor.store.getVersion);
}
