// The typed API client. Its types are generated at build time from web/openapi.json (a
// checked-in copy of the server's OpenAPI document, kept current by a Python test), so the
// editor needs no running server to build. The engine sees only the `Api` interface, so
// headless tests can hand it a fake.
import type { components } from "./schema.gen";

export type Schemas = components["schemas"];
export type Operation = Schemas["OperationsRequest"]["operations"][number];
export type OperationsResult = Schemas["OperationsResult"];
export type WriteResult = Schemas["WriteResult"];
export type RevisionDocument = Schemas["RevisionDocument"];
export type RevisionInfo = Schemas["RevisionInfo"];
export type DocumentSummary = Schemas["DocumentSummary"];
export type Diagnostic = Schemas["Diagnostic"];
export type Diff = Schemas["Diff"];
export type Change = NonNullable<Diff["changes"]>[number];
export type ErrorInfo = Schemas["ErrorInfo"];
export type CheckResult = Schemas["CheckResult"];

export type Kind = "program" | "library";
const plural = (kind: Kind) => (kind === "program" ? "programs" : "libraries");

/** A refusal from the server, with its structured body (docs/api.md, Errors). */
export class ApiError extends Error {
  constructor(
    readonly status: number,
    readonly info: ErrorInfo,
  ) {
    super(info.message);
  }
  get stale(): boolean {
    return this.status === 409 && this.info.code === "stale_revision";
  }
}

export interface Api {
  listPrograms(): Promise<DocumentSummary[]>;
  createProgram(body: Schemas["CreateRequest"]): Promise<WriteResult>;
  getDocument(kind: Kind, name: string, revision?: number): Promise<RevisionDocument>;
  listRevisions(kind: Kind, name: string): Promise<RevisionInfo[]>;
  applyOperations(kind: Kind, name: string, body: Schemas["OperationsRequest"]): Promise<OperationsResult>;
  restoreRevision(kind: Kind, name: string, revision: number, body: Schemas["RestoreRequest"]): Promise<WriteResult>;
  importDocument(kind: Kind, name: string, body: Schemas["ImportRequest"]): Promise<WriteResult>;
  check(kind: Kind, name: string, revision?: number): Promise<CheckResult>;
}

// The server compares diffs strictly (`1` and `1.0` differ, docs/operations.md), but
// JSON.parse turns `200.0` into 200. The diff of an answer is therefore parsed a second
// time keeping such numbers as raw JSON text, so that an undo sends them back unchanged.
type RawJSON = (text: string) => unknown;
type Reviver = (this: unknown, key: string, value: unknown, context?: { source?: string }) => unknown;
const rawJSON: RawJSON | undefined = (JSON as unknown as { rawJSON?: RawJSON }).rawJSON;

export function parseKeepingFloats(text: string): unknown {
  if (!rawJSON) return JSON.parse(text);
  const reviver: Reviver = (_key, value, context) =>
    typeof value === "number" && Number.isInteger(value) && context?.source && /[.eE]/.test(context.source)
      ? rawJSON(context.source)
      : value;
  return JSON.parse(text, reviver as (this: unknown, key: string, value: unknown) => unknown);
}

async function call<T>(method: string, url: string, body?: unknown, keepFloats?: (data: T, text: string) => T): Promise<T> {
  const init: RequestInit = { method, headers: { accept: "application/json" } };
  if (body !== undefined) {
    init.body = JSON.stringify(body);
    init.headers = { ...init.headers, "content-type": "application/json" };
  }
  const response = await fetch(url, init);
  const text = await response.text();
  const data: unknown = text ? JSON.parse(text) : null;
  if (!response.ok) {
    const err = (data as { error?: ErrorInfo } | null)?.error;
    throw new ApiError(
      response.status,
      err ?? { code: "http_error", message: `${method} ${url}: ${response.status}`, details: [] },
    );
  }
  return keepFloats ? keepFloats(data as T, text) : (data as T);
}

const withExactDiff = (data: OperationsResult, text: string): OperationsResult => ({
  ...data,
  diff: (parseKeepingFloats(text) as OperationsResult).diff,
});

const q = (revision?: number) => (revision === undefined ? "" : `?revision=${revision}`);

/** The client over HTTP, relative to the page's origin (the server serves the editor). */
export function httpApi(base = ""): Api {
  const path = (kind: Kind, name: string) => `${base}/api/${plural(kind)}/${encodeURIComponent(name)}`;
  return {
    listPrograms: () => call("GET", `${base}/api/programs`),
    createProgram: (body) => call("POST", `${base}/api/programs`, body),
    getDocument: (kind, name, revision) => call("GET", `${path(kind, name)}${q(revision)}`),
    listRevisions: (kind, name) => call("GET", `${path(kind, name)}/revisions`),
    applyOperations: (kind, name, body) => call("POST", `${path(kind, name)}/operations`, body, withExactDiff),
    restoreRevision: (kind, name, revision, body) =>
      call("POST", `${path(kind, name)}/revisions/${revision}/restore`, body),
    importDocument: (kind, name, body) => call("PUT", path(kind, name), body),
    check: (kind, name, revision) => call("GET", `${path(kind, name)}/check${q(revision)}`),
  };
}

/** Download links (the server answers with Content-Disposition: attachment). */
export const links = {
  exportJson: (name: string, revision?: number) => `/api/programs/${encodeURIComponent(name)}/export${q(revision)}`,
  drawing: (kind: Kind, name: string, format: "svg" | "pdf", part: string, revision?: number) =>
    `/api/${plural(kind)}/${encodeURIComponent(name)}/drawing.${format}?part=${encodeURIComponent(part)}` +
    (revision === undefined ? "" : `&revision=${revision}`),
};
