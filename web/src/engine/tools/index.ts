import type { Editor } from "../editor";
import { Connecting } from "./Connecting";
import { Dragging } from "./Dragging";
import { Idle } from "./Idle";
import { ToolMachine } from "./state";

export { ToolMachine } from "./state";
export type { ToolEvent } from "./state";

/** The select tool: idle, connecting, dragging. */
export function selectTool(editor: Editor): ToolMachine {
  const m = new ToolMachine(editor);
  m.add(new Idle(editor, m));
  m.add(new Connecting(editor, m));
  m.add(new Dragging(editor, m));
  return m;
}
