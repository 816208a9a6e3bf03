// The run dock's Sweep tab (docs/sweeps.md, docs/editor.md): a base scenario, two axes
// (a scenario field or `attributes.NAME`, from, to, N), start and cancel; the progress;
// then the success map drawn from the sweep's rows, a cell per run coloured by its
// outcome: hovering shows the run, a click runs it alone in the run panel (plots, 3D).
import { useEffect, useMemo, useRef, useState } from "react";
import type { ErrorInfo, ScenarioSummary, SweepApi, SweepInfo, SweepRow } from "../api/client";
import { errorInfo } from "../engine/run";
import { ErrorBox } from "./Target";

export interface AxisForm {
  path: string;
  start: number;
  stop: number;
  num: number;
}

export interface SweepPanelProps {
  api: SweepApi;
  scenarios: () => Promise<ScenarioSummary[]>;
  program: string;
  revision: number | undefined;
  /** Run one run of the sweep alone (its scenario written out in full). */
  onOpenRun: (scenario: Record<string, unknown>) => void;
}

const MAX_N = 100; // values per axis in the panel (the document allows more)
const COLOURS = ["#2e7d32", "#c62828", "#ef6c00", "#6a1b9a", "#1565c0", "#795548", "#00838f"];

function outcomeOf(r: SweepRow): string {
  return r.event === "done" ? "done" : String(r.error_code ?? r.event);
}

function AxisFields({ value, onChange, prefix, disabled }: {
  value: AxisForm; onChange: (a: AxisForm) => void; prefix: string; disabled: boolean;
}) {
  const num = (k: keyof AxisForm, v: string) => onChange({ ...value, [k]: Number(v) });
  return (
    <div className="row sweep-axis">
      <input data-testid={`${prefix}-path`} aria-label={`${prefix} field`} value={value.path} disabled={disabled}
        style={{ width: 170 }} onChange={(e) => onChange({ ...value, path: e.target.value })} />
      <input data-testid={`${prefix}-start`} aria-label={`${prefix} from`} type="number" step="any" value={value.start}
        disabled={disabled} style={{ width: 80 }} onChange={(e) => num("start", e.target.value)} />
      <input data-testid={`${prefix}-stop`} aria-label={`${prefix} to`} type="number" step="any" value={value.stop}
        disabled={disabled} style={{ width: 80 }} onChange={(e) => num("stop", e.target.value)} />
      <input data-testid={`${prefix}-num`} aria-label={`${prefix} values`} type="number" min={1} max={MAX_N} value={value.num}
        disabled={disabled} style={{ width: 56 }}
        onChange={(e) => onChange({ ...value, num: Math.max(1, Math.min(MAX_N, Math.floor(Number(e.target.value) || 1))) })} />
    </div>
  );
}

/** The success map: a cell per run on the grid of the two axes' values. */
export function SuccessMap({ rows, x, y, onPick }: {
  rows: SweepRow[]; x: string; y: string; onPick: (index: number) => void;
}) {
  const xs = useMemo(() => [...new Set(rows.map((r) => Number(r[`axis:${x}`])))].sort((a, b) => a - b), [rows, x]);
  const ys = useMemo(() => [...new Set(rows.map((r) => Number(r[`axis:${y}`])))].sort((a, b) => a - b), [rows, y]);
  const kinds = useMemo(() => {
    const k = [...new Set(rows.map(outcomeOf))].sort();
    return ["done", ...k.filter((v) => v !== "done")];
  }, [rows]);
  const [hover, setHover] = useState<SweepRow | null>(null);
  const cell = 26;
  const w = xs.length * cell, h = ys.length * cell;
  return (
    <div className="sweep-map-box">
      <svg data-testid="sweep-map" width={w + 2} height={h + 2} role="img" aria-label="success map">
        {rows.map((r) => {
          const i = xs.indexOf(Number(r[`axis:${x}`]));
          const j = ys.indexOf(Number(r[`axis:${y}`]));
          const k = outcomeOf(r);
          return (
            <rect key={String(r.index)} data-testid="sweep-cell" data-index={String(r.index)} data-outcome={k}
              x={1 + i * cell} y={1 + (ys.length - 1 - j) * cell} width={cell - 2} height={cell - 2}
              fill={COLOURS[kinds.indexOf(k) % COLOURS.length]} style={{ cursor: "pointer" }}
              onMouseEnter={() => setHover(r)} onMouseLeave={() => setHover(null)}
              onClick={() => onPick(Number(r.index))}>
              <title>{`run ${r.index}: ${x} = ${r[`axis:${x}`]}, ${y} = ${r[`axis:${y}`]}: ${k}`}</title>
            </rect>
          );
        })}
      </svg>
      <div className="sweep-legend">
        {kinds.map((k, i) => (
          <span key={k}><i style={{ background: COLOURS[i % COLOURS.length] }} /> {k} ({rows.filter((r) => outcomeOf(r) === k).length})</span>
        ))}
        <p className="muted">{x} → · {y} ↑</p>
        <p data-testid="sweep-hover" className="muted">
          {hover ? `run ${hover.index}: ${outcomeOf(hover)}${hover.error_element ? ` at ${hover.error_element}` : ""}, ` +
            `${x} = ${hover[`axis:${x}`]}, ${y} = ${hover[`axis:${y}`]}` : "hover a run; click to run it alone"}
        </p>
      </div>
    </div>
  );
}

