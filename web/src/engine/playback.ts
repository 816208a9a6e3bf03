// The replay clock of the run panel and the sender of the 3D view's time: pure logic, no
// React, so both are tested headlessly (web/test/playback.test.ts).

/** Replay speeds offered (simulated seconds per wall second). */
export const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 5] as const;

/** The time after `wallS` seconds of play at `speed`, and whether the end was reached.
 * Playing from the end starts again at the beginning, as a media player does. */
export function advance(t: number, wallS: number, speed: number, start: number, end: number): { t: number; ended: boolean } {
  const from = t >= end ? start : t;
  const next = from + Math.max(0, wallS) * speed;
  return next >= end ? { t: end, ended: true } : { t: Math.max(start, next), ended: false };
}

/** Sends values one request at a time and, while one is in flight, keeps only the newest
 * value for the next: dragging a cursor sends as fast as the server answers, never piles
 * up requests, and always ends on the last value. */
export class LatestOnly<T> {
  private pending: { value: T } | null = null;
  private busy = false;
  constructor(private readonly send: (value: T) => Promise<unknown>, private readonly onError: (e: unknown) => void = () => {}) {}

  push(value: T): void {
    this.pending = { value };
    if (!this.busy) void this.drain();
  }

  get idle(): boolean {
    return !this.busy && this.pending === null;
  }

  private async drain(): Promise<void> {
    this.busy = true;
    while (this.pending) {
      const { value } = this.pending;
      this.pending = null;
      try {
        await this.send(value);
      } catch (e) {
        this.onError(e);
      }
    }
    this.busy = false;
  }
}
