"""The editor's working copy: its state (document, loader, ids created), id allocation, the
workspace, and the look-ups of parts, nodes, signatures and declarations every handler
uses. The handlers are the mixins of the sibling modules; blocks/_ops/editor.py combines
them and holds the table from operation kind to handler."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from .._model import (
    ActionNode,
    ControlFlowView,
    Document,
    InstanceNode,
    ParallelNode,
)
from .._workspace import LibraryLoader, Part, Workspace, part_of_view
from .errors import OperationError
from .ports import (
    ActionSig,
    flow_node_ports,
)

ID_PREFIX = {
    "start": "s",
    "action": "a",
    "case": "cs",
    "wait": "w",
    "parallel": "par",
    "source": "src",
    "terminal": "t",
    "end": "e",
    "body": "b",
}


def collect_ids(tree: Any, out: set[str]) -> None:
    if isinstance(tree, dict):
        ident = tree.get("id")
        if isinstance(ident, str):
            out.add(ident)
        for v in tree.values():
            collect_ids(v, out)
    elif isinstance(tree, list):
        for v in tree:
            collect_ids(v, out)


def find_by_id(items: Iterable[Any], ident: str) -> Any | None:
    for item in items:
        if getattr(item, "id", None) == ident:
            return item
    return None


def parallel_path_ids(cf: ControlFlowView) -> set[str]:
    return {p.id for n in cf.nodes if isinstance(n, ParallelNode) for p in n.paths}


def nodes_in_paths(cf: ControlFlowView, path_ids: set[str]) -> list[Any]:
    """Every node inside the given paths, nested blocks included."""
    scopes = set(path_ids)
    found: dict[str, Any] = {}
    changed = True
    while changed:
        changed = False
        for n in cf.nodes:
            if n.id not in found and n.scope in scopes:
                found[n.id] = n
                changed = True
                if isinstance(n, ParallelNode):
                    scopes.update(p.id for p in n.paths)
    return list(found.values())


# Lists shorter than this are searched; longer ones get an index (`EditorCore.find`).
_INDEXED_FROM = 16


class _Index:
    """Positions by id of the items of one list, as far as `size` items; checked on every
    hit (the item is still at that position), extended when the list grew at its end, and
    rebuilt when it changed otherwise."""

    __slots__ = ("items", "pos", "size")

    def __init__(self, items: list[Any]) -> None:
        self.items = items  # kept, so that id(items) stays this list's while indexed
        self.pos: dict[str, int] = {}
        self.size = 0
        self.extend()

    def extend(self) -> None:
        items, pos = self.items, self.pos
        for k in range(self.size, len(items)):
            ident = getattr(items[k], "id", None)
            if isinstance(ident, str):
                pos.setdefault(ident, k)
        self.size = len(items)

    def get(self, ident: str) -> tuple[bool, Any | None]:
        """(whether the answer is certain, the item)."""
        items = self.items
        k = self.pos.get(ident)
        if k is None:
            if len(items) > self.size:
                self.extend()
                k = self.pos.get(ident)
            if k is None:
                return False, None
        if k < len(items) and getattr(items[k], "id", None) == ident:
            return True, items[k]
        return False, None


class EditorCore:
    """The working copy of one `apply_ops` call and the look-ups its handlers share."""

    def __init__(
        self, doc: Document, loader: LibraryLoader, data: dict[str, Any] | None = None
    ) -> None:
        """`data`: the JSON form of `doc` when the caller has it (saves dumping it again)."""
        self.doc = doc
        self.loader = loader
        self.created: list[str] = []
        self.ids: set[str] = set()
        collect_ids(doc.model_dump(mode="json") if data is None else data, self.ids)
        self._ws: Workspace | None = None
        self._indexes: dict[int, _Index] = {}

    def find(self, items: list[Any], ident: str) -> Any | None:
        """`find_by_id(items, ident)` in constant time for long lists of the document: the
        first item whose id is `ident`. A miss or a stale position is answered by a
        search (and the index rebuilt), so an index never answers wrong."""
        if len(items) < _INDEXED_FROM:
            return find_by_id(items, ident)
        index = self._indexes.get(id(items))
        if index is not None and index.items is items:
            certain, found = index.get(ident)
            if certain:
                return found
        found = find_by_id(items, ident)
        if found is not None or index is None or index.items is not items:
            index = _Index(items)
            self._indexes[id(items)] = index
            if found is not None:
                # the index's answer is the first match too (ids are unique in a view)
                certain, again = index.get(ident)
                if not certain or again is not found:
                    del self._indexes[id(items)]
        return found

    def new_id(self, prefix: str) -> str:
        while True:
            n = self.doc.next_id
            self.doc.next_id = n + 1
            ident = f"{prefix}{n}"
            if ident not in self.ids:
                self.ids.add(ident)
                self.created.append(ident)
                return ident

    @property
    def ws(self) -> Workspace:
        if self._ws is None or self._ws.document is not self.doc:
            self._ws = Workspace(self.doc, self.loader)
        return self._ws

    def _part(self, view: str) -> Part:
        part = part_of_view(self.doc, view)
        if part is None:
            raise OperationError("unknown_view", f"there is no view {view!r}", view)
        return part

    def df_part(self, view: str) -> Part:
        part = self._part(view)
        if part.dataflow.id != view:
            raise OperationError("wrong_view", f"{view!r} is not a data-flow view", view)
        return part

    def cf_part(self, view: str) -> Part:
        part = self._part(view)
        if part.controlflow.id != view:
            raise OperationError("wrong_view", f"{view!r} is not a control-flow view", view)
        return part

    def df_node(self, part: Part, ident: str) -> Any:
        node = self.find(part.dataflow.nodes, ident)
        if node is None:
            raise OperationError(
                "unknown_element", f"no node {ident!r} in view {part.dataflow.id!r}", ident
            )
        return node

    def cf_node(self, part: Part, ident: str) -> Any:
        node = self.find(part.controlflow.nodes, ident)
        if node is None:
            raise OperationError(
                "unknown_element", f"no node {ident!r} in view {part.controlflow.id!r}", ident
            )
        return node

    def drop_layout(self, view: str, ids: Iterable[str]) -> None:
        boxes = self.doc.layout.get(view)
        if not boxes:
            return
        for ident in ids:
            boxes.pop(ident, None)
        if not boxes:
            del self.doc.layout[view]

    def events_of(self, function: str) -> list[str] | None:
        resolved = self.ws.function(function)
        return list(resolved.decl.events) if resolved is not None else None

    def sig(self, part: Part, action: ActionNode) -> ActionSig:
        names: dict[str, str] = {}
        events: dict[str, list[str]] = {}
        for ident in action.instances:
            node = self.find(part.dataflow.nodes, ident)
            if isinstance(node, InstanceNode):
                names[ident] = node.name
                found = self.events_of(node.function)
                events[ident] = found if found is not None else ["done"]
        return ActionSig(
            tuple(action.instances),
            names,
            events,
            tuple((x.id, x.name) for x in action.external),
        )

    def sigs(self, part: Part) -> dict[str, ActionSig]:
        return {
            n.id: self.sig(part, n) for n in part.controlflow.nodes if isinstance(n, ActionNode)
        }

    def node_ports(self, part: Part, node: Any) -> list[str]:
        sig = self.sig(part, node) if isinstance(node, ActionNode) else None
        return flow_node_ports(node, sig)
