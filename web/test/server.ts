// The server's answers for the documents these tests open: web/test/fixtures/answers.json,
// written from the app's own answers and kept current by tests/test_web_fixtures.py. The
// fake APIs hand out each document's ports table (docs/api.md, "Ports") from there, so
// what the editor draws and offers is what the server's rules say, not a guess of ours.
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import type { DocumentPorts } from "../src/api/client";
import type { Document } from "../src/engine/model";

const root = resolve(__dirname, "../..");
const read = (p: string) => JSON.parse(readFileSync(resolve(root, p), "utf-8")) as unknown;

interface Stored {
  source?: string; // a document of the repository, answered as it is
  document?: Document; // else the document as the server stored it
  ports: DocumentPorts;
}

const stored = (read("web/test/fixtures/answers.json") as { answers: Record<string, Stored> }).answers;

/** A canonical text of a JSON value (keys sorted), to find a document's answer. */
function canonical(v: unknown): string {
  if (Array.isArray(v)) return `[${v.map(canonical).join(",")}]`;
  if (v && typeof v === "object") {
    const o = v as Record<string, unknown>;
    return `{${Object.keys(o)
      .sort()
      .filter((k) => o[k] !== undefined)
      .map((k) => `${JSON.stringify(k)}:${canonical(o[k])}`)
      .join(",")}}`;
  }
  return JSON.stringify(v);
}

const answers = new Map(
  Object.entries(stored).map(([name, a]) => {
    const document = (a.source ? read(a.source) : a.document) as Document;
    return [name, { document, ports: a.ports, key: canonical(document) }];
  }),
);

/** The server's answer for one of the documents (a fresh copy of the document). */
export function answer(name: string): { document: Document; ports: DocumentPorts } {
  const a = answers.get(name);
  if (!a) throw new Error(`no server answer named ${name}: see tests/test_web_fixtures.py`);
  return { document: structuredClone(a.document), ports: a.ports };
}

/** The ports table the server sent with `doc`. A document it never answered (a test's own
 * variation whose ports do not matter) gets an empty table: the editor then knows no
 * out-ports, no open-array lengths and no types, as with a server that could resolve
 * nothing. */
export function portsOf(doc: Document): DocumentPorts {
  const key = canonical(doc);
  for (const a of answers.values()) if (a.key === key) return a.ports;
  return { out_ports: {}, open_lengths: {}, types: { texts: {}, types: {}, complete: true } };
}
