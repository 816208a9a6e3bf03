// The plots of a finished run (uPlot): one chart per PlotData of engine/trace.ts, all on
// one synchronised time cursor, the run's events drawn as vertical markers. The charts
// report the time under the cursor and follow a time set from outside (the slider).
import { memo, useEffect, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Marker, MarkerKind, PlotData, TraceView } from "../engine/trace";

const COLOURS = ["#2956b2", "#c62828", "#1f7a4d", "#b35a00", "#7b3fa0", "#3a6e8f"];
const MARKER_COLOURS: Record<MarkerKind, string> = {
  stop: "#c62828",
  collision: "#c62828",
  gripped: "#1f7a4d",
  released: "#b58100",
  outcome: "#243040",
};
const HEIGHT = 150;

// For the browser tests: what each drawn chart holds, read back from its uPlot instance.
const drawn = new Map<string, uPlot>();
export interface PlotDump {
  id: string;
  series: { label: string; values: (number | null)[] }[];
}
(window as unknown as { __dualflowPlots: () => PlotDump[] }).__dualflowPlots = () =>
  [...drawn].map(([id, u]) => ({
    id,
    series: u.series.map((s, i) => ({ label: String(s.label ?? ""), values: [...(u.data[i] ?? [])] as (number | null)[] })),
  }));

/** Vertical lines at the events, labelled at the top. */
function markerPlugin(markers: readonly Marker[]): uPlot.Plugin {
  return {
    hooks: {
      draw: [
        (u) => {
          const { ctx, bbox } = u;
          const ratio = window.devicePixelRatio || 1;
          ctx.save();
          ctx.font = `${10 * ratio}px system-ui, sans-serif`;
          ctx.textBaseline = "top";
          for (const m of markers) {
            const x = Math.round(u.valToPos(m.t, "x", true));
            if (x < bbox.left || x > bbox.left + bbox.width) continue;
            ctx.strokeStyle = ctx.fillStyle = MARKER_COLOURS[m.kind];
            ctx.setLineDash(m.kind === "outcome" ? [] : [4 * ratio, 3 * ratio]);
            ctx.lineWidth = ratio;
            ctx.beginPath();
            ctx.moveTo(x, bbox.top);
            ctx.lineTo(x, bbox.top + bbox.height);
            ctx.stroke();
            ctx.fillText(m.label, x + 3 * ratio, bbox.top + 2 * ratio);
          }
          ctx.restore();
        },
      ],
    },
  };
}

function options(plot: PlotData, width: number, markers: readonly Marker[], syncKey: string, onCursor: (t: number) => void): uPlot.Options {
  return {
    width,
    height: HEIGHT,
    title: plot.unit ? `${plot.title} (${plot.unit})` : plot.title,
    scales: { x: { time: false } },
    axes: [{ label: "t (s)" }, {}],
    cursor: { sync: { key: syncKey }, y: false },
    legend: { live: true },
    series: [
      { label: "t (s)" },
      ...plot.series.map((s, i) => ({ label: s.label, stroke: COLOURS[i % COLOURS.length]!, width: 1.5, spanGaps: false })),
    ],
    plugins: [markerPlugin(markers)],
    hooks: {
      setCursor: [
        (u) => {
          const idx = u.cursor.idx;
          const t = idx == null ? undefined : u.data[0][idx];
          if (t !== undefined && Number.isFinite(t)) onCursor(t);
        },
      ],
    },
  };
}

function Chart({ plot, width, markers, syncKey, time, onCursor }: {
  plot: PlotData;
  width: number;
  markers: readonly Marker[];
  syncKey: string;
  time: number;
  onCursor: (t: number) => void;
}) {
  const el = useRef<HTMLDivElement>(null);
  const chart = useRef<uPlot | null>(null);
  const cb = useRef(onCursor);
  cb.current = onCursor;
  useEffect(() => {
    if (!el.current || width <= 0) return;
    const data = [plot.x, ...plot.series.map((s) => s.values)] as uPlot.AlignedData;
    const u = new uPlot(options(plot, width, markers, syncKey, (t) => cb.current(t)), data, el.current);
    chart.current = u;
    drawn.set(plot.id, u);
    return () => {
      drawn.delete(plot.id);
      chart.current = null;
      u.destroy();
    };
    // A width change is a setSize (below), not a new chart.
  }, [plot, markers, syncKey, width > 0]);
  useEffect(() => {
    if (width > 0) chart.current?.setSize({ width, height: HEIGHT });
  }, [width]);
  useEffect(() => {
    // A time set from outside (the slider) moves the cursor. A time that came from a
    // cursor is already under every synchronised cursor: nothing to do, and no loop.
    const u = chart.current;
    if (!u) return;
    const idx = u.cursor.idx;
    if (idx != null && u.data[0][idx] === time) return;
    u.setCursor({ left: u.valToPos(time, "x"), top: 10 }, false);
  }, [time]);
  return (
    <div className="plot" data-testid={`plot-${plot.id}`}>
      <div ref={el} />
      {plot.note && <p className="muted note" data-testid={`plot-note-${plot.id}`}>{plot.note}</p>}
    </div>
  );
}

export const Plots = memo(function Plots({ view, time, onTime }: { view: TraceView; time: number; onTime: (t: number) => void }) {
  const box = useRef<HTMLDivElement>(null);
  const width = useWidth(box);
  const chartWidth = width > 900 ? Math.floor((width - 12) / 2) : width;
  return (
    <div className="plots" ref={box} data-testid="run-plots" data-every={view.every} data-ticks={view.ticks}>
      {view.plots.map((p) => (
        <Chart key={`${view.runId}/${p.id}`} plot={p} width={chartWidth} markers={view.markers} syncKey={`run-${view.runId}`}
          time={time} onCursor={onTime} />
      ))}
    </div>
  );
});

function useWidth(ref: React.RefObject<HTMLDivElement | null>): number {
  const [w, setW] = useState(0);
  useEffect(() => {
    const el = ref.current;
    if (!el) return;
    const ro = new ResizeObserver(() => setW(Math.floor(el.clientWidth)));
    ro.observe(el);
    setW(Math.floor(el.clientWidth));
    return () => ro.disconnect();
  }, [ref, setW]);
  return w;
}
