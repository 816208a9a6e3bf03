// ELK in a web worker (docs/editor.md): the layout never blocks the page.
import ELK from "elkjs/lib/elk-api.js";
import workerUrl from "elkjs/lib/elk-worker.min.js?url";
import type { ElkLike, ElkNode } from "../engine/layout";

let elk: ElkLike | null = null;

export function elkInWorker(): ElkLike {
  if (!elk) {
    const engine = new ELK({ workerUrl });
    elk = { layout: (g: ElkNode) => engine.layout(g as never) as unknown as Promise<ElkNode> };
  }
  return elk;
}