export function SweepPanel({ api, scenarios, program, revision, onOpenRun }: SweepPanelProps) {
  const [list, setList] = useState<ScenarioSummary[] | null>(null);
  const [scenario, setScenario] = useState("nominal");
  const [ax, setAx] = useState<AxisForm>({ path: "object.x", start: -0.015, stop: 0.015, num: 7 });
  const [ay, setAy] = useState<AxisForm>({ path: "object.y", start: -0.01, stop: 0.01, num: 7 });
  const [info, setInfo] = useState<SweepInfo | null>(null);
  const [rows, setRows] = useState<SweepRow[]>([]);
  const [error, setError] = useState<ErrorInfo | null>(null);
  const timer = useRef<number | null>(null);
  useEffect(() => {
    scenarios().then(setList, (e) => setError(errorInfo(e)));
    return () => { if (timer.current !== null) window.clearInterval(timer.current); };
  }, [scenarios]);
  const running = info?.state === "running";
  const follow = (id: string) => {
    if (timer.current !== null) window.clearInterval(timer.current);
    timer.current = window.setInterval(async () => {
      try {
        const s = await api.get(id);
        setInfo(s);
        if (s.state !== "running") {
          window.clearInterval(timer.current!);
          timer.current = null;
          setRows((await api.rows(id)).rows);
        }
      } catch (e) {
        setError(errorInfo(e));
      }
    }, 300);
  };
  const start = async () => {
    setError(null);
    setRows([]);
    const axis = (a: AxisForm) => ({
      path: a.path.trim(), offset: !a.path.startsWith("attributes."),
      linspace: { start: a.start, stop: a.stop, num: a.num },
    });
    try {
      const created = await api.start({
        name: "editor", program: { id: program, revision: revision ?? null }, scenario,
        language: "c", mapping: "single", axes: [axis(ax), axis(ay)],
      } as Parameters<SweepApi["start"]>[0]);
      setInfo({ id: created.id, state: "running", runs: created.runs, done: 0, axes: [], summary: null, error: null });
      follow(created.id);
    } catch (e) {
      setError(errorInfo(e));
    }
  };
  const pick = async (index: number) => {
    if (!info) return;
    try {
      onOpenRun(await api.scenario(info.id, index));
    } catch (e) {
      setError(errorInfo(e));
    }
  };
  return (
    <div className="sweep-panel" data-testid="sweep-panel">
      <div className="run-controls">
        <label className="field">
          <span>base scenario</span>
          <select data-testid="sweep-scenario" value={scenario} disabled={running || !list} onChange={(e) => setScenario(e.target.value)}>
            {list?.map((s) => <option key={s.name} value={s.name}>{s.name}</option>)}
          </select>
        </label>
        <label className="field"><span>x axis: field (offset from the base; attributes.NAME: the value), from, to, values</span>
          <AxisFields value={ax} onChange={setAx} prefix="sweep-x" disabled={running} /></label>
        <label className="field"><span>y axis</span>
          <AxisFields value={ay} onChange={setAy} prefix="sweep-y" disabled={running} /></label>
        <div className="row">
          <button data-testid="sweep-start" disabled={running} onClick={start}>Sweep {ax.num * ay.num} runs (C, single)</button>
          <button data-testid="sweep-cancel" disabled={!running} onClick={async () => info && setInfo(await api.cancel(info.id))}>Cancel</button>
        </div>
        {info && (
          <p data-testid="sweep-progress" data-state={info.state} data-id={info.id}>
            {info.state}: {info.done} of {info.runs} runs
            {info.summary ? ` · ${(100 * info.summary.success_rate).toFixed(0)} % done` : ""}
          </p>
        )}
        {info?.error && <p className="error-box" role="alert">{info.error}</p>}
        {error && <ErrorBox error={error} testid="sweep-error" />}
      </div>
      {rows.length > 0 && <SuccessMap rows={rows} x={ax.path.trim()} y={ay.path.trim()} onPick={pick} />}
    </div>
  );
}
