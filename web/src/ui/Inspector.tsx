// The inspector: the selected element (instance name and attribute values, a generic
// instance's ports and formulas, a variable's or constant's type and value, a node's
// condition or trigger), or, with nothing selected, the part's declarations: interfaces,
// types, attributes and the uses-list.
import { useEffect, useRef, useState } from "react";
import type { Operation } from "../api/client";
import { counterparts } from "../engine/counterparts";
import { instanceInterface, outPorts } from "../engine/derive";
import { IdPredictor } from "../engine/ids";
import type { AttributeDecl, ControlFlowNode, DataFlowNode, GenericSpec, PortDecl } from "../engine/model";
import { useEditor, useVersion } from "./context";

function Field(props: { label: string; value: string; onCommit?: (v: string) => void; testid?: string; placeholder?: string }) {
  const [v, setV] = useState(props.value);
  const cancelled = useRef(false);
  useEffect(() => setV(props.value), [props.value]);
  const ro = !props.onCommit;
  const commit = () => {
    if (cancelled.current) {
      cancelled.current = false;
      return;
    }
    if (!ro && v !== props.value) props.onCommit!(v);
  };
  // Esc cancels the edit: the stored value comes back, nothing is sent.
  const onKey = (e: React.KeyboardEvent<HTMLInputElement>) => {
    if (e.key === "Enter") commit();
    else if (e.key === "Escape") {
      e.stopPropagation();
      cancelled.current = true;
      setV(props.value);
      e.currentTarget.blur();
    }
  };
  return (
    <label className="field">
      <span>{props.label}</span>
      <input value={v} readOnly={ro} placeholder={props.placeholder} data-testid={props.testid}
        onChange={(e) => setV(e.target.value)} onBlur={commit} onKeyDown={onKey} />
    </label>
  );
}

const ports = (ps: PortDecl[]) => ps.map((p) => `${p.name}: ${p.type}${p.flow === "continuous" ? " (continuous)" : ""}${p.bidirectional ? " ↔" : ""}`).join(", ");

function parseValue(text: string): unknown {
  try {
    return JSON.parse(text);
  } catch {
    return text;
  }
}

/** `x: REAL, y: INTEGER` → ports (keeping the ids of ports of the same name). */
function parsePorts(text: string, old: PortDecl[], ids: IdPredictor): PortDecl[] {
  return text
    .split(",")
    .map((s) => s.trim())
    .filter(Boolean)
    .map((s) => {
      const [name, type] = s.split(":").map((x) => x.trim());
      const keep = old.find((p) => p.name === name);
      return { id: keep?.id ?? ids.fresh("g"), name: name || "x", type: type || "REAL", flow: "discrete" as const, bidirectional: false, doc: "" };
    });
}

function GenericEditor({ view, node }: { view: string; node: DataFlowNode & { kind: "instance" } }) {
  const { editor } = useEditor();
  const g: GenericSpec = node.generic ?? { inputs: [], outputs: [] };
  const inText = g.inputs.map((p) => `${p.name}: ${p.type}`).join(", ");
  const outText = g.outputs.map((o) => `${o.port.name}: ${o.port.type} = ${o.formula}`).join("; ");
  const send = (inputs: string, outputs: string) => {
    const ids = new IdPredictor(editor.store.doc!);
    const ins = parsePorts(inputs, g.inputs, ids);
    const outs = outputs
      .split(";")
      .map((s) => s.trim())
      .filter(Boolean)
      .map((s) => {
        const [decl, formula] = s.split("=").map((x) => x.trim());
        const [port] = parsePorts(decl ?? "", g.outputs.map((o) => o.port), ids);
        return { port: port!, formula: formula ?? "" };
      });
    void editor.run("edit formula", [{ op: "set_generic", view, node: node.id, generic: { inputs: ins, outputs: outs } }]);
  };
  return (
    <>
      <Field label="inputs" value={inText} onCommit={(v) => send(v, outText)} testid="generic-inputs" placeholder="x: REAL, k: REAL" />
      <Field label="outputs" value={outText} onCommit={(v) => send(inText, v)} testid="generic-outputs" placeholder="y: REAL = k * x" />
    </>
  );
}

