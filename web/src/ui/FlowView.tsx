// One canvas: a view of the open part, in its own ReactFlowProvider (unique id per view).
// Pointer events go to the tool state machine; the canvas keeps only transient positions
// while dragging.
import {
  Background,
  ControlButton,
  Controls,
  MiniMap,
  ReactFlow,
  ReactFlowProvider,
  applyEdgeChanges,
  applyNodeChanges,
  getNodesBounds,
  useReactFlow,
  useStoreApi,
  type Connection,
  type Edge,
  type EdgeChange,
  type NodeChange,
  type Viewport,
  type XYPosition,
} from "@xyflow/react";
import { useCallback, useEffect, useLayoutEffect, useMemo, useRef, useState, useSyncExternalStore, type DragEvent, type MouseEvent } from "react";
import { ViewAdapter, type FlowEdge, type FlowNode } from "../adapter";
import { paletteOf, paletteKey } from "../engine/palette";
import { useEditor } from "./context";
import { edgeTypes, Markers } from "./edges";
import { nodeTypes } from "./nodes";

export interface Menu {
  x: number;
  y: number;
  items: { label: string; run: () => void; disabled?: boolean }[];
}

interface Props {
  view: string;
  title: string;
  onMenu: (m: Menu | null) => void;
  onInsert?: () => void; // the "Insert a function" picker
}

export function FlowView(props: Props) {
  return (
    <ReactFlowProvider>
      <Canvas {...props} />
    </ReactFlowProvider>
  );
}

const BIG = 400;
const MULTI_SELECT = ["Meta", "Control"];
const FIT = { padding: 0.15, maxZoom: 1.2 };
const START = { x: 20, y: 30, zoom: 0.9 };
const PRO = { hideAttribution: true };
const onDragOver = (e: DragEvent) => {
  e.preventDefault();
  e.dataTransfer.dropEffect = "copy";
};

interface Box {
  x: number;
  y: number;
  w: number;
  h: number;
}

const overlaps = (a: Box, b: Box) => a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h;
const inside = (a: Box, b: Box) => a.x >= b.x && a.y >= b.y && a.x + a.w <= b.x + b.w && a.y + a.h <= b.y + b.h;
const boxOf = (n: FlowNode): Box => ({ x: n.position.x, y: n.position.y, w: n.width ?? 0, h: n.height ?? 0 });
const around = (a: Box, b: Box): Box => {
  const x = Math.min(a.x, b.x);
  const y = Math.min(a.y, b.y);
  return { x, y, w: Math.max(a.x + a.w, b.x + b.w) - x, h: Math.max(a.y + a.h, b.y + b.h) - y };
};

/** What React Flow is given of a large view: the nodes and edges near a window of the
 * flow (three screens wide and high around the one shown), and the ends of every edge
 * that crosses it. React Flow does work in the number of nodes and edges it holds on
 * every change of its store (each drag or pan frame searches all of them for the visible
 * ones), so it holds a few hundred instead of thousands; `onlyRenderVisibleElements`
 * still draws only what is on screen. */
function windowOf(nodes: readonly FlowNode[], edges: readonly FlowEdge[], win: Box) {
  const boxes = new Map<string, Box>();
  const ids = new Set<string>();
  for (const n of nodes) {
    const b = boxOf(n);
    boxes.set(n.id, b);
    if (n.selected || overlaps(b, win)) ids.add(n.id);
  }
  const edgeIds = new Set<string>();
  for (const e of edges) {
    const a = boxes.get(e.source);
    const b = boxes.get(e.target);
    if (ids.has(e.source) || ids.has(e.target) || (a && b && overlaps(around(a, b), win))) edgeIds.add(e.id);
  }
  for (const e of edges) {
    if (edgeIds.has(e.id)) {
      ids.add(e.source);
      ids.add(e.target);
    }
  }
  return { ids, edgeIds };
}

export const viewApis = new Map<string, ReturnType<typeof useReactFlow>>();

