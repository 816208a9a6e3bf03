// From a finished run's trace to what the run panel plots, without React: which channels
// (docs/machine.md §7, docs/runtime.md Traces), how many ticks per point, the series and
// the events on the time axis.
//
// The set point of an axis is the program's own data: the `pos` input of the std.Servo
// device on that machine channel, traced by path as `<Program>/<device>.pos`.
import type { RunApi, RunInfo, TraceJson } from "../api/client";
import type { Document } from "./model";

/** At most this many points per plotted series. */
export const MAX_POINTS = 4000;

/** The machine's axes in channel order (a Servo's `channel` attribute indexes this). */
export const AXES = ["x", "y", "fingers"] as const;
export type Axis = (typeof AXES)[number];

/** Channels whose changes are events on the time axis; read at every tick, so that a
 * one-tick end-stop press is not lost to decimation. */
export const EVENT_CHANNELS = ["stop.x", "stop.y", "stop.fingers", "collision", "object.gripped"] as const;

/** Keep every N-th tick so that a series has at most `max` points. */
export function everyFor(ticks: number, max = MAX_POINTS): number {
  return Math.max(1, Math.ceil(ticks / max));
}

/** Axis → the trace channel of its set point, for the Servo devices of the program. */
export function setPoints(doc: Document | null, channels: ReadonlySet<string>): Partial<Record<Axis, string>> {
  const out: Partial<Record<Axis, string>> = {};
  for (const n of doc?.body?.dataflow.nodes ?? []) {
    if (n.kind !== "device" || n.device_type.split(".").pop() !== "Servo") continue;
    const index = n.attributes?.["channel"];
    const axis = index === undefined ? undefined : AXES[Number(index)];
    const channel = `${doc!.name}/${n.name}.pos`;
    if (axis && channels.has(channel) && !out[axis]) out[axis] = channel;
  }
  return out;
}

export interface SeriesSpec {
  channel: string;
  label: string;
}

export interface PlotSpec {
  id: string;
  title: string;
  unit: string;
  series: SeriesSpec[];
  /** Said under the plot, e.g. that the trace has no set point. */
  note?: string;
}

/** The plots of a trace: per axis set point vs position, the commands, the touch sensors. */
export function plotSpecs(channels: ReadonlySet<string>, sp: Partial<Record<Axis, string>>): PlotSpec[] {
  const has = (c: string) => channels.has(c);
  const plots: PlotSpec[] = [];
  for (const axis of AXES) {
    if (!has(`${axis}.pos`)) continue;
    const set = sp[axis];
    const series = set ? [{ channel: set, label: `${axis} set point` }] : [];
    series.push({ channel: `${axis}.pos`, label: `${axis}.pos` });
    const spec: PlotSpec = { id: axis, title: axis === "fingers" ? "fingers (opening)" : `${axis} axis`, unit: "m", series };
    if (!set) spec.note = `the trace has no set point for ${axis}`;
    plots.push(spec);
  }
  const commands = AXES.map((a) => `${a}.u`).filter(has);
  if (commands.length) plots.push({ id: "u", title: "actuator commands", unit: "", series: commands.map((c) => ({ channel: c, label: c })) });
  const touch = ["touch.left", "touch.right", "contact.left", "contact.right"].filter(has);
  if (touch.length) plots.push({ id: "touch", title: "touch sensors and contact", unit: "0/1", series: touch.map((c) => ({ channel: c, label: c })) });
  return plots;
}

export type MarkerKind = "stop" | "collision" | "gripped" | "released" | "outcome";

export interface Marker {
  t: number;
  tick: number;
  kind: MarkerKind;
  label: string;
}

type Values = readonly (number | boolean | null)[];
const truthy = (v: number | boolean | null | undefined) => v === true || (typeof v === "number" && v !== 0);
const asNumber = (v: number | boolean | null | undefined): number | null =>
  typeof v === "boolean" ? (v ? 1 : 0) : v ?? null;

/** At most this many markers per channel (a chattering end stop would flood the plots). */
export const MAX_MARKERS_PER_CHANNEL = 20;

