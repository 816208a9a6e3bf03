// History: one user gesture is one labelled entry holding the diff the server
// answered; undo sends the inverted diff as an `apply_diff` operation, redo the diff again.
import type { Diff } from "../api/client";

export interface Entry {
  label: string;
  diff: Diff;
}

export class History {
  private undos: Entry[] = [];
  private redos: Entry[] = [];

  push(entry: Entry) {
    this.undos.push(entry);
    this.redos = [];
  }
  get canUndo() {
    return this.undos.length > 0;
  }
  get canRedo() {
    return this.redos.length > 0;
  }
  peekUndo(): Entry | undefined {
    return this.undos[this.undos.length - 1];
  }
  peekRedo(): Entry | undefined {
    return this.redos[this.redos.length - 1];
  }
  /** After the server applied the undo of the top entry. */
  undone() {
    const e = this.undos.pop();
    if (e) this.redos.push(e);
  }
  /** After the server applied the redo of the top redo entry. */
  redone() {
    const e = this.redos.pop();
    if (e) this.undos.push(e);
  }
  /** A diff that no longer applies (the document changed): drop what cannot be replayed. */
  dropRedo() {
    this.redos = [];
  }
  dropUndoTop() {
    this.undos.pop();
  }
  /** The stacks as rebuilt by the server after a reload (each oldest first). */
  restore(undos: Entry[], redos: Entry[]) {
    this.undos = [...undos];
    this.redos = [...redos];
  }
  clear() {
    this.undos = [];
    this.redos = [];
  }
  labels() {
    return { undo: this.peekUndo()?.label ?? null, redo: this.peekRedo()?.label ?? null };
  }
}
