// The replay clock and the latest-only sender of the 3D view (engine/playback.ts).
import { describe, expect, it } from "vitest";
import { advance, LatestOnly } from "../src/engine/playback";

describe("replay clock", () => {
  it("advances by wall time × speed", () => {
    expect(advance(1, 0.5, 2, 0, 10)).toEqual({ t: 2, ended: false });
    expect(advance(1, 0.5, 0.1, 0, 10).t).toBeCloseTo(1.05, 12);
  });
  it("stops at the end and says so", () => {
    expect(advance(9.9, 1, 1, 0, 10)).toEqual({ t: 10, ended: true });
  });
  it("starts again from the beginning when played at the end", () => {
    expect(advance(10, 0.25, 1, 0, 10)).toEqual({ t: 0.25, ended: false });
  });
  it("never goes back in time", () => {
    expect(advance(3, -1, 1, 0, 10).t).toBe(3);
  });
});

describe("latest-only sender", () => {
  it("keeps one request in flight and ends on the newest value", async () => {
    const sent: number[] = [];
    const releases: (() => void)[] = [];
    const s = new LatestOnly<number>((v) => {
      sent.push(v);
      return new Promise<void>((r) => releases.push(r));
    });
    s.push(1);
    s.push(2);
    s.push(3);
    expect(sent).toEqual([1]);
    releases.shift()!();
    await new Promise((r) => setTimeout(r, 0));
    expect(sent).toEqual([1, 3]);
    releases.shift()!();
    await new Promise((r) => setTimeout(r, 0));
    expect(s.idle).toBe(true);
    expect(sent).toEqual([1, 3]);
  });
  it("goes on after a failed request and reports it", async () => {
    const errors: unknown[] = [];
    const sent: number[] = [];
    const s = new LatestOnly<number>(async (v) => {
      sent.push(v);
      if (v === 1) throw new Error("boom");
    }, (e) => errors.push(e));
    s.push(1);
    s.push(2);
    await new Promise((r) => setTimeout(r, 0));
    await new Promise((r) => setTimeout(r, 0));
    expect(sent).toEqual([1, 2]);
    expect(errors).toHaveLength(1);
  });
});
