// The code view's logic, without React: the choices the server accepts, one generation
// (the JSON answer and the texts from the zip of the same revision), and the tables.
import type { CodegenApi, GenerateRequest, GenerateResult } from "../api/client";
import { readZip } from "./zip";

/** The keys of `codegen.BACKENDS`. The API has no list of them; a language the server
 * does not know is refused with 422 `unknown_language`, which the view shows. */
export const LANGUAGES = ["python", "c"] as const;
export type Language = (typeof LANGUAGES)[number];

/** The task mappings of docs/targets.md; `multi:N` takes a number of processors. */
export const MAPPINGS = ["sequential", "single", "multi", "multi:N"] as const;
export type MappingKind = (typeof MAPPINGS)[number];

export function mappingText(kind: MappingKind, processors: number): string {
  return kind === "multi:N" ? `multi:${processors}` : kind;
}

export interface Generated {
  result: GenerateResult;
  /** Path inside the generated directory → text, as in `result.files`. */
  texts: Map<string, string>;
}

/** Strip the zip's one top folder (`NAME-rREV-LANG/`) so paths match `result.files`. */
export function textsOf(files: Map<string, Uint8Array>): Map<string, string> {
  const decoder = new TextDecoder();
  const out = new Map<string, string>();
  for (const [path, data] of files) out.set(path.slice(path.indexOf("/") + 1), decoder.decode(data));
  return out;
}

/** Generate, then fetch the texts of exactly the revision the server generated. */
export async function generate(api: CodegenApi, program: string, req: GenerateRequest): Promise<Generated> {
  const result = await api.generate(program, req);
  const files = await readZip(await api.zip(program, { ...req, revision: result.revision }));
  return { result, texts: textsOf(files) };
}

export interface TaskRow {
  task: string;
  processor: number;
  period_s: number | null;
  phase_s: number | null;
  priority: number | null;
  threads: string[];
  estimated_ops: number | null;
  measured_ns: number | null;
}

export interface ProcessorRow {
  processor: number;
  tasks: string[];
  utilisation: number;
  work_per_tick_s: number | null;
  tick_s: number | null;
  schedulable: boolean;
  times: string;
}

// The task table and load report are free objects in the OpenAPI document
// (codegen/seq2map.py builds them); read them field by field instead of casting.
const num = (v: unknown): number | null => (typeof v === "number" ? v : null);
const strings = (v: unknown): string[] => (Array.isArray(v) ? v.map(String) : []);

export function taskRows(result: GenerateResult): TaskRow[] {
  return result.tasks.map((t) => ({
    task: String(t["task"]),
    processor: num(t["processor"]) ?? 0,
    period_s: num(t["period_s"]),
    phase_s: num(t["phase_s"]),
    priority: num(t["priority"]),
    threads: strings(t["threads"]),
    estimated_ops: num(t["estimated_ops"]),
    measured_ns: num(t["measured_ns"]),
  }));
}

export function processorRows(result: GenerateResult): ProcessorRow[] {
  return result.processors.map((p) => ({
    processor: num(p["processor"]) ?? 0,
    tasks: strings(p["tasks"]),
    utilisation: num(p["utilisation"]) ?? 0,
    work_per_tick_s: num(p["work_per_tick_s"]),
    tick_s: num(p["tick_s"]),
    schedulable: p["schedulable"] === true,
    times: String(p["times"] ?? ""),
  }));
}
