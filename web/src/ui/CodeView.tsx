// Program ▸ Generate: the generated files of the open program (texts from the zip of the
// same revision), the task table and the schedulability report per processor.
import { useState } from "react";
import { generateFmuLink, generateZipLink, type CodegenApi, type ErrorInfo, type GenerateRequest } from "../api/client";
import { generate, processorRows, taskRows, type Generated } from "../engine/codegen";
import { errorInfo } from "../engine/run";
import { ErrorBox, TargetPicker, mappingOf, type Target } from "./Target";

const fmt = (v: number | null, digits = 4) => (v === null ? "–" : Number(v.toPrecision(digits)).toString());
const pct = (v: number) => `${(v * 100).toPrecision(3)} %`;

export function CodeView({ api, program, revision }: { api: CodegenApi; program: string; revision: number | undefined }) {
  const [target, setTarget] = useState<Target>({ language: "python", mapping: "sequential", processors: 2 });
  const [busy, setBusy] = useState(false);
  const [error, setError] = useState<ErrorInfo | null>(null);
  const [out, setOut] = useState<{ req: GenerateRequest; gen: Generated } | null>(null);
  const [selected, setSelected] = useState<string>("");

  const run = async () => {
    const req: GenerateRequest = { language: target.language, mapping: mappingOf(target) };
    if (revision !== undefined) req.revision = revision;
    setBusy(true);
    setError(null);
    try {
      const gen = await generate(api, program, req);
      setOut({ req: { ...req, revision: gen.result.revision }, gen });
      setSelected(gen.result.main);
    } catch (e) {
      setError(errorInfo(e));
      setOut(null);
    } finally {
      setBusy(false);
    }
  };

  const result = out?.gen.result;
  const text = out?.gen.texts.get(selected);
  return (
    <section className="code-view" data-testid="code-view">
      <div className="dock-controls">
        <TargetPicker value={target} onChange={setTarget} prefix="code" disabled={busy} />
        <button data-testid="code-generate" disabled={busy} onClick={() => void run()}>{busy ? "Generating…" : "Generate"}</button>
        {out && (
          <a className="button" data-testid="code-zip" href={generateZipLink(program, out.req)} download>Download zip</a>
        )}
        {out && out.req.language === "c" && ([2, 3] as const).map((fmi) => (
          // the C back end's FMU of the same revision and mapping (docs/fmu.md)
          <a key={fmi} className="button" data-testid={`code-fmu${fmi}`} href={generateFmuLink(program, out.req, fmi)}
            title={`a co-simulation FMU (FMI ${fmi}.0) of the controller, compiled on the server`} download>
            FMU (FMI {fmi})
          </a>
        ))}
        {result && (
          <p className="muted" data-testid="code-summary">
            {result.program} revision {result.revision}, {result.language}, mapping {result.mapping}: {result.files.length} files
          </p>
        )}
        {error && <ErrorBox error={error} testid="code-error" />}
      </div>
      {result && (
        <>
          <ul className="code-files" data-testid="code-files">
            {result.files.map((f) => (
              <li key={f.path} data-testid="code-file" data-path={f.path}
                className={f.path === selected ? "selected" : ""} onClick={() => setSelected(f.path)}>
                {f.path}{f.path === result.main ? " (main)" : ""} <span className="muted">{f.bytes} B</span>
              </li>
            ))}
          </ul>
          <pre className="code-text" data-testid="code-text" data-path={selected} tabIndex={0}>
            {text ?? `(${selected}: not in the zip)`}
          </pre>
          <div className="code-tables">
            <h4>Tasks</h4>
            <table data-testid="code-tasks">
              <thead><tr><th>task</th><th>processor</th><th>period (s)</th><th>phase (s)</th><th>priority</th><th>ops (est.)</th><th>threads</th></tr></thead>
              <tbody>
                {taskRows(result).map((t) => (
                  <tr key={t.task} data-testid="task-row" data-task={t.task} data-processor={t.processor}>
                    <td>{t.task}</td><td>{t.processor}</td><td>{fmt(t.period_s)}</td><td>{fmt(t.phase_s)}</td>
                    <td>{t.priority ?? "–"}</td><td>{t.estimated_ops ?? "–"}</td><td className="threads">{t.threads.join(", ")}</td>
                  </tr>
                ))}
              </tbody>
            </table>
            <h4>Schedulability per processor</h4>
            <table data-testid="code-processors">
              <thead><tr><th>processor</th><th>tasks</th><th>work per tick (s)</th><th>tick (s)</th><th>utilisation</th><th>schedulable</th><th>times</th></tr></thead>
              <tbody>
                {processorRows(result).map((p) => (
                  <tr key={p.processor} data-testid="processor-row" data-processor={p.processor} data-schedulable={String(p.schedulable)}>
                    <td>{p.processor}</td><td>{p.tasks.join(", ")}</td><td>{fmt(p.work_per_tick_s, 3)}</td><td>{fmt(p.tick_s)}</td>
                    <td>{pct(p.utilisation)}</td><td className={p.schedulable ? "ok" : "error"}>{p.schedulable ? "yes" : "no"}</td><td>{p.times}</td>
                  </tr>
                ))}
              </tbody>
            </table>
          </div>
        </>
      )}
    </section>
  );
}
