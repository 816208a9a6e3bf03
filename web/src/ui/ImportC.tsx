// File ▸ Import C function (docs/editor.md, docs/language.md §13): a header and its source
// into a stored library, with a preview of the interfaces first (a dry run of the same
// request). The server applies the mapping rule and its refusals; the dialog only shows
// them. Once imported, the library's functions are in the palette.
import { useEffect, useState } from "react";
import { ApiError, importCFunctions, type CImportResult } from "../api/client";
import { useEditor } from "./context";

const MAX_HEADER = 64_000;
const MAX_SOURCE = 256_000;

interface Picked {
  name: string;
  text: string;
}

async function pick(file: File | undefined, limit: number): Promise<Picked | string> {
  if (!file) return "no file";
  if (file.size > 4 * limit) return `${file.name}: larger than ${limit} characters`;
  const text = await file.text();
  return text.length > limit ? `${file.name}: larger than ${limit} characters` : { name: file.name, text };
}

function refusal(e: unknown): string[] {
  if (e instanceof ApiError) return e.info.details?.length ? e.info.details.map((d) => d.message) : [e.info.message];
  return [e instanceof Error ? e.message : String(e)];
}

export function ImportCFunction({ onDone }: { onDone: () => void }) {
  const { editor } = useEditor();
  const [library, setLibrary] = useState("clib");
  const [header, setHeader] = useState<Picked | null>(null);
  const [source, setSource] = useState<Picked | null>(null);
  const [preview, setPreview] = useState<CImportResult | null>(null);
  const [errors, setErrors] = useState<string[]>([]);
  const [busy, setBusy] = useState(false);
  const nameOk = /^[A-Za-z_][A-Za-z0-9_]{0,63}$/.test(library);
  const body = (dryRun: boolean) => ({
    library,
    header_name: header!.name,
    header: header!.text,
    source_name: source!.name,
    source: source!.text,
    dry_run: dryRun,
  });

  useEffect(() => {
    setPreview(null);
    if (!header || !source || !nameOk) return;
    let live = true;
    importCFunctions(body(true)).then(
      (r) => { if (live) { setPreview(r); setErrors([]); } },
      (e: unknown) => { if (live) setErrors(refusal(e)); },
    );
    return () => { live = false; };
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, [header, source, library]);

  const run = async () => {
    setBusy(true);
    try {
      const r = await importCFunctions(body(false));
      await editor.loadLibrary(r.library);
      editor.store.say(`imported ${r.functions.length} C function(s) into ${r.library} (revision ${r.revision}): in the palette`);
      onDone();
    } catch (e) {
      setErrors(refusal(e));
    } finally {
      setBusy(false);
    }
  };

  const file = (set: (p: Picked | null) => void, limit: number) => async (e: React.ChangeEvent<HTMLInputElement>) => {
    const got = await pick(e.target.files?.[0], limit);
    if (typeof got === "string") { set(null); setErrors([got]); } else set(got);
  };

  return (
    <form className="cimport" onSubmit={(e) => { e.preventDefault(); void run(); }}>
      <label className="field">
        <span>library</span>
        <input value={library} onChange={(e) => setLibrary(e.target.value)} data-testid="cimport-library" />
      </label>
      <label className="field">
        <span>header (.h)</span>
        <input type="file" accept=".h" onChange={file(setHeader, MAX_HEADER)} data-testid="cimport-header" />
      </label>
      <label className="field">
        <span>source (.c)</span>
        <input type="file" accept=".c" onChange={file(setSource, MAX_SOURCE)} data-testid="cimport-source" />
      </label>
      {preview && (
        <table className="cimport-preview" data-testid="cimport-preview">
          <tbody>
            {preview.functions.map((f) => (
              <tr key={f.name} title={f.doc}>
                <td><b>{library}.{f.name}</b></td>
                <td>{f.inputs.map((p) => `${p.name}: ${p.type}`).join(", ")}</td>
                <td>→ {f.outputs.map((p) => `${p.bidirectional ? "↔ " : ""}${p.name}: ${p.type}`).join(", ")}</td>
                <td className="muted">{f.events.join(" | ")}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {errors.length > 0 && (
        <ul className="error" data-testid="cimport-errors">
          {errors.map((m) => <li key={m}>{m}</li>)}
        </ul>
      )}
      <button type="submit" data-testid="cimport-import" disabled={!preview || busy}>Import</button>
    </form>
  );
}
