// Language and task mapping, as the code view and the run panel choose them.
import type { ErrorInfo } from "../api/client";
import { LANGUAGES, MAPPINGS, mappingText, type Language, type MappingKind } from "../engine/codegen";
import { refTextName } from "../engine/names";
import { useEditor } from "./context";

export interface Target {
  language: Language;
  mapping: MappingKind;
  processors: number;
}

export const mappingOf = (t: Target) => mappingText(t.mapping, t.processors);

export function TargetPicker({ value, onChange, prefix, disabled }: {
  value: Target;
  onChange: (t: Target) => void;
  prefix: string;
  disabled?: boolean;
}) {
  return (
    <>
      <label className="field">
        <span>language</span>
        <select data-testid={`${prefix}-language`} value={value.language} disabled={disabled}
          onChange={(e) => onChange({ ...value, language: e.target.value as Language })}>
          {LANGUAGES.map((l) => <option key={l} value={l}>{l}</option>)}
        </select>
      </label>
      <label className="field">
        <span>mapping</span>
        <span className="row">
          <select data-testid={`${prefix}-mapping`} value={value.mapping} disabled={disabled}
            onChange={(e) => onChange({ ...value, mapping: e.target.value as MappingKind })}>
            {MAPPINGS.map((m) => <option key={m} value={m}>{m}</option>)}
          </select>
          {value.mapping === "multi:N" && (
            <input type="number" min={1} max={64} value={value.processors} disabled={disabled} aria-label="processors"
              data-testid={`${prefix}-processors`} style={{ width: 56 }}
              onChange={(e) => onChange({ ...value, processors: Math.max(1, Math.floor(Number(e.target.value) || 1)) })} />
          )}
        </span>
      </label>
    </>
  );
}

/** A refusal of the server with its code, element and details, never swallowed. */
export function ErrorBox({ error, testid }: { error: ErrorInfo; testid: string }) {
  const ws = useEditor().editor.store.ws;
  return (
    <div className="error-box" role="alert" data-testid={testid} data-code={error.code} data-element={error.element ?? ""}>
      <b>{error.code}</b>{error.element ? <span className="where" title={error.element}> · {refTextName(ws, error.element)}</span> : null} {error.message}
      {error.details && error.details.length > 0 && (
        <ul>
          {error.details.map((d, i) => {
            // `CODE severity REF: message` (a diagnostic's line): the reference by name
            const line = d.message.startsWith(`${d.location}`) ? d.message.slice(d.location.length) : d.message.replace(` ${d.location}:`, ":");
            return <li key={i}><span className="where" title={d.location}>{refTextName(ws, d.location)}</span> {line}</li>;
          })}
        </ul>
      )}
    </div>
  );
}
