"""Pass `threads` (res2thr): the resolved program → the static set of threads
(docs/language.md §9.2).

Threads:
- `device`: the control flow of a composite device instance (`PickAndPlace/xAxis`);
- `flow`: the own control flow of a program, or of a composite part whose view uses
  composite devices (it runs inside the innermost device body, docs/language.md §8.2);
- `path`: a path of a parallel block (`PickAndPlace/xAxis/loop`).

A composite function instance without composite devices runs *inside the thread of its
caller* (its top scope is inlined there); its own parallel paths are threads.

The uses-list nesting of docs/language.md §8.2 becomes a **chain**: entering a part whose uses-list
holds composite devices D1..Dn starts D1's thread; the `body` of Di starts the next link; the
last link is the part's own control flow. Each body waits for the link it started to end,
so the devices finish outward. Device faults and errors a device cannot handle go to the
device's **user**: the innermost non-device control flow using it (transitively).

Every thread gets a **rate**: a thread whose only reasons to react are its own timers
(all on one grid of period P and phase φ: no boolean waits, conditions or interrupts, no
blocks or bodies it waits for, an unconnected start) is *periodic* (P, φ) and reacts only
at ticks of that grid; every other thread is base-rate (1, 0). The rate is part of the
semantics, so every task mapping gives the same trace.
"""

from __future__ import annotations

import itertools
import math

from blocks import SourceRef

from ._common import CodegenError
from .ir.res import ResNode, ResPart, ResProgram
from .ir.thr import Entry, Scope, Thread, ThreadKind, ThrProgram


def res2thr(res: ResProgram) -> ThrProgram:
    return _Threads(res).run()


