// Edges as the language draws them: data connections (continuous: double lines with an
// arrow; structured: thick), control-flow connections (event → next node, arrowed).
import { BaseEdge, EdgeLabelRenderer, getBezierPath, getSmoothStepPath, type EdgeProps } from "@xyflow/react";
import { memo } from "react";
import type { FlowEdge } from "../adapter";

export const DataEdge = memo(function DataEdge(props: EdgeProps<FlowEdge>) {
  const rec = props.data!.record;
  const [path, lx, ly] = getBezierPath(props);
  const cls = ["df-edge", rec.flow, rec.structured ? "structured" : "", props.selected ? "selected" : "", props.data!.diagnostics.length ? "bad" : ""]
    .filter(Boolean)
    .join(" ");
  return (
    <>
      {rec.flow === "continuous" ? (
        <>
          <path d={path} className={`${cls} outer`} fill="none" markerEnd={`url(#${props.data!.record.view}-arrow-continuous)`} />
          <path d={path} className={`${cls} inner`} fill="none" />
        </>
      ) : (
        <BaseEdge id={props.id} path={path} className={cls} markerEnd={`url(#${props.data!.record.view}-arrow-data)`} />
      )}
      <path d={path} className="hit" fill="none" stroke="transparent" strokeWidth={12} />
      {rec.label && (
        <EdgeLabelRenderer>
          <div className="edge-label" style={{ transform: `translate(-50%, -50%) translate(${lx}px,${ly}px)` }}>
            {rec.label}
          </div>
        </EdgeLabelRenderer>
      )}
    </>
  );
});

export const ControlEdge = memo(function ControlEdge(props: EdgeProps<FlowEdge>) {
  const [path] = getSmoothStepPath({ ...props, borderRadius: 8 });
  const cls = ["cf-edge", props.selected ? "selected" : "", props.data!.diagnostics.length ? "bad" : ""].filter(Boolean).join(" ");
  return <BaseEdge id={props.id} path={path} className={cls} markerEnd={`url(#${props.data!.record.view}-arrow-control)`} />;
});

export const edgeTypes = { data: DataEdge, control: ControlEdge };

/** Arrow markers, with ids unique per view (two canvases on one page). */
export function Markers({ view }: { view: string }) {
  return (
    <svg style={{ position: "absolute", width: 0, height: 0 }}>
      <defs>
        <marker id={`${view}-arrow-data`} viewBox="0 0 10 10" refX="9" refY="5" markerUnits="userSpaceOnUse" markerWidth="10" markerHeight="10" orient="auto-start-reverse">
          <path d="M0,0 L10,5 L0,10 z" fill="#3a6e8f" />
        </marker>
        <marker id={`${view}-arrow-continuous`} viewBox="0 0 10 10" refX="8" refY="5" markerUnits="userSpaceOnUse" markerWidth="14" markerHeight="14" orient="auto-start-reverse">
          <path d="M0,0 L10,5 L0,10 z" fill="#1f7a4d" />
        </marker>
        <marker id={`${view}-arrow-control`} viewBox="0 0 10 10" refX="9" refY="5" markerUnits="userSpaceOnUse" markerWidth="9" markerHeight="9" orient="auto-start-reverse">
          <path d="M0,0 L10,5 L0,10 z" fill="#b35a00" />
        </marker>
      </defs>
    </svg>
  );
}