/** The events of a run on its time axis: channel transitions (every tick) and the tick
 * of the outcome (the end of the control flow, or the error). */
export function markers(t: readonly number[], channels: Record<string, Values>, run: RunInfo): Marker[] {
  const timeOf = (tick: number) => {
    if (tick < t.length) return t[tick]!;
    const dt = t.length > 1 ? t[1]! - t[0]! : 0;
    return (t[0] ?? 0) + tick * dt;
  };
  const out: Marker[] = [];
  for (const channel of EVENT_CHANNELS) {
    const v = channels[channel];
    if (!v) continue;
    let n = 0;
    for (let k = 0; k < v.length && n < MAX_MARKERS_PER_CHANNEL; k++) {
      const now = truthy(v[k]);
      const before = k > 0 && truthy(v[k - 1]);
      if (now && !before) {
        const kind: MarkerKind = channel.startsWith("stop.") ? "stop" : channel === "collision" ? "collision" : "gripped";
        out.push({ t: timeOf(k), tick: k, kind, label: kind === "stop" ? `end stop ${channel.slice(5)}` : kind === "collision" ? "collision" : "object gripped" });
        n++;
      } else if (!now && before && channel === "object.gripped") {
        out.push({ t: timeOf(k), tick: k, kind: "released", label: "object released" });
        n++;
      }
    }
  }
  const o = run.outcome;
  const tick = o?.error?.tick ?? o?.end_tick ?? null;
  if (o && tick !== null) {
    const label = o.error ? `error ${o.error.code}${o.error.element ? ` (${o.error.element})` : ""}` : o.event;
    out.push({ t: timeOf(tick), tick, kind: "outcome", label });
  }
  return out.sort((a, b) => a.t - b.t);
}

export interface PlotSeries {
  channel: string;
  label: string;
  values: (number | null)[];
}

export interface PlotData {
  id: string;
  title: string;
  unit: string;
  note?: string;
  /** Time (s), shared by every series of the plot. */
  x: number[];
  series: PlotSeries[];
}

/** The plots' arrays from a decimated trace that holds `t` and every spec's channels. */
export function buildPlots(specs: readonly PlotSpec[], trace: TraceJson): PlotData[] {
  const x = (trace.channels["t"] ?? []).map((v) => asNumber(v) ?? NaN);
  return specs.map((spec) => {
    const plot: PlotData = {
      id: spec.id,
      title: spec.title,
      unit: spec.unit,
      x,
      series: spec.series.map((s) => ({ ...s, values: (trace.channels[s.channel] ?? []).map(asNumber) })),
    };
    if (spec.note) plot.note = spec.note;
    return plot;
  });
}

export interface TraceView {
  runId: string;
  /** Ticks in the trace, and the ticks per plotted point. */
  ticks: number;
  every: number;
  /** First and last time of the trace (s). */
  start: number;
  end: number;
  plots: PlotData[];
  markers: Marker[];
}

/** Three requests: the channel names (one value each), the plotted channels every N-th
 * tick, and the event channels at every tick. */
export async function loadTrace(api: RunApi, run: RunInfo, doc: Document | null): Promise<TraceView> {
  const probe = await api.trace(run.id, null, 1_000_000);
  const names = new Set(Object.keys(probe.channels));
  const specs = plotSpecs(names, setPoints(doc?.name === run.program ? doc : null, names));
  const every = everyFor(probe.ticks);
  const wanted = ["t", ...new Set(specs.flatMap((s) => s.series.map((c) => c.channel)))];
  const events = ["t", ...EVENT_CHANNELS.filter((c) => names.has(c))];
  const [plotted, full] = await Promise.all([api.trace(run.id, wanted, every), api.trace(run.id, events, 1)]);
  const t = (full.channels["t"] ?? []).map((v) => asNumber(v) ?? NaN);
  const plots = buildPlots(specs, plotted);
  return {
    runId: run.id,
    ticks: probe.ticks,
    every,
    start: t[0] ?? 0,
    end: t[t.length - 1] ?? 0,
    plots,
    markers: markers(t, full.channels, run),
  };
}
