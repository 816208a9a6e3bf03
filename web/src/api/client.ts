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
export type HistoryResult = Schemas["HistoryResult"];
/** What the checker's rules make of a document's ports, sent with every document
 * (docs/api.md, "Ports"): the editor draws from it instead of deriving the rules again. */
export type DocumentPorts = Schemas["DocumentPorts"];
export type FlowOutPort = Schemas["FlowOutPort"];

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
  /** One author's undo and redo stacks, rebuilt from the stored revisions. Optional: the
   * headless tests' fake keeps no revisions. */
  history?(kind: Kind, name: string, author: string): Promise<HistoryResult>;
  /** Follow a document's accepted revisions after `after` (`GET …/events`, SSE); the
   * returned function stops. Optional: the headless tests have no server to push. */
  follow?(kind: Kind, name: string, after: number, on: (e: LiveEvent) => void): () => void;
}

/** What the editor reads of a document's event stream (docs/api.md, "Live changes"). */
export type LiveEvent =
  | { event: "revision"; revision: number; author: string | null; created_at: string; change: string }
  | { event: "reset"; revision: number };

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
    if (response.status === 401 && err?.code === "unauthenticated") needLogin();
    throw new ApiError(
      response.status,
      err ?? { code: "http_error", message: `${method} ${url}: ${response.status}`, details: [] },
    );
  }
  return keepFloats ? keepFloats(data as T, text) : (data as T);
}

// ---- authentication (docs/security.md): a 401 from any call shows the login page

const loginListeners = new Set<() => void>();

/** Call `on` when the server asks for credentials (not logged in, session expired). */
export function onNeedLogin(on: () => void): () => void {
  loginListeners.add(on);
  return () => loginListeners.delete(on);
}

function needLogin() {
  for (const on of loginListeners) on();
}

export type Me = Schemas["Me"];

export type CImportRequest = Schemas["CImportRequest"];
export type CImportResult = Schemas["CImportResult"];

/** Import C functions into a library, or (dry_run) only preview their interfaces
 * (docs/api.md, "Imported C functions"); a refusal is an ApiError listing each code. */
export const importCFunctions = (body: CImportRequest, base = ""): Promise<CImportResult> =>
  call("POST", `${base}/api/c-functions/import`, body);

/** Who is logged in; a 401 (auth on, not logged in) calls the login listeners. */
export const whoAmI = (base = ""): Promise<Me> => call("GET", `${base}/api/auth/me`);
/** Log in: the server sets the session cookie (HttpOnly, SameSite=Strict). */
export const login = (user: string, password: string, base = ""): Promise<Me> =>
  call("POST", `${base}/api/auth/login`, { user, password });
export const logout = (base = ""): Promise<Me> => call("POST", `${base}/api/auth/logout`);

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
    history: (kind, name, author) =>
      call("GET", `${path(kind, name)}/history?author=${encodeURIComponent(author)}`, undefined, (_data, text) => parseKeepingFloats(text) as HistoryResult),
    follow: (kind, name, after, on) => {
      // EventSource reconnects by itself and resumes with Last-Event-ID (the revision).
      const source = new EventSource(`${path(kind, name)}/events?after=${after}`);
      source.addEventListener("revision", (e) => {
        const d = JSON.parse((e as MessageEvent<string>).data) as { revision: number; author: string | null; created_at: string; change: string };
        on({ event: "revision", revision: d.revision, author: d.author, created_at: d.created_at, change: d.change });
      });
      source.addEventListener("reset", (e) => {
        const d = JSON.parse((e as MessageEvent<string>).data) as { latest_revision: number };
        on({ event: "reset", revision: d.latest_revision });
      });
      return () => source.close();
    },
  };
}

/** Download links (the server answers with Content-Disposition: attachment). */
export const links = {
  exportJson: (name: string, revision?: number) => `/api/programs/${encodeURIComponent(name)}/export${q(revision)}`,
  drawing: (kind: Kind, name: string, format: "svg" | "pdf", part: string, revision?: number) =>
    `/api/${plural(kind)}/${encodeURIComponent(name)}/drawing.${format}?part=${encodeURIComponent(part)}` +
    (revision === undefined ? "" : `&revision=${revision}`),
};

// --------------------------------------------------------------------------------------
// Code generation and runs (docs/api.md "Code generation and runs"). Kept apart from `Api`
// so the editor's headless tests need not fake them.

