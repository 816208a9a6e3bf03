// Diffs of records as the server returns them (blocks/_diff.py): undo applies the inverse.
import type { Change, Diff } from "../api/client";

/** The diff that undoes `d` (applied to the result of `d`). */
export function invert(d: Diff): Diff {
  const changes: Change[] = [];
  for (const c of [...(d.changes ?? [])].reverse()) {
    if (c.kind === "add") changes.push({ kind: "remove", path: c.path, key: c.key, index: c.index, value: c.value });
    else if (c.kind === "remove") changes.push({ kind: "add", path: c.path, key: c.key, index: c.index, value: c.value });
    else changes.push({ kind: "replace", path: c.path, old: c.new, new: c.old });
  }
  return { changes };
}

/** Two diffs one after the other (one gesture sent as several requests). */
export function concat(a: Diff, b: Diff): Diff {
  return { changes: [...(a.changes ?? []), ...(b.changes ?? [])] };
}

/** Whether a diff changes anything but the id counter (undo of it is a no-op otherwise). */
export function isEmpty(d: Diff): boolean {
  return (d.changes ?? []).every((c) => c.kind === "replace" && c.path.length === 1 && c.path[0] === "next_id");
}