/** Elements of the other view by name; a click selects one (and so lights its own). */
function Counterparts({ ids }: { ids: string[] }) {
  const { editor } = useEditor();
  const s = editor.store;
  if (!ids.length) return <span className="none">nothing</span>;
  return (
    <>
      {ids.map((id, i) => (
        <span key={id}>
          {i > 0 && ", "}
          <button className="link" data-testid="counterpart-link" data-target={id} title={id}
            onClick={() => {
              s.session = { ...s.session, focusView: id.split("/", 1)[0]! };
              editor.select([id]);
            }}>
            {s.node(id)?.label ?? id}
          </button>
        </span>
      ))}
    </>
  );
}

/** The data-flow element's counterparts in the control flow, as an inspector line. */
function UsedBy({ view, node }: { view: string; node: DataFlowNode }) {
  const { editor } = useEditor();
  const part = editor.store.ws!.partOfView(view);
  if (!part) return null;
  const ids = counterparts(part, `${view}/${node.id}`);
  return (
    <p data-testid="inspector-runs-in">
      {node.kind === "instance" ? "runs in " : "used by "}
      <Counterparts ids={ids} />
    </p>
  );
}

function DataNodeInspector({ view, node }: { view: string; node: DataFlowNode }) {
  const { editor } = useEditor();
  const s = editor.store;
  const part = s.ws!.partOfView(view)!;
  const home = s.ws!.home(part);
  const ro = s.readOnly || !!part.doc;
  const commit = <T,>(f: (v: string) => T) => (ro ? undefined : f);
  if (node.kind === "instance") {
    const iface = instanceInterface(s.ws!, home, node);
    // The events it ends with, as out-ports of the action that runs it (the server's
    // table: an action holding several instances names them `<instance>.<event>`).
    const action = part.controlflow.nodes.find((n) => n.kind === "action" && n.instances.includes(node.id));
    const outs = action ? outPorts(s.ws!, home, part, action) : null;
    const attrs: AttributeDecl[] = iface?.fn.decl.attributes ?? [];
    return (
      <>
        <h3>Instance of {node.function}</h3>
        <UsedBy view={view} node={node} />
        <Field label="name" value={node.name} testid="inspector-name" onCommit={commit((v) => void editor.rename(view, node.id, v))} />
        {iface?.fn.decl.generic ? <GenericEditor view={view} node={node} /> : null}
        <p className="iface">
          in: {ports(iface?.inputs ?? [])}<br />out: {ports(iface?.outputs ?? [])}<br />
          {outs ? `its action's out-ports: ${outs.map((p) => p.name).join(", ")}` : `declared events: ${(iface?.fn.decl.events ?? []).join(", ")}`}
        </p>
        {attrs.length > 0 && <h4>Attributes</h4>}
        {attrs.map((a) => (
          <Field key={a.name} label={`${a.name}: ${a.type}`} value={node.attributes?.[a.name] ?? ""} placeholder={a.value ?? "(must be set)"} testid={`attribute-${a.name}`}
            onCommit={commit((v) => void editor.setAttribute(view, node.id, a.name, v.trim() ? v : null))} />
        ))}
        <Field label="array length" value={node.array_length ? String(node.array_length) : ""} placeholder="inferred"
          onCommit={commit((v) => void editor.run("set array length", [{ op: "set_array_length", view, node: node.id, length: v.trim() ? Number(v) : null }]))} />
      </>
    );
  }
  if (node.kind === "device") {
    const dt = s.ws!.deviceType(home, node.device_type);
    return (
      <>
        <h3>Device of {node.device_type}</h3>
        <UsedBy view={view} node={node} />
        <Field label="name" value={node.name} testid="inspector-name" onCommit={commit((v) => void editor.rename(view, node.id, v))} />
        <p className="iface">fields: {(dt?.decl.fields ?? []).map((f) => `${f.name}: ${f.type} (${f.direction ?? "inout"})`).join(", ")}</p>
        {(dt?.decl.attributes ?? []).map((a) => (
          <Field key={a.name} label={`${a.name}: ${a.type}`} value={node.attributes?.[a.name] ?? ""} placeholder={a.value ?? "(must be set)"} testid={`attribute-${a.name}`}
            onCommit={commit((v) => void editor.setAttribute(view, node.id, a.name, v.trim() ? v : null))} />
        ))}
      </>
    );
  }
  if (node.kind === "variable") {
    return (
      <>
        <h3>Variable</h3>
        <UsedBy view={view} node={node} />
        <Field label="name" value={node.name ?? ""} onCommit={commit((v) => void editor.rename(view, node.id, v))} />
        <Field label="type" value={node.type} testid="inspector-type"
          onCommit={commit((v) => void editor.run("set type", [{ op: "update_variable", view, node: node.id, type: v, initial: node.initial ?? null }]))} />
        <Field label="initial" value={node.initial === undefined || node.initial === null ? "" : JSON.stringify(node.initial)} placeholder="the type's default"
          onCommit={commit((v) => void editor.run("set initial value", [{ op: "update_variable", view, node: node.id, type: node.type, initial: v.trim() ? parseValue(v) : null }]))} />
      </>
    );
  }
  if (node.kind === "constant") {
    return (
      <>
        <h3>Constant</h3>
        <UsedBy view={view} node={node} />
        <Field label="type" value={node.type} testid="inspector-type"
          onCommit={commit((v) => void editor.run("set type", [{ op: "update_constant", view, node: node.id, type: v, value: node.value }]))} />
        <Field label="value" value={JSON.stringify(node.value)} testid="inspector-value"
          onCommit={commit((v) => void editor.run("set value", [{ op: "update_constant", view, node: node.id, type: node.type, value: parseValue(v) }]))} />
      </>
    );
  }
  return <h3>Port node {node.port}</h3>;
}