export type GenerateRequest = Schemas["GenerateRequest"];
export type GenerateResult = Schemas["GenerateResult"];
export type ScenarioSummary = Schemas["ScenarioSummary"];
export type RunRequest = Schemas["RunRequest"];
export type RunCreated = Schemas["RunCreated"];

/** What `dualflow run --json` prints (docs/runtime.md, The outcome); only what the editor
 * reads is typed. The OpenAPI document declares runs as free objects, hence by hand. */
export interface Outcome {
  event: "done" | "error";
  error: { code: string; element: string | null; tick: number | null; via?: string | null } | null;
  ticks: number;
  end_tick?: number | null;
  object?: { x: number; y: number } | null;
  fingers?: number;
  errors?: unknown[];
  wall_s?: number;
  sim_s?: number;
}

export type RunState = "queued" | "running" | "done" | "error" | "failed" | "cancelled";

/** `GET /api/runs/{id}` and the `state` / `outcome` events. */
export interface RunInfo {
  id: string;
  program: string;
  revision: number;
  language: string;
  mapping: string;
  scenario: string;
  state: RunState;
  progress: number;
  sim_t: number;
  duration: number;
  ticks: number;
  outcome: Outcome | null;
  failure: { code: string; message: string; detail?: string } | null;
  trace: boolean;
}

export interface RunProgress {
  id: string;
  progress: number;
  sim_t: number;
  duration: number;
}

/** `GET /api/runs/{id}/trace?format=json`: one list per channel, every N-th tick. */
export interface TraceJson {
  id: string;
  every: number;
  ticks: number;
  channels: Record<string, (number | boolean | null)[]>;
}

export type RunEvent =
  | { event: "state"; data: RunInfo }
  | { event: "progress"; data: RunProgress }
  | { event: "outcome"; data: RunInfo };

export interface RunApi {
  scenarios(): Promise<ScenarioSummary[]>;
  start(body: RunRequest): Promise<RunCreated>;
  cancel(id: string): Promise<RunInfo>;
  get(id: string): Promise<RunInfo>;
  trace(id: string, channels: string[] | null, every: number): Promise<TraceJson>;
  /** Subscribe to a run's events; the returned function unsubscribes. `onLost` is called
   * when the stream cannot be (re)established. */
  events(id: string, onEvent: (e: RunEvent) => void, onLost: (message: string) => void): () => void;
}

export interface CodegenApi {
  generate(name: string, body: GenerateRequest): Promise<GenerateResult>;
  /** The generated directory (`generate.zip`) as bytes; the JSON answer has no texts. */
  zip(name: string, body: GenerateRequest): Promise<Uint8Array>;
}

const zipQuery = (body: GenerateRequest) => {
  const p = new URLSearchParams();
  if (body.revision != null) p.set("revision", String(body.revision));
  p.set("language", body.language ?? "python");
  p.set("mapping", body.mapping ?? "sequential");
  if (body.scenario) p.set("scenario", body.scenario);
  return p.toString();
};

async function bytes(url: string): Promise<Uint8Array> {
  const response = await fetch(url);
  if (!response.ok) {
    const data = (await response.json().catch(() => null)) as { error?: ErrorInfo } | null;
    throw new ApiError(response.status, data?.error ?? { code: "http_error", message: `GET ${url}: ${response.status}`, details: [] });
  }
  return new Uint8Array(await response.arrayBuffer());
}

export function httpCodegenApi(base = ""): CodegenApi {
  const path = (name: string) => `${base}/api/programs/${encodeURIComponent(name)}`;
  return {
    generate: (name, body) => call("POST", `${path(name)}/generate`, body),
    zip: (name, body) => bytes(`${path(name)}/generate.zip?${zipQuery(body)}`),
  };
}