class _Threads:
    def __init__(self, res: ResProgram) -> None:
        self.res = res
        self.threads: list[Thread] = []
        self.scopes: list[Scope] = []
        self.entries: dict[str, Entry] = {}
        self.top: dict[str, int] = {}
        self.path_scope: dict[tuple[str, str], int] = {}
        self.taken: set[str] = set()

    def part(self, path: str) -> ResPart:
        return self.res.parts[path]

    def composite_devices(self, part: ResPart) -> list[ResPart]:
        return [
            self.part(p)
            for p in part.uses
            if self.part(p).kind == "device" and self.part(p).impl == "composite"
        ]

    def _unique(self, path: str) -> str:
        if path not in self.taken and path not in self.res.parts:
            self.taken.add(path)
            return path
        k = 2
        while f"{path}~{k}" in self.taken or f"{path}~{k}" in self.res.parts:
            k += 1
        self.taken.add(f"{path}~{k}")
        return f"{path}~{k}"

    def new_thread(self, path: str, kind: ThreadKind, part: ResPart, ref: SourceRef) -> Thread:
        if kind != "path":
            self.taken.add(path)
        t = Thread(len(self.threads), path, kind, part.path, -1, ref)
        self.threads.append(t)
        return t

    def new_scope(self, part: ResPart, scope: str | None, thread: Thread, name: str) -> Scope:
        assert part.flow is not None
        ref = SourceRef(document=part.ref.document, view=part.flow.view, element=scope)
        if part.kind != "program":
            ref = SourceRef(document=self._decl_doc(part), view=part.flow.view, element=scope)
        s = Scope(len(self.scopes), part.path, scope, thread.id, name, ref)
        self.scopes.append(s)
        thread.scopes.append(s.id)
        if scope is None:
            self.top[part.path] = s.id
        else:
            self.path_scope[(part.path, scope)] = s.id
        return s

    def _decl_doc(self, part: ResPart) -> str:
        return part.document

    def run(self) -> ThrProgram:
        root = self.res.root
        chain = self.enter_chain(root, None, "")
        if chain:
            root_thread = chain[0]
        else:
            t = self.new_thread(root.path, "flow", root, root.ref)
            t.chain_of = root.path
            self.entries[root.path] = Entry(root.path, [t.id])
            t.root = self.fill(root, None, t, root.path).id
            root_thread = t.id
        for t in self.threads:
            t.rate = self.rate(t)
        return ThrProgram(
            self.res,
            self.threads,
            self.scopes,
            self.entries,
            self.top,
            self.path_scope,
            root_thread,
        )

    def enter_chain(
        self, part: ResPart, starter: tuple[int, int, str] | None, user: str
    ) -> list[int]:
        """Threads of a part's entry chain (empty when the part has no composite
        devices and is not the program)."""
        devices = self.composite_devices(part)
        if not devices and part.kind != "program":
            self.entries[part.path] = Entry(part.path, [])
            return []
        if not devices:
            return []
        links: list[Thread] = []
        for d in devices:
            links += self.device_links(d, part.path if part.kind != "device" else user)
        own = self.new_thread(part.path, "flow", part, part.ref) if part.kind != "device" else None
        if own is not None:
            own.chain_of = part.path
            links.append(own)
        for a, b in itertools.pairwise(links):
            a.next_link = b.id
        self.entries[part.path] = Entry(part.path, [t.id for t in links])
        if starter is not None:
            links[0].starter = starter
            self.threads[starter[0]].children.append(links[0].id)
        # fill the own flow's scopes, then hang each link on the body that starts it
        for t in links:
            p = self.part(t.part)
            if t.kind == "flow":
                t.root = self.fill(p, None, t, t.path).id
        for t in links:
            if t.kind != "device" or t.next_link is None:
                continue
            dev = self.part(t.part)
            assert dev.flow is not None
            body = next((n for n in dev.flow.nodes.values() if n.kind == "body"), None)
            if body is None:
                raise CodegenError(f"device {dev.path} has no body", dev.ref)
            sid = (
                self.top[dev.path]
                if body.scope is None
                else self.path_scope[(dev.path, body.scope)]
            )
            holder = self.scopes[sid].thread
            nxt = self.threads[t.next_link]
            nxt.starter = (holder, sid, body.id)
            self.threads[holder].children.append(nxt.id)
        return [t.id for t in links]

    def device_links(self, dev: ResPart, user: str) -> list[Thread]:
        """A composite device's links: its own composite devices' links, then its own
        control flow."""
        links: list[Thread] = []
        for sub in self.composite_devices(dev):
            links += self.device_links(sub, user)
        t = self.new_thread(dev.path, "device", dev, dev.ref)
        t.user = user
        t.chain_of = dev.parent or ""
        links.append(t)
        t.root = self.fill(dev, None, t, dev.path).id
        return links

    def fill(self, part: ResPart, scope: str | None, thread: Thread, name: str) -> Scope:
        """Create the scope instance and everything it runs: inlined callees, path
        threads of its parallel blocks, chains of parts with devices."""
        s = self.new_scope(part, scope, thread, name)
        assert part.flow is not None
        for n in part.flow.scope_nodes(scope):
            if n.kind == "action":
                self.action(part, n, s, thread)
            elif n.kind == "parallel":
                for pid, pname in n.paths:
                    ppath = self._unique(f"{part.path}/{pname}")
                    pt = self.new_thread(ppath, "path", part, n.ref)
                    pt.block = n.id
                    pt.starter = (thread.id, s.id, n.id)
                    thread.children.append(pt.id)
                    pt.root = self.fill(part, pid, pt, ppath).id
            elif n.kind == "body":
                pass  # the chain links are set by enter_chain
        return s

    def action(self, part: ResPart, n: ResNode, s: Scope, thread: Thread) -> None:
        comps = [self.part(p) for p in n.instances if self.part(p).impl == "composite"]
        if not comps:
            return
        if len(n.instances) > 1:
            raise CodegenError(
                "a data-triggered set holding a composite function is not supported by the "
                "code generator: break the set with a variable",
                n.ref,
            )
        callee = comps[0]
        chain = self.enter_chain(callee, (thread.id, s.id, n.id), "")
        if not chain:
            cs = self.fill(callee, None, thread, callee.path)
            cs.caller = (s.id, n.id)

    # ---- rates -------------------------------------------------------------------

    def rate(self, t: Thread) -> tuple[int, int]:
        periods: list[tuple[int, int]] = []
        for sid in t.scopes:
            sc = self.scopes[sid]
            part = self.part(sc.part)
            assert part.flow is not None
            nodes = part.flow.scope_nodes(sc.scope)
            if sid == t.root and part.flow.nodes[part.flow.starts[sc.scope]].out.get("out"):
                return (1, 0)
            for n in nodes:
                if n.kind in ("parallel", "body"):
                    return (1, 0)
                if n.kind == "wait" and any(c is not None for _i, c, _s, _t in n.conditions):
                    return (1, 0)
                if n.kind == "source":
                    if n.interrupt is not None:
                        return (1, 0)
                    periods.append((n.period, n.phase))
                if n.kind == "action":
                    if any(e.condition is not None for e in n.external):
                        return (1, 0)
                    for p in n.instances:
                        c = self.part(p)
                        if c.impl == "composite" and self.entries.get(c.path, Entry("", [])).chain:
                            return (1, 0)
        if not periods:
            return (1, 0)
        g = 0
        for p, _ph in periods:
            g = math.gcd(g, p)
        phases = {ph % g for _p, ph in periods}
        if g <= 1 or len(phases) != 1:
            return (1, 0)
        return (g, phases.pop())
