// Records: everything the editor draws is a record with an id and a type name.
// Nodes, ports, connections and per-view layout are separate records, derived from the
// stored document; relations are by id. Session state (selection, viewport, open tabs)
// lives apart in the store and is never saved.
import type { FlowOutPort } from "../api/client";
import type { Flow } from "./model";

export type ViewKind = "dataflow" | "controlflow";

export interface NodeRecord {
  typeName: "node";
  id: string; // `${view}/${element}`
  view: string;
  viewKind: ViewKind;
  part: string; // the part's tab id
  element: string;
  kind: string; // instance, device, variable, constant, port, start, action, case, … , path
  label: string;
  detail: string; // the function or type, a trigger, an event
  scope: string | null; // control flow: the enclosing parallel path
  parent: string | null; // a path's parallel block
  width: number;
  height: number;
  readOnly: boolean;
}

export type PortRole = "data" | "event" | "entry";

export interface PortRecord {
  typeName: "port";
  id: string; // `${node record id}/${handle}`
  node: string; // node record id
  handle: string; // `in:<name>`, `out:<name>`, `in` (control-flow entry), `out:<event>`
  dir: "in" | "out";
  name: string; // the port, field, event (empty: the node itself)
  label: string;
  role: PortRole;
  type: string | null; // as written
  typeKey: string | null; // its key in the home document's types table (docs/api.md, "Types"); null: unknown
  flow: Flow | null; // null: takes the kind of its connection (devices, variables, …)
  structured: boolean;
  bidirectional: boolean;
  index: number; // order on its side
  eventKind?: FlowOutPort["role"]; // as the server's table names it (docs/api.md, "Ports")
}

export interface ConnectionEnd {
  node: string; // node record id
  handle: string;
  path: (string | number)[];
}

export interface ConnectionRecord {
  typeName: "connection";
  id: string; // `${view}/${element}`
  view: string;
  element: string;
  control: boolean;
  source: ConnectionEnd;
  sinks: ConnectionEnd[];
  flow: Flow;
  structured: boolean;
  label: string;
}

export interface LayoutRecord {
  typeName: "layout";
  id: string; // `${view}/${element}@box`
  view: string;
  element: string;
  x: number;
  y: number;
  w: number | null;
  h: number | null;
  stored: boolean; // false: placed by the editor, no box in the document yet
}

export type AnyRecord = NodeRecord | PortRecord | ConnectionRecord | LayoutRecord;

export const nodeKey = (view: string, element: string) => `${view}/${element}`;
export const layoutKey = (view: string, element: string) => `${view}/${element}@box`;
export const portKey = (nodeRecord: string, handle: string) => `${nodeRecord}/${handle}`;
