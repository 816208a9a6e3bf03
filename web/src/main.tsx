import "@xyflow/react/dist/style.css";
import "./ui/styles.css";
import { StrictMode, useEffect, useState } from "react";
import { createRoot } from "react-dom/client";
import { httpApi, onNeedLogin, whoAmI } from "./api/client";
import { Editor } from "./engine/editor";
import { elkGraph, positionsOf } from "./engine/layout";
import { selectTool } from "./engine/tools";
import { App } from "./ui/App";
import { Ctx } from "./ui/context";
import { elkInWorker } from "./ui/elk";
import { Login } from "./ui/Login";

const editor = new Editor(httpApi());
const tool = selectTool(editor);

async function layout(view: string) {
  if (!view) return;
  editor.store.say("laying out…");
  const result = await elkInWorker().layout(elkGraph(editor.store, view));
  await editor.applyLayout(view, positionsOf(result, editor.store));
}

// For tests and benchmarks: the engine, reachable from the page.
(window as unknown as { dualflow: unknown }).dualflow = { editor, tool, layout };

const m = /^\/edit\/([^/]+)/.exec(window.location.pathname);
if (m) {
  editor.open(decodeURIComponent(m[1]!)).catch((e: unknown) => editor.store.say(`cannot open: ${e instanceof Error ? e.message : String(e)}`, "error"));
}

// A server with authentication answers 401 until the page is logged in: then the login
// page replaces the editor, and a login loads the page again (docs/security.md). Asking
// who is logged in runs beside the editor's first requests, never before them.
let loginNeeded = false;
onNeedLogin(() => {
  loginNeeded = true;
});
whoAmI().catch(() => undefined);

function Root() {
  const [login, setLogin] = useState(loginNeeded);
  useEffect(() => {
    if (loginNeeded) setLogin(true);
    return onNeedLogin(() => setLogin(true));
  }, []);
  if (login) return <Login onDone={() => window.location.reload()} />;
  return (
    <Ctx.Provider value={{ editor, tool, layout }}>
      <App />
    </Ctx.Provider>
  );
}

createRoot(document.getElementById("root")!).render(
  <StrictMode>
    <Root />
  </StrictMode>,
);
