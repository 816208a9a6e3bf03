// Predicting the ids the server will hand out (blocks/_ops/core.py `new_id`): the document's
// counter `next_id` with a prefix per kind, skipping ids already in the document. One
// request can then add a node and set its box, or paste a group with its connections.
import type { Document } from "./model";

export const FLOW_PREFIX: Record<string, string> = {
  start: "s", action: "a", case: "cs", wait: "w", parallel: "par", source: "src", terminal: "t", end: "e", body: "b",
};

function collect(tree: unknown, out: Set<string>) {
  if (Array.isArray(tree)) for (const v of tree) collect(v, out);
  else if (tree && typeof tree === "object") {
    const id = (tree as { id?: unknown }).id;
    if (typeof id === "string") out.add(id);
    for (const v of Object.values(tree)) collect(v, out);
  }
}

export class IdPredictor {
  private next: number;
  private readonly ids = new Set<string>();
  constructor(doc: Document) {
    this.next = doc.next_id;
    collect(doc, this.ids);
  }
  take(prefix: string): string {
    for (;;) {
      const id = `${prefix}${this.next++}`;
      if (!this.ids.has(id)) {
        this.ids.add(id);
        return id;
      }
    }
  }
  /** A fresh id for something the client names itself (a generic port). */
  fresh(prefix: string): string {
    let n = this.next;
    for (;;) {
      const id = `${prefix}${n++}`;
      if (!this.ids.has(id)) {
        this.ids.add(id);
        return id;
      }
    }
  }
}
