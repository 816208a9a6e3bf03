// The 3D view beside the run's plots (docs/view3d.md): viser's page on this origin in an
// iframe, the scene following the run live (the server does that from the progress lines)
// and, once the run has finished, set to the panel's current time; the interference list
// with times; the self-contained HTML replay as a download.
import { useEffect, useMemo, useState } from "react";
import { replayHtmlLink, type InterferenceList, type ShowResult, type View3DApi, type View3DInfo } from "../api/client";
import { LatestOnly } from "../engine/playback";
import type { RunTime } from "./RunPanel";

const KIND_LABEL: Record<string, string> = {
  collision: "finger in object",
  finger_contact: "finger on object",
  object_pushed: "object pushed",
  end_stop: "end stop hit",
};

const message = (e: unknown) => (e instanceof Error ? e.message : String(e));

export function View3D({ api, at, onTime }: { api: View3DApi; at: RunTime; onTime: (t: number) => void }) {
  const [info, setInfo] = useState<View3DInfo | null>(null);
  const [error, setError] = useState("");
  const [list, setList] = useState<InterferenceList | null>(null);
  const [shown, setShown] = useState<ShowResult | null>(null);
  // The scene loads only when asked for: viser's page renders WebGL on this page's main
  // thread (same origin, same process), which on a slow machine stalls the editor and the
  // plots; the time, the interference list and the export work without it.
  const [scene, setScene] = useState(false);
  useEffect(() => {
    api.info().then(setInfo, (e: unknown) => setError(message(e)));
  }, [api]);
  // The interference list exists once the run has a trace, i.e. after it finished.
  useEffect(() => {
    setList(null);
    setShown(null);
    if (at.live) return;
    api.interference(at.runId).then(setList, (e: unknown) => setError(message(e)));
  }, [api, at.runId, at.live]);
  const sender = useMemo(
    () => new LatestOnly<{ run: string; t: number }>((v) => api.show(v.run, v.t).then(setShown), (e) => setError(message(e))),
    [api],
  );
  useEffect(() => {
    if (!at.live && list) sender.push({ run: at.runId, t: at.t });
  }, [sender, at.runId, at.t, at.live, list]);

  const active = new Set((shown?.active ?? []).map((iv) => `${iv.kind}/${iv.subject}/${iv.tick_start}`));
  return (
    <div className="view3d" data-testid="view3d">
      {info && scene && (
        <iframe className="view3d-frame" data-testid="view3d-frame" title="3D view of the machine"
          src={`${info.url}?hideViserLogo`} />
      )}
      {info && !scene && (
        <div className="view3d-frame view3d-off">
          <button data-testid="view3d-show" onClick={() => setScene(true)}>Show the 3D scene</button>
        </div>
      )}
      <div className="view3d-side">
        <div data-testid="view3d-time" data-mode={at.live ? "live" : "replay"} data-t={shown?.t ?? ""} data-tick={shown?.tick ?? ""}>
          {at.live ? "live: following the run" : shown ? `replay: t = ${shown.t.toFixed(3)} s (tick ${shown.tick})` : "replay"}
        </div>
        {error && <p className="error" data-testid="view3d-error">3D view: {error}</p>}
        {list && (
          <>
            <h4>Interference</h4>
            {list.intervals.length === 0 && <p className="muted" data-testid="interference-none">none</p>}
            <ul className="interference" data-testid="interference-list">
              {list.intervals.map((iv) => {
                const key = `${iv.kind}/${iv.subject}/${iv.tick_start}`;
                return (
                  <li key={key} data-testid="interference" data-kind={iv.kind} data-subject={iv.subject}
                    data-t-start={iv.t_start} data-t-end={iv.t_end} data-active={active.has(key)}
                    className={active.has(key) ? "active" : ""} onClick={() => onTime(iv.t_start)} title="show in the plots and the 3D view">
                    {iv.t_start.toFixed(3)}–{iv.t_end.toFixed(3)} s · {KIND_LABEL[iv.kind] ?? iv.kind} · {iv.subject}{iv.side ? ` (${iv.side})` : ""}
                  </li>
                );
              })}
            </ul>
          </>
        )}
        {scene && <button className="link" data-testid="view3d-hide" onClick={() => setScene(false)}>Hide the 3D scene</button>}
        {!at.live && (
          <a data-testid="view3d-export" href={replayHtmlLink(at.runId)} download>Export HTML replay</a>
        )}
      </div>
    </div>
  );
}
