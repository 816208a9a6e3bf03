// A run as the run panel sees it, without React: a state machine fed by the answers of
// `POST /api/runs` and the run's Server-Sent Events (docs/api.md), and a session that
// drives one run at a time through a `RunApi` and loads its trace once it has finished.
//
//   idle ─start→ starting ─created→ running(progress) ─outcome→ finished(run)
//                    └─refused→ refused(error)      └─lost→ lost(message)
import { ApiError, type ErrorInfo, type RunApi, type RunEvent, type RunInfo, type RunRequest } from "../api/client";
import type { Document } from "./model";
import { loadTrace, type TraceView } from "./trace";

export type RunPhase =
  | { kind: "idle" }
  | { kind: "starting" }
  | { kind: "running"; id: string; state: "queued" | "running"; progress: number; simT: number; duration: number; cancelling: boolean }
  | { kind: "finished"; id: string; run: RunInfo }
  | { kind: "refused"; error: ErrorInfo }
  | { kind: "lost"; id: string; message: string };

export type RunInput =
  | { type: "start" }
  | { type: "created"; id: string }
  | { type: "refused"; error: ErrorInfo }
  | { type: "cancelling" }
  | { type: "lost"; message: string }
  | RunEvent;

const TERMINAL = new Set(["done", "error", "failed", "cancelled"]);

/** One step of the state machine; inputs that do not fit the phase change nothing. */
export function step(phase: RunPhase, input: RunInput): RunPhase {
  if ("type" in input) {
    switch (input.type) {
      case "start":
        return phase.kind === "starting" || phase.kind === "running" ? phase : { kind: "starting" };
      case "created":
        return phase.kind === "starting"
          ? { kind: "running", id: input.id, state: "queued", progress: 0, simT: 0, duration: 0, cancelling: false }
          : phase;
      case "refused":
        return phase.kind === "starting" ? { kind: "refused", error: input.error } : phase;
      case "cancelling":
        return phase.kind === "running" ? { ...phase, cancelling: true } : phase;
      case "lost":
        return phase.kind === "running" ? { kind: "lost", id: phase.id, message: input.message } : phase;
    }
  }
  // An event of the run; one of an earlier run (or after the end) is ignored.
  if (phase.kind !== "running" || input.data.id !== phase.id) return phase;
  if (input.event === "outcome" || (input.event === "state" && TERMINAL.has(input.data.state))) {
    return { kind: "finished", id: phase.id, run: input.data };
  }
  const d = input.data;
  return {
    ...phase,
    state: input.event === "state" && input.data.state === "queued" ? "queued" : "running",
    // Progress never goes back (a reconnect may repeat an event).
    progress: Math.max(phase.progress, d.progress),
    simT: Math.max(phase.simT, d.sim_t),
    duration: d.duration,
  };
}

export type TraceState =
  | { kind: "none" }
  | { kind: "loading" }
  | { kind: "loaded"; view: TraceView }
  | { kind: "failed"; message: string };

/** One run at a time: start, follow, cancel, then the trace. Subscribable (React reads it
 * with useSyncExternalStore). */
export class RunSession {
  phase: RunPhase = { kind: "idle" };
  trace: TraceState = { kind: "none" };
  private version = 0;
  /** The run whose trace is loading or loaded. */
  private traceOf: string | null = null;
  private listeners = new Set<() => void>();
  private unsubscribe: (() => void) | null = null;

  constructor(
    readonly api: RunApi,
    /** The program that ran, for its set-point channels (trace.ts). */
    private readonly program: () => Document | null,
  ) {}

  subscribe = (f: () => void) => {
    this.listeners.add(f);
    return () => this.listeners.delete(f);
  };
  getVersion = () => this.version;

  private feed(input: RunInput) {
    const before = this.phase;
    this.phase = step(this.phase, input);
    if (this.phase === before) return;
    this.changed();
    if (this.phase.kind === "finished" || this.phase.kind === "lost") this.stopListening();
    // Once per run: a later event for the finished run (the stream's last `state`, a
    // cancel's answer) must not load the trace again and replace the view being read.
    if (this.phase.kind === "finished" && this.phase.run.trace && this.traceOf !== this.phase.id) {
      this.traceOf = this.phase.id;
      void this.loadTrace(this.phase.run);
    }
  }

  private changed() {
    this.version++;
    for (const f of this.listeners) f();
  }

  private stopListening() {
    this.unsubscribe?.();
    this.unsubscribe = null;
  }

  async start(req: RunRequest): Promise<void> {
    if (this.phase.kind === "starting" || this.phase.kind === "running") return;
    this.trace = { kind: "none" };
    this.traceOf = null;
    this.feed({ type: "start" });
    let id: string;
    try {
      id = (await this.api.start(req)).id;
    } catch (e) {
      this.feed({ type: "refused", error: errorInfo(e) });
      return;
    }
    this.feed({ type: "created", id });
    this.unsubscribe = this.api.events(id, (ev) => this.feed(ev), (message) => this.feed({ type: "lost", message }));
  }

  async cancel(): Promise<void> {
    if (this.phase.kind !== "running") return;
    const id = this.phase.id;
    this.feed({ type: "cancelling" });
    // The `outcome` event (state `cancelled`) finishes the run; the answer is a fallback
    // in case the stream is gone.
    try {
      const run = await this.api.cancel(id);
      if (TERMINAL.has(run.state)) this.feed({ event: "outcome", data: run });
    } catch (e) {
      this.feed({ type: "lost", message: `cancel: ${errorInfo(e).message}` });
    }
  }

  private async loadTrace(run: RunInfo) {
    this.trace = { kind: "loading" };
    this.changed();
    try {
      const view = await loadTrace(this.api, run, this.program());
      if (this.phase.kind === "finished" && this.phase.id === run.id) this.trace = { kind: "loaded", view };
    } catch (e) {
      this.trace = { kind: "failed", message: errorInfo(e).message };
    }
    this.changed();
  }

  dispose() {
    this.stopListening();
    this.listeners.clear();
  }
}

export function errorInfo(e: unknown): ErrorInfo {
  if (e instanceof ApiError) return e.info;
  return { code: "client_error", message: e instanceof Error ? e.message : String(e), details: [] };
}
