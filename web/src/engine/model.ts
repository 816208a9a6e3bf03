// The Dualflow document format as the server stores it (blocks/_model.py, docs/language.md).
// The OpenAPI document carries documents as plain JSON objects, so their shape is written
// out here; the operations and wire answers are generated from the OpenAPI (src/api).

export type Flow = "discrete" | "continuous";
export type JSONValue = unknown;

export interface PortDecl {
  id: string;
  name: string;
  type: string;
  flow?: Flow;
  bidirectional?: boolean;
  doc?: string;
}

export interface FieldDecl {
  id: string;
  name: string;
  type: string;
  direction?: "in" | "out" | "inout";
  flow?: Flow;
  doc?: string;
}

export interface AttributeDecl {
  id: string;
  name: string;
  type: string;
  mode?: "local" | "global";
  value?: string | null;
  doc?: string;
}

export interface DataFlowView {
  id: string;
  nodes: DataFlowNode[];
  connections: Connection[];
}

export interface ControlFlowView {
  id: string;
  nodes: ControlFlowNode[];
  connections: FlowConnection[];
  uses: string[];
}

export type Implementation =
  | { kind: "primitive"; symbol: string }
  | { kind: "composite"; dataflow: DataFlowView; controlflow: ControlFlowView };

export interface FunctionDecl {
  id: string;
  name: string;
  doc?: string;
  inputs: PortDecl[];
  outputs: PortDecl[];
  events: string[];
  attributes: AttributeDecl[];
  generic?: boolean;
  implementation?: Implementation | null;
}

export interface DeviceTypeDecl {
  id: string;
  name: string;
  doc?: string;
  fields: FieldDecl[];
  attributes: AttributeDecl[];
  implementation?: Implementation | null;
}

export interface GenericSpec {
  inputs: PortDecl[];
  outputs: { port: PortDecl; formula: string }[];
}

export interface InstanceNode {
  id: string;
  kind: "instance";
  name: string;
  function: string;
  attributes?: Record<string, string>;
  array_length?: number | null;
  generic?: GenericSpec | null;
}
export interface DeviceNode {
  id: string;
  kind: "device";
  name: string;
  device_type: string;
  attributes?: Record<string, string>;
}
export interface VariableNode {
  id: string;
  kind: "variable";
  name?: string | null;
  type: string;
  initial?: JSONValue;
}
export interface ConstantNode {
  id: string;
  kind: "constant";
  type: string;
  value: JSONValue;
}
export interface PortNode {
  id: string;
  kind: "port";
  port: string;
}
export type DataFlowNode = InstanceNode | DeviceNode | VariableNode | ConstantNode | PortNode;

export type PathStep = string | number;
export interface Endpoint {
  node: string;
  path?: PathStep[];
}
export interface Connection {
  id: string;
  source: Endpoint;
  sinks: Endpoint[];
}

interface Scoped {
  id: string;
  scope?: string | null;
}
export interface ExternalEvent {
  id: string;
  name: string;
  condition?: string | null;
  source?: string | null;
}
export type Trigger =
  | { kind: "timer"; period: string; phase?: string }
  | { kind: "interrupt"; condition: string };

export type ControlFlowNode =
  | (Scoped & { kind: "start" })
  | (Scoped & { kind: "action"; instances: string[]; external?: ExternalEvent[] })
  | (Scoped & { kind: "case"; branches: { id: string; condition: string }[] })
  | (Scoped & {
      kind: "wait";
      conditions: { id: string; condition?: string | null; source?: string | null }[];
    })
  | (Scoped & { kind: "parallel"; join?: "all" | "first"; paths: { id: string; name?: string | null }[] })
  | (Scoped & { kind: "source"; trigger: Trigger })
  | (Scoped & { kind: "terminal"; event: string })
  | (Scoped & { kind: "end" })
  | (Scoped & { kind: "body" });
export type FlowNodeKind = ControlFlowNode["kind"];

export interface FlowConnection {
  id: string;
  source: { node: string; port: string };
  target: string;
}

export interface TypeDecl {
  id: string;
  kind: "enum" | "subrange" | "record" | "array" | "alias";
  name: string;
  values?: string[];
  base?: string;
  low?: JSONValue;
  high?: JSONValue;
  fields?: { name: string; type: string; default?: JSONValue }[];
  length?: number;
  element?: string;
  default?: JSONValue;
}

export interface Box {
  x: number;
  y: number;
  w?: number | null;
  h?: number | null;
}

export interface Document {
  format: "dualflow";
  format_version: number;
  kind: "program" | "library";
  id: string;
  name: string;
  version: string;
  doc?: string;
  next_id: number;
  imports: { library: string; version: string }[];
  types: TypeDecl[];
  attributes: AttributeDecl[];
  functions: FunctionDecl[];
  device_types: DeviceTypeDecl[];
  body: { dataflow: DataFlowView; controlflow: ControlFlowView } | null;
  layout: Record<string, Record<string, Box>>;
}
