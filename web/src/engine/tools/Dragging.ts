import { StateNode, type ToolEvent } from "./state";

/** Moving nodes: positions change locally while dragging; the release stores the boxes
 * as one gesture. */
export class Dragging extends StateNode {
  readonly id = "dragging";
  handle(event: ToolEvent): unknown {
    if (event.type === "drag_stop") {
      this.machine.transition("idle");
      void this.editor.move(event.view, event.moves);
    } else if (event.type === "cancel") this.machine.transition("idle");
    return undefined;
  }
}
