// Program ▸ Run: choose a scenario, language and mapping; start, follow the progress
// (Server-Sent Events), cancel; the outcome; then the plots of the trace and the current
// time (cursor, slider, or the replay clock: play/pause at a speed), which the view beside
// the plots (the 3D view) receives through `beside`.
import { useEffect, useRef, useState, useSyncExternalStore, type ReactNode } from "react";
import type { RunInfo, ScenarioSummary } from "../api/client";
import { runElementName } from "../engine/names";
import { advance, SPEEDS } from "../engine/playback";
import type { RunSession } from "../engine/run";
import type { TraceView } from "../engine/trace";
import { useEditor } from "./context";
import { Plots } from "./Plots";
import { ErrorBox, TargetPicker, mappingOf, type Target } from "./Target";

/** What a view beside the plots is told: the run, and the time (s) to show. `live` while
 * the run is going (t is its simulated time), false once it has finished (t is the time
 * of the cursor or the slider). */
export interface RunTime {
  runId: string;
  t: number;
  live: boolean;
}

export interface RunPanelProps {
  session: RunSession;
  program: string;
  revision: number | undefined;
  /** The slot beside the plots (the 3D view goes here); nothing is shown without it.
   * `onTime` moves the panel's current time (e.g. to an interference the view lists). */
  beside?: (at: RunTime, onTime: (t: number) => void) => ReactNode;
}

const s3 = (v: number) => v.toFixed(3);

function ScenarioPicker({ list, value, onChange, disabled }: {
  list: ScenarioSummary[] | null; value: string; onChange: (name: string) => void; disabled: boolean;
}) {
  const sc = list?.find((s) => s.name === value);
  const expect = sc?.expect as { event?: string; code?: string; element?: string } | null | undefined;
  return (
    <>
      <label className="field">
        <span>scenario</span>
        <select data-testid="run-scenario" value={value} disabled={disabled || !list} onChange={(e) => onChange(e.target.value)}>
          {list?.map((s) => <option key={s.name} value={s.name}>{s.name}</option>)}
        </select>
      </label>
      {sc && (
        <div className="scenario-doc">
          <p data-testid="run-scenario-doc">{sc.doc}</p>
          <p className="muted" data-testid="run-expect">
            {sc.duration} s; expected outcome:{" "}
            {expect ? [expect.event, expect.code, expect.element].filter(Boolean).join(" ") : "not stated"}
          </p>
        </div>
      )}
    </>
  );
}

function Outcome({ run }: { run: RunInfo }) {
  const ws = useEditor().editor.store.ws;
  const o = run.outcome;
  const common = { "data-testid": "run-outcome", "data-state": run.state };
  if (run.state === "cancelled") return <div className="outcome cancelled" {...common}>cancelled</div>;
  if (run.state === "failed" || !o) {
    return (
      <div className="outcome failed" {...common} data-code={run.failure?.code ?? ""}>
        <b>failed</b> {run.failure?.code}: {run.failure?.message}
        {run.failure?.detail && <pre className="failure-detail">{run.failure.detail}</pre>}
      </div>
    );
  }
  if (o.event === "done") {
    return (
      <div className="outcome done" {...common} data-event="done" data-tick={o.end_tick ?? ""}>
        <b>done</b> at tick {o.end_tick ?? o.ticks}
        {o.object && <> · object at ({s3(o.object.x)}, {s3(o.object.y)}) m</>}
        {o.sim_s !== undefined && <span className="muted"> · simulated in {o.sim_s.toFixed(2)} s</span>}
      </div>
    );
  }
  const e = o.error;
  return (
    <div className="outcome error" {...common} data-event="error" data-code={e?.code ?? ""} data-element={e?.element ?? ""} data-tick={e?.tick ?? ""}>
      <b>error {e?.code}</b>{e?.element && <> on <b title={e.element}>{runElementName(ws, e.element)}</b></>}{e?.tick != null && <> at tick {e.tick}</>}
      {e?.via && <span className="muted" title={e.via}> (via {runElementName(ws, e.via)})</span>}
    </div>
  );
}

/** Play/pause at a speed: a requestAnimationFrame loop advancing the current time by the
 * wall time between frames × speed (engine/playback.ts), pausing at the end. */
function usePlayback(view: TraceView | null, t: number, onTime: (t: number) => void) {
  const [playing, setPlaying] = useState(false);
  const [speed, setSpeed] = useState(1);
  const now = useRef(t);
  now.current = t;
  useEffect(() => setPlaying(false), [view]);
  useEffect(() => {
    if (!playing || !view) return;
    let last = performance.now();
    let frame = requestAnimationFrame(function tick(ms) {
      const next = advance(now.current, (ms - last) / 1000, speed, view.start, view.end);
      last = ms;
      now.current = next.t;
      onTime(next.t);
      if (next.ended) setPlaying(false);
      else frame = requestAnimationFrame(tick);
    });
    return () => cancelAnimationFrame(frame);
  }, [playing, speed, view, onTime]);
  return { playing, setPlaying, speed, setSpeed };
}

