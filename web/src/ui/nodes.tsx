// Node components: data-flow blocks with typed ports (left inputs, right outputs),
// values (variables, constants, port nodes), control-flow nodes with their entry on top
// and their events below, parallel blocks and their paths drawn behind what they hold.
import { Handle, Position, type NodeProps } from "@xyflow/react";
import { memo } from "react";
import { eventLeft, portTop, type FlowNode } from "../adapter";
import { HEADER, ROW } from "../engine/derive";
import type { PortRecord } from "../engine/records";

function portClass(p: PortRecord, bad: boolean) {
  return [
    "port",
    p.role,
    p.flow === "continuous" ? "continuous" : "",
    p.structured ? "structured" : "",
    p.eventKind ?? "",
    bad ? "port-error" : "",
  ]
    .filter(Boolean)
    .join(" ");
}

function title(props: NodeProps<FlowNode>) {
  const d = props.data.diagnostics;
  return d.length ? d.map((x) => `${x.code} ${x.message}`).join("\n") : undefined;
}

function Badge({ props }: { props: NodeProps<FlowNode> }) {
  const d = props.data.diagnostics;
  if (!d.length) return null;
  const codes = [...new Set(d.map((x) => x.code))].join(" ");
  return (
    <div className={`badge ${d.some((x) => x.severity === "error") ? "error" : "warning"}`} data-testid="node-diagnostic">
      {codes}
    </div>
  );
}

const portTip = (p: PortRecord) =>
  `${p.name || "value"}${p.type ? `: ${p.type}` : ""}${p.flow ? ` (${p.flow})` : ""}${p.bidirectional ? " bidirectional" : ""}`;

export const BlockNode = memo(function BlockNode(props: NodeProps<FlowNode>) {
  const { record, ports, diagnostics } = props.data;
  const badPorts = new Set(diagnostics.map((d) => d.ref.port).filter(Boolean));
  const ins = ports.filter((p) => p.dir === "in");
  const outs = ports.filter((p) => p.dir === "out");
  return (
    <div className={`node block ${record.kind}`} title={title(props)} style={{ width: record.width, height: record.height }}>
      <div className="head">
        <span className="name">{record.label}</span>
        <span className="detail">{record.detail}</span>
      </div>
      {ins.map((p) => (
        <div key={p.id} className="plabel in" style={{ top: HEADER + p.index * ROW }}>
          {p.label}
        </div>
      ))}
      {outs.map((p) => (
        <div key={p.id} className="plabel out" style={{ top: HEADER + p.index * ROW }}>
          {p.label}
          {p.bidirectional ? " ↔" : ""}
        </div>
      ))}
      {ins.map((p) => (
        <Handle key={p.handle} id={p.handle} type="target" position={Position.Left} style={{ top: portTop(p.index) }}
          className={portClass(p, badPorts.has(p.name))} title={portTip(p)} />
      ))}
      {outs.map((p) => (
        <Handle key={p.handle} id={p.handle} type="source" position={Position.Right} style={{ top: portTop(p.index) }}
          className={portClass(p, badPorts.has(p.name))} title={portTip(p)} />
      ))}
      <Badge props={props} />
    </div>
  );
});

export const ValueNode = memo(function ValueNode(props: NodeProps<FlowNode>) {
  const { record, ports } = props.data;
  return (
    <div className={`node value ${record.kind}`} title={title(props)} style={{ width: record.width, height: record.height }}>
      <span className="name">{record.label}</span>
      <span className="detail">{record.detail}</span>
      {ports.map((p) => (
        <Handle key={p.handle} id={p.handle} type={p.dir === "in" ? "target" : "source"}
          position={p.dir === "in" ? Position.Left : Position.Right} className={portClass(p, false)} title={portTip(p)} />
      ))}
      <Badge props={props} />
    </div>
  );
});

export const ControlNode = memo(function ControlNode(props: NodeProps<FlowNode>) {
  const { record, ports } = props.data;
  const outs = ports.filter((p) => p.dir === "out");
  const entry = ports.find((p) => p.dir === "in");
  return (
    <div className={`node flow ${record.kind}`} title={title(props)} style={{ width: record.width, height: record.height }}>
      <span className="name">{record.label}</span>
      {record.detail && <span className="detail">{record.detail}</span>}
      {entry && <Handle id="in" type="target" position={Position.Top} className="port entry" />}
      {outs.map((p, i) => {
        const left = `${eventLeft(i, outs.length) * 100}%`;
        return (
          <div key={p.handle}>
            {p.eventKind !== "out" && (
              <div className={`elabel ${p.eventKind ?? ""}`} style={{ left }}>
                {p.label}
              </div>
            )}
            <Handle id={p.handle} type="source" position={Position.Bottom} style={{ left }}
              className={portClass(p, props.data.diagnostics.some((d) => d.ref.port === p.name))} title={`event ${p.label}`} />
          </div>
        );
      })}
      <Badge props={props} />
    </div>
  );
});

export const ParallelNode = memo(function ParallelNode(props: NodeProps<FlowNode>) {
  const { record, ports } = props.data;
  const outs = ports.filter((p) => p.dir === "out");
  return (
    <div className="node parallel" title={title(props)} style={{ width: record.width, height: record.height }}>
      <span className="name">{record.label}</span>
      <Handle id="in" type="target" position={Position.Top} className="port entry" />
      {outs.map((p, i) => {
        const left = `${eventLeft(i, outs.length) * 100}%`;
        return (
          <div key={p.handle}>
            <div className={`elabel ${p.eventKind ?? ""}`} style={{ left }}>{p.label}</div>
            <Handle id={p.handle} type="source" position={Position.Bottom} style={{ left }} className={portClass(p, false)} />
          </div>
        );
      })}
      <Badge props={props} />
    </div>
  );
});

export const LaneNode = memo(function LaneNode(props: NodeProps<FlowNode>) {
  const { record } = props.data;
  return (
    <div className="node lane" style={{ width: record.width, height: record.height }}>
      <span className="name">{record.label}</span>
    </div>
  );
});

export const nodeTypes = { block: BlockNode, value: ValueNode, flow: ControlNode, parallel: ParallelNode, lane: LaneNode };