function FlowNodeInspector({ view, node }: { view: string; node: ControlFlowNode }) {
  const { editor } = useEditor();
  const ro = editor.store.readOnly;
  const commit = (label: string, op: Operation) => (ro ? undefined : () => void editor.run(label, [op]));
  switch (node.kind) {
    case "source":
      return (
        <>
          <h3>Event source</h3>
          {node.trigger.kind === "timer" ? (
            <>
              <Field label="period (s)" value={node.trigger.period} testid="inspector-period"
                onCommit={ro ? undefined : (v) => void editor.run("set period", [{ op: "update_flow_node", view, node: node.id, trigger: { kind: "timer", period: v, phase: (node.trigger as { phase?: string }).phase ?? "0.0" } }])} />
              <Field label="phase (s)" value={node.trigger.phase ?? "0.0"}
                onCommit={ro ? undefined : (v) => void editor.run("set phase", [{ op: "update_flow_node", view, node: node.id, trigger: { kind: "timer", period: (node.trigger as { period: string }).period, phase: v } }])} />
            </>
          ) : (
            <Field label="condition" value={node.trigger.condition}
              onCommit={ro ? undefined : (v) => void editor.run("set condition", [{ op: "update_flow_node", view, node: node.id, trigger: { kind: "interrupt", condition: v } }])} />
          )}
        </>
      );
    case "terminal":
      return (
        <>
          <h3>Terminal</h3>
          <Field label="event" value={node.event} testid="inspector-event" onCommit={ro ? undefined : (v) => commit("set event", { op: "update_flow_node", view, node: node.id, event: v })?.()} />
        </>
      );
    case "case":
      return (
        <>
          <h3>Case</h3>
          {node.branches.map((b, i) => (
            <Field key={b.id} label={`branch ${i + 1}`} value={b.condition}
              onCommit={ro ? undefined : (v) => void editor.run("edit branch", [{ op: "update_flow_node", view, node: node.id, branches: node.branches.map((x) => (x.id === b.id ? { id: x.id, condition: v } : { id: x.id, condition: x.condition })) }])} />
          ))}
          {!ro && <button onClick={() => void editor.run("add branch", [{ op: "update_flow_node", view, node: node.id, branches: [...node.branches.map((x) => ({ id: x.id, condition: x.condition })), { condition: "FALSE" }] }])}>add branch</button>}
        </>
      );
    case "wait":
      return (
        <>
          <h3>Wait</h3>
          {node.conditions.map((c, i) => (
            <Field key={c.id} label={`condition ${i + 1}`} value={c.condition ?? ""}
              onCommit={ro ? undefined : (v) => void editor.run("edit condition", [{ op: "update_flow_node", view, node: node.id, conditions: node.conditions.map((x) => (x.id === c.id ? { id: x.id, condition: v } : { id: x.id, condition: x.condition ?? null, source: x.source ?? null })) }])} />
          ))}
        </>
      );
    case "parallel":
      return (
        <>
          <h3>Parallel block</h3>
          <label className="field">
            <span>join</span>
            <select value={node.join ?? "all"} disabled={ro} onChange={(e) => void editor.run("set join", [{ op: "update_flow_node", view, node: node.id, join: e.target.value as "all" | "first" }])}>
              <option value="all">all</option>
              <option value="first">first</option>
            </select>
          </label>
          {!ro && <button onClick={() => void editor.run("add path", [{ op: "add_path", view, node: node.id, name: `p${node.paths.length + 1}` }])}>add path</button>}
        </>
      );
    case "action":
      return (
        <>
          <h3>Action</h3>
          <p data-testid="inspector-runs">runs <Counterparts ids={counterparts(editor.store.ws!.partOfView(view)!, `${view}/${node.id}`)} /></p>
          {(node.external ?? []).map((x) => (
            <div key={x.id} data-testid={`external-${x.name}`}>
              <Field label="external event" value={x.name} onCommit={ro ? undefined : (v) => void editor.rename(view, x.id, v)} />
              <p>{x.condition !== undefined && x.condition !== null ? `when ${x.condition}` : `on ${x.source}`}</p>
            </div>
          ))}
          {!ro && <ExternalEventForm view={view} action={node.id} count={(node.external ?? []).length} />}
        </>
      );
    default:
      return <h3>{node.kind}</h3>;
  }
}

