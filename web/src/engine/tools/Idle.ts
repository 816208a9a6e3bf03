import { StateNode, type ToolEvent } from "./state";

/** Nothing in progress: a press on a handle starts connecting, a drag starts moving. */
export class Idle extends StateNode {
  readonly id = "idle";
  handle(event: ToolEvent): unknown {
    switch (event.type) {
      case "connect_start":
        this.machine.transition("connecting", event);
        return undefined;
      case "drag_start":
        this.machine.transition("dragging", event);
        return undefined;
      case "connect_over":
        return this.editor.validate(event).ok;
      case "connect":
        void this.editor.connect(event);
        return undefined;
      default:
        return undefined;
    }
  }
}