export function httpRunApi(base = ""): RunApi {
  const run = (id: string) => `${base}/api/runs/${encodeURIComponent(id)}`;
  return {
    scenarios: () => call("GET", `${base}/api/scenarios`),
    start: (body) => call("POST", `${base}/api/runs`, body),
    cancel: (id) => call("DELETE", run(id)),
    get: (id) => call("GET", run(id)),
    trace: (id, channels, every) => {
      const p = new URLSearchParams({ format: "json", every: String(every) });
      if (channels) p.set("channels", channels.join(","));
      return call("GET", `${run(id)}/trace?${p.toString()}`);
    },
    events: (id, onEvent, onLost) => {
      const source = new EventSource(`${run(id)}/events`);
      const on = (event: RunEvent["event"]) =>
        source.addEventListener(event, (e) => {
          const data = JSON.parse((e as MessageEvent<string>).data) as RunInfo & RunProgress;
          onEvent({ event, data } as RunEvent);
          // The server ends the stream after `outcome`; EventSource would reconnect.
          if (event === "outcome") source.close();
        });
      on("state");
      on("progress");
      on("outcome");
      // EventSource retries by itself (with Last-Event-ID); CLOSED means it gave up.
      source.onerror = () => {
        if (source.readyState === EventSource.CLOSED) onLost(`the event stream of run ${id} closed`);
      };
      return () => source.close();
    },
  };
}

/** The zip of the generated directory, for a download link. */
export const generateZipLink = (name: string, body: GenerateRequest) =>
  `/api/programs/${encodeURIComponent(name)}/generate.zip?${zipQuery(body)}`;

/** The program's controller as a co-simulation FMU (`generate.fmu`, docs/fmu.md), for a
 * download link: FMI `fmi` (2 or 3), built by the C back end. */
export const generateFmuLink = (name: string, body: GenerateRequest, fmi: 2 | 3) => {
  const p = new URLSearchParams();
  if (body.revision != null) p.set("revision", String(body.revision));
  p.set("mapping", body.mapping ?? "sequential");
  if (body.scenario) p.set("scenario", body.scenario);
  p.set("fmi", String(fmi));
  return `/api/programs/${encodeURIComponent(name)}/generate.fmu?${p.toString()}`;
};

// The 3D view (docs/view3d.md): one shared viser scene, embedded as a same-origin page.
export type View3DInfo = Schemas["View3DInfo"];
export type Interval = Schemas["Interval"];
export type InterferenceList = Schemas["InterferenceList"];
export type ShowResult = Schemas["ShowResult"];

export interface View3DApi {
  info(): Promise<View3DInfo>;
  /** Show run `run` at time `t` (s): the last tick at or before it. */
  show(run: string, t: number): Promise<ShowResult>;
  interference(run: string): Promise<InterferenceList>;
}

export function httpView3DApi(base = ""): View3DApi {
  return {
    info: () => call("GET", `${base}/api/view3d`),
    show: (run, t) => call("POST", `${base}/api/view3d/show`, { run, t }),
    interference: (run) => call("GET", `${base}/api/runs/${encodeURIComponent(run)}/interference`),
  };
}

/** The self-contained HTML replay of a run, for a download link. */
export const replayHtmlLink = (run: string) => `/api/runs/${encodeURIComponent(run)}/replay.html`;

// Sweeps (docs/sweeps.md "API"): many runs over variations of a scenario, one at a time.
export type SweepDocument = Schemas["Sweep"];
export type SweepCreated = Schemas["SweepCreated"];

/** A sweep's state as `GET /api/sweeps/{id}` answers it (a free object in the OpenAPI). */
export interface SweepInfo {
  id: string;
  state: "running" | "done" | "cancelled" | "error";
  runs: number;
  done: number;
  axes: string[];
  summary: { success_rate: number; outcomes: Record<string, number> } | null;
  error: string | null;
}

/** One run's row (docs/sweeps.md "Results"); the axis values are `axis:PATH`. */
export type SweepRow = Record<string, number | string | null>;

export interface SweepApi {
  start(body: SweepDocument): Promise<SweepCreated>;
  get(id: string): Promise<SweepInfo>;
  cancel(id: string): Promise<SweepInfo>;
  rows(id: string): Promise<{ rows: SweepRow[] }>;
  /** The scenario of run `index`, written out in full (to run it alone). */
  scenario(id: string, index: number): Promise<Record<string, unknown>>;
}

export function httpSweepApi(base = ""): SweepApi {
  const sweep = (id: string) => `${base}/api/sweeps/${encodeURIComponent(id)}`;
  return {
    start: (body) => call("POST", `${base}/api/sweeps`, body),
    get: (id) => call("GET", sweep(id)),
    cancel: (id) => call("DELETE", sweep(id)),
    rows: (id) => call("GET", `${sweep(id)}/results?limit=10000`),
    scenario: (id, index) => call("GET", `${sweep(id)}/runs/${index}/scenario`),
  };
}
