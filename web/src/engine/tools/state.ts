// Tools are small hierarchical state machines (one file per state), fed with pointer
// events by the adapter. They hold transient interaction state and call the editor's
// commands; they never touch React.
import type { Editor } from "../editor";

export type ToolEvent =
  | { type: "connect_start"; node: string; handle: string }
  | { type: "connect_over"; source: string; sourceHandle: string; target: string; targetHandle: string }
  | { type: "connect"; source: string; sourceHandle: string; target: string; targetHandle: string }
  | { type: "connect_end" }
  | { type: "drag_start"; view: string; nodes: string[] }
  | { type: "drag_stop"; view: string; moves: { element: string; x: number; y: number }[] }
  | { type: "cancel" };

export abstract class StateNode {
  abstract readonly id: string;
  constructor(
    protected readonly editor: Editor,
    protected readonly machine: ToolMachine,
  ) {}
  onEnter(_info?: unknown): void {}
  onExit(): void {}
  /** Handles an event; returns a value for events that ask (a validation verdict). */
  abstract handle(event: ToolEvent): unknown;
}

export class ToolMachine {
  private states = new Map<string, StateNode>();
  current!: StateNode;
  constructor(readonly editor: Editor) {}
  add(state: StateNode) {
    this.states.set(state.id, state);
    if (!this.current) this.current = state;
  }
  transition(id: string, info?: unknown) {
    const next = this.states.get(id);
    if (!next) throw new Error(`no tool state ${id}`);
    this.current.onExit();
    this.current = next;
    next.onEnter(info);
  }
  send(event: ToolEvent): unknown {
    return this.current.handle(event);
  }
}