/** A new external event of an action (docs/language.md §8): its name and the condition
 * that aborts the action, added as one gesture. */
function ExternalEventForm(props: { view: string; action: string; count: number }) {
  const { editor } = useEditor();
  const [name, setName] = useState("");
  const [condition, setCondition] = useState("");
  const add = () => {
    const n = name.trim() || `abort${props.count + 1}`;
    void editor.run(`add external event ${n}`, [
      { op: "add_external_event", view: props.view, action: props.action, name: n, condition: condition.trim() || "FALSE" },
    ]);
    setName("");
    setCondition("");
  };
  return (
    <>
      <label className="field">
        <span>new event</span>
        <input value={name} placeholder={`abort${props.count + 1}`} data-testid="external-new-name" onChange={(e) => setName(e.target.value)} />
      </label>
      <label className="field">
        <span>when</span>
        <input value={condition} placeholder="FALSE" data-testid="external-new-condition" onChange={(e) => setCondition(e.target.value)}
          onKeyDown={(e) => { if (e.key === "Enter") add(); }} />
      </label>
      <button data-testid="external-add" onClick={add}>add external event</button>
    </>
  );
}

function Declarations() {
  const { editor } = useEditor();
  const s = editor.store;
  const part = s.activePart();
  const doc = s.doc!;
  const ro = s.readOnly || !!part?.doc;
  const home = part ? s.ws!.home(part) : doc;
  const cf = part?.controlflow;
  const [attr, setAttr] = useState("");
  return (
    <>
      <h3>{part?.kind === "program" ? `Program ${doc.name}` : `${part?.kind === "function" ? "Function" : "Device type"} ${part?.name}`}</h3>
      {part?.decl && "inputs" in part.decl && (
        <p className="iface">in: {ports(part.decl.inputs)}<br />out: {ports(part.decl.outputs)}<br />events: {part.decl.events.join(", ")}</p>
      )}
      {part?.decl && "fields" in part.decl && <p className="iface">fields: {part.decl.fields.map((f) => `${f.name}: ${f.type} (${f.direction ?? "inout"})`).join(", ")}</p>}
      <h4>Imports</h4>
      <p>{home.imports.map((i) => `${i.library} ${i.version}`).join(", ") || "none"}</p>
      <h4>Interfaces</h4>
      <ul className="decls">
        {home.functions.map((f) => (
          <li key={f.id} title={f.doc}>
            <b>{f.name}</b>({ports(f.inputs)}) → ({ports(f.outputs)}) events {f.events.join(", ")}
          </li>
        ))}
        {home.device_types.map((d) => (
          <li key={d.id} title={d.doc}>
            <b>{d.name}</b> device: {d.fields.map((f) => `${f.name}: ${f.type}`).join(", ")}
          </li>
        ))}
        {!home.functions.length && !home.device_types.length && <li>none</li>}
      </ul>
      <h4>Types</h4>
      <ul className="decls">
        {home.types.map((t) => (
          <li key={t.id}>
            <b>{t.name}</b> {t.kind}
            {t.kind === "enum" && ` (${(t.values ?? []).join(", ")})`}
            {t.kind === "record" && ` {${(t.fields ?? []).map((f) => `${f.name}: ${f.type}`).join("; ")}}`}
            {t.kind === "array" && ` [${t.length}] OF ${t.element}`}
            {t.kind === "subrange" && ` ${t.base} ${JSON.stringify(t.low)}..${JSON.stringify(t.high)}`}
          </li>
        ))}
        {!home.types.length && <li>none</li>}
      </ul>
      <h4>Attributes</h4>
      {[...home.attributes, ...(part?.decl?.attributes ?? [])].map((a) => (
        <Field key={a.id} label={`${a.name}: ${a.type} (${a.mode ?? "global"})`} value={a.value ?? ""}
          onCommit={ro ? undefined : (v) => void editor.run(`set ${a.name}`, [{ op: "update_attribute", attribute: a.id, decl: { name: a.name, type: a.type, mode: a.mode ?? "global", value: v || null, doc: a.doc ?? "" } }])} />
      ))}
      {!ro && (
        <div className="row">
          <input placeholder="name: TYPE = value" value={attr} onChange={(e) => setAttr(e.target.value)} data-testid="new-attribute" />
          <button onClick={() => {
            const m = /^\s*(\w+)\s*:\s*([^=]+?)\s*(?:=\s*(.+))?$/.exec(attr);
            if (!m) return editor.store.say("write an attribute as name: TYPE = value", "error");
            void editor.run(`add attribute ${m[1]}`, [{ op: "add_attribute", owner: part?.decl?.id ?? null, decl: { name: m[1]!, type: m[2]!, mode: "global", value: m[3] ?? null, doc: "" } }]);
            setAttr("");
          }}>add</button>
        </div>
      )}
      {cf && (
        <>
          <h4>Uses-list</h4>
          <ol className="uses">
            {cf.uses.map((d, i) => {
              const n = part!.dataflow.nodes.find((x) => x.id === d);
              const swap = (j: number) => {
                const u = [...cf.uses];
                [u[i], u[j]] = [u[j]!, u[i]!];
                void editor.run("reorder uses-list", [{ op: "reorder_uses", view: cf.id, uses: u }]);
              };
              return (
                <li key={d}>
                  {n && "name" in n ? n.name : d}
                  {!ro && i > 0 && <button onClick={() => swap(i - 1)} title="earlier">↑</button>}
                  {!ro && i < cf.uses.length - 1 && <button onClick={() => swap(i + 1)} title="later">↓</button>}
                </li>
              );
            })}
          </ol>
        </>
      )}
    </>
  );
}

export function Inspector() {
  const { editor } = useEditor();
  useVersion();
  const s = editor.store;
  if (!s.doc || !s.ws) return <aside className="inspector" />;
  const sel = [...s.session.selection];
  const single = sel.length === 1 ? s.node(sel[0]!) : null;
  let body = <Declarations />;
  if (single) {
    const part = s.part(single.part);
    if (part) {
      const dn = part.dataflow.nodes.find((n) => n.id === single.element);
      const cn = part.controlflow.nodes.find((n) => n.id === single.element);
      if (single.viewKind === "dataflow" && dn) body = <DataNodeInspector key={single.id} view={single.view} node={dn} />;
      else if (cn) body = <FlowNodeInspector key={single.id} view={single.view} node={cn} />;
    }
  } else if (sel.length > 1) body = <h3>{sel.length} elements selected</h3>;
  return (
    <aside className="inspector" data-testid="inspector" data-element={single?.element ?? ""}>
      {body}
    </aside>
  );
}
