import { StateNode, type ToolEvent } from "./state";

/** Dragging a new connection from a port: every port passed over is validated, and the
 * reason for a refusal is shown while dragging; releasing over a valid port connects. */
export class Connecting extends StateNode {
  readonly id = "connecting";
  private from = "";
  override onEnter(info?: unknown) {
    const e = info as { node: string; handle: string };
    this.from = `${e.node}/${e.handle}`;
    this.editor.store.patchSession({ connecting: { from: this.from, reason: null } });
  }
  override onExit() {
    this.editor.store.patchSession({ connecting: null });
  }
  handle(event: ToolEvent): unknown {
    switch (event.type) {
      case "connect_over": {
        const verdict = this.editor.validate(event);
        const s = this.editor.store;
        if (s.session.connecting?.reason !== verdict.reason) {
          s.patchSession({ connecting: { from: this.from, reason: verdict.reason } });
          if (verdict.reason) s.say(`cannot connect: ${verdict.reason}`, "error");
        }
        return verdict.ok;
      }
      case "connect":
        void this.editor.connect(event);
        return undefined;
      case "connect_end":
      case "cancel":
        this.machine.transition("idle");
        return undefined;
      default:
        return undefined;
    }
  }
}