function TimeSlider({ view, t, onTime }: { view: TraceView; t: number; onTime: (t: number) => void }) {
  const step = (view.end - view.start) / Math.max(1, view.ticks - 1);
  const play = usePlayback(view, t, onTime);
  return (
    <div className="time-row">
      <button data-testid="run-play" data-playing={play.playing} onClick={() => play.setPlaying(!play.playing)}
        aria-label={play.playing ? "Pause" : "Play"} title={play.playing ? "Pause" : "Play the replay"}>
        {play.playing ? "❚❚" : "▶"}
      </button>
      <select data-testid="run-speed" value={play.speed} onChange={(e) => play.setSpeed(Number(e.target.value))} aria-label="replay speed">
        {SPEEDS.map((v) => <option key={v} value={v}>{v}×</option>)}
      </select>
      <input type="range" data-testid="run-time" min={view.start} max={view.end} step={step || 0.001} value={t}
        onChange={(e) => onTime(Number(e.target.value))} aria-label="current time" />
      <span data-testid="run-time-value" data-t={t}>t = {t.toFixed(3)} s</span>
      <ul className="markers" data-testid="run-markers">
        {view.markers.map((m, i) => (
          <li key={i} data-kind={m.kind} data-tick={m.tick} onClick={() => onTime(m.t)} title={`tick ${m.tick}`}>
            {m.t.toFixed(3)} s {m.label}
          </li>
        ))}
      </ul>
    </div>
  );
}

export function RunPanel({ session, program, revision, beside }: RunPanelProps) {
  useSyncExternalStore(session.subscribe, session.getVersion);
  const [scenarios, setScenarios] = useState<ScenarioSummary[] | null>(null);
  const [scenario, setScenario] = useState("nominal");
  const [target, setTarget] = useState<Target>({ language: "python", mapping: "single", processors: 2 });
  const [loadError, setLoadError] = useState("");
  const [time, setTime] = useState<number | null>(null);
  useEffect(() => {
    session.api.scenarios().then((l) => {
      setScenarios(l);
      setScenario((s) => (l.some((x) => x.name === s) ? s : (l[0]?.name ?? "")));
    }, (e: unknown) => setLoadError(e instanceof Error ? e.message : String(e)));
  }, [session]);

  const phase = session.phase;
  const trace = session.trace;
  const active = phase.kind === "starting" || phase.kind === "running";
  const view = trace.kind === "loaded" ? trace.view : null;
  // The current time: the cursor's or the slider's, else the end of the trace.
  const t = view ? Math.min(view.end, Math.max(view.start, time ?? view.end)) : phase.kind === "running" ? phase.simT : 0;
  const runId = phase.kind === "running" || phase.kind === "finished" || phase.kind === "lost" ? phase.id : null;
  useEffect(() => setTime(null), [view]);

  const start = () => {
    const req = { program, language: target.language, mapping: mappingOf(target), scenario, ...(revision !== undefined ? { revision } : {}) };
    void session.start(req);
  };
  return (
    <section className="run-panel" data-testid="run-panel">
      <div className="dock-controls">
        <ScenarioPicker list={scenarios} value={scenario} onChange={setScenario} disabled={active} />
        {loadError && <p className="error">scenarios: {loadError}</p>}
        <TargetPicker value={target} onChange={setTarget} prefix="run" disabled={active} />
        <div className="row">
          <button data-testid="run-start" disabled={active || !scenario} onClick={start}>Start</button>
          <button data-testid="run-cancel" disabled={phase.kind !== "running" || phase.cancelling} onClick={() => void session.cancel()}>Cancel</button>
        </div>
        <Progress session={session} />
        {phase.kind === "refused" && <ErrorBox error={phase.error} testid="run-error" />}
        {phase.kind === "lost" && <p className="error" data-testid="run-lost">{phase.message}</p>}
        {phase.kind === "finished" && <Outcome run={phase.run} />}
        {trace.kind === "loading" && <p className="muted" data-testid="run-trace-loading">loading the trace…</p>}
        {trace.kind === "failed" && <p className="error" data-testid="run-trace-error">trace: {trace.message}</p>}
        {view && (
          <p className="muted" data-testid="run-trace-info">
            {view.ticks} ticks, plotted every {view.every === 1 ? "tick" : `${view.every} ticks`}
          </p>
        )}
      </div>
      <div className="run-views">
        <div className="run-plots">
          {view ? (
            <>
              <TimeSlider view={view} t={t} onTime={setTime} />
              <Plots view={view} time={t} onTime={setTime} />
            </>
          ) : (
            <p className="muted placeholder">{active ? "running…" : "The plots of the trace appear here after a run."}</p>
          )}
        </div>
        {beside && runId && <div className="run-beside" data-testid="run-beside">{beside({ runId, t, live: phase.kind === "running" }, setTime)}</div>}
      </div>
    </section>
  );
}

function Progress({ session }: { session: RunSession }) {
  const p = session.phase;
  if (p.kind !== "running" && p.kind !== "starting" && p.kind !== "finished") return null;
  const run = p.kind === "finished" ? p.run : null;
  const progress = p.kind === "running" ? p.progress : run ? run.progress : 0;
  const simT = p.kind === "running" ? p.simT : run ? run.sim_t : 0;
  const duration = p.kind === "running" ? p.duration : run ? run.duration : 0;
  const state = p.kind === "starting" ? "starting" : p.kind === "running" ? (p.cancelling ? "cancelling" : p.state) : (run?.state ?? "");
  return (
    <div className="progress" data-testid="run-progress" data-progress={progress} data-sim-t={simT} data-state={state}>
      <progress max={1} value={progress} />
      <span data-testid="run-state">{state}</span>{" "}
      <span className="muted">t = {simT.toFixed(2)} s{duration ? ` of ${duration} s` : ""}</span>
    </div>
  );
}