function Canvas({ view, title, onMenu, onInsert }: Props) {
  const { editor, tool, layout } = useEditor();
  const store = editor.store;
  const version = useSyncExternalStore(store.subscribe, store.getVersion);
  const adapter = useMemo(() => new ViewAdapter(view), [view]);
  const rf = useReactFlow<FlowNode, FlowEdge>();
  const rfStore = useStoreApi<FlowNode, FlowEdge>();
  // During a drag gesture React Flow owns the dragged nodes' positions: each frame's
  // position changes go to its store only (this component does not render, the window
  // is not recomputed); the last positions are kept here and committed to our nodes
  // when the gesture ends (its final, non-dragging change).
  const live = useRef<Map<string, XYPosition> | null>(null);
  const derivedNodes = useMemo(() => adapter.flowNodes(store), [adapter, store, version]);
  const derivedEdges = useMemo(() => adapter.flowEdges(store), [adapter, store, version]);
  const [nodes, setNodes] = useState(derivedNodes);
  const [edges, setEdges] = useState(derivedEdges);
  useEffect(() => setNodes(derivedNodes), [derivedNodes]);
  useEffect(() => setEdges(derivedEdges), [derivedEdges]);
  const wrapper = useRef<HTMLDivElement>(null);
  // A large view opens at its top left corner at a readable zoom instead of fitting it
  // all (which would draw every block at once, too small to read).
  const bigAtMount = useRef(derivedNodes.length > BIG);
  // An empty view is not fitted when its first node comes (React Flow's fit-on-init
  // waits for nodes: the first drop would re-fit the view and the block would jump).
  const fitAtMount = useRef(derivedNodes.length > 0 && !bigAtMount.current);
  const big = nodes.length > BIG;

  // Large views: the window of the flow React Flow is given, moved when the screen leaves
  // it (null until the canvas has a size: nothing is given before that).
  const [win, setWin] = useState<Box | null>(null);
  const follow = useCallback((vp: Viewport) => {
    const el = wrapper.current;
    if (!el || !el.clientWidth) return;
    const w = el.clientWidth / vp.zoom;
    const h = el.clientHeight / vp.zoom;
    const screen = { x: -vp.x / vp.zoom, y: -vp.y / vp.zoom, w, h };
    setWin((cur) => (cur && inside(screen, cur) ? cur : { x: screen.x - w, y: screen.y - h, w: 3 * w, h: 3 * h }));
  }, []);
  useLayoutEffect(() => {
    if (big) follow(rf.getViewport());
  }, [big, follow, rf]);
  const shown = useMemo(() => (big && win ? windowOf(derivedNodes, derivedEdges, win) : null), [big, win, derivedNodes, derivedEdges]);
  const rfNodes = useMemo(() => {
    const moving = live.current;
    const held = !big ? nodes : shown ? nodes.filter((n) => shown.ids.has(n.id) || n.dragging || moving?.has(n.id)) : [];
    // (Rendered during a gesture: React Flow is given the positions it holds.)
    return moving ? held.map((n) => (moving.has(n.id) ? { ...n, position: moving.get(n.id)!, dragging: true } : n)) : held;
  }, [big, nodes, shown]);
  const rfEdges = useMemo(() => (!big ? edges : shown ? edges.filter((e) => shown.edgeIds.has(e.id)) : []), [big, edges, shown]);

  // Fitting a large view fits all of it, not only what React Flow holds.
  const fitAll = useCallback(
    () => rf.fitBounds(getNodesBounds(derivedNodes), { padding: 0.15 }),
    [rf, derivedNodes],
  );
  // Every Fit (menu, key, context menu, button) goes through here; when the fitted view is
  // drawn, the view's `data-fits` counts it, so a caller (a test) knows the fit is done.
  const fit = useCallback(async () => {
    await (big ? fitAll() : rf.fitView(FIT));
    requestAnimationFrame(() =>
      requestAnimationFrame(() => {
        const el = wrapper.current;
        if (el) el.dataset.fits = String(Number(el.dataset.fits ?? "0") + 1);
      }),
    );
    return true;
  }, [big, fitAll, rf]);
  useEffect(() => {
    viewApis.set(view, { ...rf, fitView: fit } as never);
    return () => {
      viewApis.delete(view);
    };
  }, [rf, view, fit]);

  // Reveal an element (a diagnostic was clicked).
  const reveal = store.session.reveal;
  useEffect(() => {
    if (!reveal || reveal.view !== view) return;
    const box = store.view(view).layout.get(reveal.element);
    const rec = store.node(`${view}/${reveal.element}`);
    if (box) rf.setCenter(box.x + (rec?.width ?? 100) / 2, box.y + (rec?.height ?? 40) / 2, { zoom: Math.max(rf.getZoom(), 1), duration: 0 });
    else {
      const conn = store.records.get(`${view}/${reveal.element}`);
      if (conn?.typeName === "connection") {
        const a = store.view(view).layout.get(conn.source.node.split("/")[1]!);
        if (a) rf.setCenter(a.x + 100, a.y + 30, { zoom: Math.max(rf.getZoom(), 1), duration: 0 });
      }
    }
  }, [reveal?.seq]); // eslint-disable-line react-hooks/exhaustive-deps

  const select = useCallback(
    (changes: { id: string; selected: boolean }[]) => {
      const sel = new Set([...store.session.selection].filter((id) => id.startsWith(`${view}/`)));
      for (const c of changes) {
        if (c.selected) sel.add(c.id);
        else sel.delete(c.id);
      }
      store.session = { ...store.session, focusView: view };
      editor.select(sel);
    },
    [editor, store, view],
  );

  const onNodesChange = useCallback(
    (changes: NodeChange<FlowNode>[]) => {
      const sel = changes.filter((c) => c.type === "select");
      const local = changes.filter((c) => c.type === "position" || c.type === "dimensions");
      const moved = local.filter((c) => c.type === "position" && c.dragging && c.position);
      const rest = moved.length ? local.filter((c) => !moved.includes(c)) : local;
      if (moved.length) {
        const moving = (live.current ??= new Map());
        for (const c of moved) if (c.type === "position") moving.set(c.id, c.position!);
        const s = rfStore.getState();
        s.setNodes(applyNodeChanges(moved, s.nodes));
      }
      if (rest.length) {
        if (rest.some((c) => c.type === "position")) live.current = null;
        setNodes((ns) => applyNodeChanges(rest, ns));
      }
      if (sel.length) select(sel.map((c) => ({ id: c.id, selected: (c as { selected: boolean }).selected })));
    },
    [select, rfStore],
  );
  const onEdgesChange = useCallback(
    (changes: EdgeChange<FlowEdge>[]) => {
      const sel = changes.filter((c) => c.type === "select");
      if (sel.length) select(sel.map((c) => ({ id: c.id, selected: (c as { selected: boolean }).selected })));
      const other = changes.filter((c) => c.type !== "select" && c.type !== "remove");
      if (other.length) setEdges((es) => applyEdgeChanges(other, es));
    },
    [select],
  );

  const isValidConnection = useCallback(
    (c: Connection | Edge) =>
      tool.send({
        type: "connect_over",
        source: c.source,
        sourceHandle: c.sourceHandle ?? "",
        target: c.target,
        targetHandle: c.targetHandle ?? "",
      }) === true,
    [tool],
  );
  const onConnect = useCallback(
    (c: Connection) =>
      tool.send({ type: "connect", source: c.source, sourceHandle: c.sourceHandle ?? "", target: c.target, targetHandle: c.targetHandle ?? "" }),
    [tool],
  );

  const onDrop = useCallback(
    (e: DragEvent) => {
      e.preventDefault();
      const key = e.dataTransfer.getData("application/x-dualflow");
      if (!key || !store.ws) return;
      const item = paletteOf(store.ws).flatMap((g) => g.items).find((i) => paletteKey(i) === key);
      if (!item) return;
      const at = rf.screenToFlowPosition({ x: e.clientX, y: e.clientY });
      void editor.drop(item, view, at);
    },
    [editor, rf, store, view],
  );

  const onNodeContextMenu = useCallback(
    (e: MouseEvent, node: FlowNode) => {
      e.preventDefault();
      const rec = node.data.record;
      const impl = editor.implementationTab(rec);
      if (!store.session.selection.has(rec.id)) editor.select([rec.id]);
      onMenu({
        x: e.clientX,
        y: e.clientY,
        items: [
          { label: "Open implementation", run: () => impl && editor.openTab(impl), disabled: !impl },
          { label: "Copy", run: () => editor.copy(view) },
          { label: "Delete", run: () => void editor.deleteSelection(view), disabled: rec.readOnly || rec.kind === "start" },
        ],
      });
    },
    [editor, onMenu, store, view],
  );
  // The empty canvas: insert, paste, lay out, fit.
  const onPaneContextMenu = useCallback(
    (e: MouseEvent | globalThis.MouseEvent) => {
      e.preventDefault();
      store.session = { ...store.session, focusView: view };
      const ro = store.readOnly || !!store.ws?.partOfView(view)?.doc;
      onMenu({
        x: e.clientX,
        y: e.clientY,
        items: [
          { label: "Insert function…", run: () => onInsert?.(), disabled: ro || !onInsert },
          { label: "Paste", run: () => void editor.paste(view), disabled: ro },
          { label: "Auto-layout", run: () => void layout(view), disabled: ro },
          { label: "Fit", run: () => void fit() },
        ],
      });
    },
    [editor, layout, onInsert, onMenu, store, view, fit, rf],
  );
  const onEdgeContextMenu = useCallback(
    (e: MouseEvent, edge: FlowEdge) => {
      e.preventDefault();
      editor.select([edge.id]);
      const rec = edge.data!.record;
      onMenu({
        x: e.clientX,
        y: e.clientY,
        items: [
          { label: "Insert variable", run: () => void editor.insertVariable(edge.id), disabled: rec.control || store.readOnly },
          { label: "Expand", run: () => void editor.expand(edge.id), disabled: rec.control || store.readOnly || !rec.structured },
          { label: "Compress", run: () => void editor.compress(edge.id), disabled: rec.control || store.readOnly || rec.source.path.length < 2 },
          { label: "Delete", run: () => void editor.deleteSelection(view), disabled: store.readOnly },
        ],
      });
    },
    [editor, onMenu, store, view],
  );

  // Every prop given to React Flow keeps its identity between renders: it copies each
  // changed one into its store, and every store change re-runs all of its selectors (one
  // render per drag frame would otherwise cost a dozen store updates).
  const onConnectStart = useCallback(
    (_: unknown, p: { nodeId: string | null; handleId: string | null }) => tool.send({ type: "connect_start", node: p.nodeId ?? "", handle: p.handleId ?? "" }),
    [tool],
  );
  const onConnectEnd = useCallback(() => tool.send({ type: "connect_end" }), [tool]);
  const onNodeDragStart = useCallback(
    (_: unknown, n: FlowNode, ns: FlowNode[]) => tool.send({ type: "drag_start", view, nodes: (ns.length ? ns : [n]).map((x) => x.id) }),
    [tool, view],
  );
  const onNodeDragStop = useCallback(
    (_: unknown, n: FlowNode, ns: FlowNode[]) =>
      tool.send({
        type: "drag_stop",
        view,
        moves: (ns.length ? ns : [n]).filter((x) => x.data.record.kind !== "path").map((x) => ({ element: x.data.record.element, x: x.position.x, y: x.position.y })),
      }),
    [tool, view],
  );
  const onPaneClick = useCallback(() => onMenu(null), [onMenu]);
  // Hovering an element lights its counterparts in the other view (engine/counterparts.ts).
  // Not during a drag, a pan or a new connection: each change re-renders both views, and
  // the pointer passes over many elements then.
  const hover = useCallback((id: string | null) => {
    if (id !== null && (live.current || store.session.connecting || rfStore.getState().paneDragging)) return;
    if (store.session.hover !== id) store.patchSession({ hover: id });
  }, [store, rfStore]);
  const onNodeMouseEnter = useCallback((_: unknown, n: FlowNode) => hover(n.id), [hover]);
  const onEdgeMouseEnter = useCallback((_: unknown, e: FlowEdge) => hover(e.id), [hover]);
  const onLeave = useCallback(() => hover(null), [hover]);

  // A selection made in the other view: when none of its counterparts here is on screen,
  // bring the first one to the centre (the zoom stays).
  const selection = store.session.selection;
  useEffect(() => {
    if (store.session.focusView === view || !selection.size) return;
    const el = wrapper.current;
    if (!el || !el.clientWidth) return;
    const boxes = [...store.linked()]
      .filter((id) => id.startsWith(`${view}/`))
      .map((id) => {
        const b = store.view(view).layout.get(id.slice(view.length + 1));
        const rec = store.node(id);
        return b && rec ? { x: b.x, y: b.y, w: rec.width, h: rec.height } : null;
      })
      .filter((b): b is Box => b !== null);
    if (!boxes.length) return;
    const vp = rf.getViewport();
    const screen = { x: -vp.x / vp.zoom, y: -vp.y / vp.zoom, w: el.clientWidth / vp.zoom, h: el.clientHeight / vp.zoom };
    if (boxes.some((b) => inside(b, screen))) return;
    const b = boxes[0]!;
    void rf.setCenter(b.x + b.w / 2, b.y + b.h / 2, { zoom: vp.zoom, duration: 0 });
  }, [selection]); // eslint-disable-line react-hooks/exhaustive-deps
  const onMove = useCallback((_: unknown, vp: Viewport) => follow(vp), [follow]);

  // Large views: no minimap, and only what is on screen is rendered (docs/editor.md).
  const connecting = store.session.connecting;
  const reason = connecting?.reason;
  return (
    <div className="view" data-view={view} ref={wrapper} onMouseDownCapture={() => (store.session = { ...store.session, focusView: view })}>
      <div className="view-title">{title}</div>
      <Markers view={view} />
      <ReactFlow<FlowNode, FlowEdge>
        id={`rf-${view}`}
        nodes={rfNodes}
        edges={rfEdges}
        nodeTypes={nodeTypes}
        edgeTypes={edgeTypes}
        onNodesChange={onNodesChange}
        onEdgesChange={onEdgesChange}
        isValidConnection={isValidConnection}
        onConnect={onConnect}
        onConnectStart={onConnectStart}
        onConnectEnd={onConnectEnd}
        onNodeDragStart={onNodeDragStart}
        onNodeDragStop={onNodeDragStop}
        onNodeContextMenu={onNodeContextMenu}
        onEdgeContextMenu={onEdgeContextMenu}
        onPaneContextMenu={onPaneContextMenu}
        onPaneClick={onPaneClick}
        onNodeMouseEnter={onNodeMouseEnter}
        onNodeMouseLeave={onLeave}
        onEdgeMouseEnter={onEdgeMouseEnter}
        onEdgeMouseLeave={onLeave}
        onDragOver={onDragOver}
        onDrop={onDrop}
        deleteKeyCode={null}
        selectionKeyCode="Shift"
        multiSelectionKeyCode={MULTI_SELECT}
        fitView={fitAtMount.current}
        fitViewOptions={FIT}
        defaultViewport={START}
        minZoom={0.05}
        maxZoom={3}
        proOptions={PRO}
        connectionRadius={24}
        onlyRenderVisibleElements={big}
        onMove={big ? onMove : undefined}
        elevateNodesOnSelect={false}
      >
        <Background gap={20} size={1} />
        <Controls showInteractive={false} showFitView={false}>
          <ControlButton className="react-flow__controls-fitview" onClick={() => void fit()} title="Fit view" aria-label="Fit view">
            ⤢
          </ControlButton>
        </Controls>
        {!big && <MiniMap pannable zoomable nodeStrokeWidth={2} style={{ width: 120, height: 80 }} />}
      </ReactFlow>
      {reason && (
        <div className="refusal" role="alert" data-testid="connect-refusal">
          {reason}
        </div>
      )}
    </div>
  );
}
