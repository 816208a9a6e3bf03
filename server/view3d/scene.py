"""The machine's viser scene tree, built from a Geometry; frames (poses.py) applied to it.

    ms = MachineScene(server)          # a viser.ViserServer
    ms.build(geometry)                 # (re)creates /m/...
    ms.apply(frame)                    # positions, colours, visibility in one client frame
    ms.handles["/m/x"].position        # what the clients were sent

Callers serialise access (View3D holds a lock); viser itself is thread-safe.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .geometry import BASE_MARGIN, FINGER_H, GANTRY_Z, OBJECT_H, Geometry
from .poses import (
    BASE,
    CARRIAGE,
    FINGER,
    FINGER_L,
    FINGER_R,
    GREY,
    GRIP,
    OBJECT,
    OBJECT_FREE,
    ROOT,
    STOP_IDLE,
    STOPS,
    TABLE,
    Frame,
    MachineState,
    finger_offset,
    frame,
)

STOP_T = 0.004  # thickness of an end-stop zone slab (m)


def _close(a: Any, b: Any) -> bool:
    return bool(np.allclose(np.asarray(a, dtype=float), np.asarray(b, dtype=float), atol=0, rtol=0))


class MachineScene:
    def __init__(self, server: Any) -> None:
        self.server = server
        self.handles: dict[str, Any] = {}
        self.geometry: Geometry | None = None
        self._applied: dict[tuple[str, str], Any] = {}

    def build(self, g: Geometry) -> None:
        scene = self.server.scene
        with self.server.atomic():
            if self.handles:
                scene.remove_by_name(ROOT)
            self.handles = {}
            self._applied = {}
            self.geometry = g
            h = self.handles
            h[ROOT] = scene.add_frame(ROOT, show_axes=False)
            x0, x1 = g.x.low - BASE_MARGIN, g.x.high + BASE_MARGIN
            y0, y1 = g.y.low - BASE_MARGIN, g.y.high + BASE_MARGIN
            h[BASE] = scene.add_box(
                BASE,
                color=(215, 215, 220),
                dimensions=(x1 - x0, y1 - y0, 0.01),
                position=((x0 + x1) / 2, (y0 + y1) / 2, -0.005),
            )
            # the carriage: a gantry beam across the y travel, moving in x
            h[CARRIAGE] = scene.add_frame(CARRIAGE, show_axes=False, position=(g.x.initial, 0, 0))
            h[CARRIAGE + "/beam"] = scene.add_box(
                CARRIAGE + "/beam",
                color=GREY,
                dimensions=(0.03, y1 - y0, 0.02),
                position=(0.0, (y0 + y1) / 2, GANTRY_Z),
            )
            # the table: a slide on the beam, moving in y, carrying the wrist
            h[TABLE] = scene.add_frame(TABLE, show_axes=False, position=(0, g.y.initial, 0))
            h[TABLE + "/slide"] = scene.add_box(
                TABLE + "/slide",
                color=(120, 120, 135),
                dimensions=(0.045, 0.04, 0.02),
                position=(0.0, 0.0, GANTRY_Z - 0.02),
            )
            h[GRIP] = scene.add_frame(GRIP, show_axes=False)
            wrist_h = GANTRY_Z - 0.03 - FINGER_H
            h[GRIP + "/wrist"] = scene.add_box(
                GRIP + "/wrist",
                color=(110, 110, 125),
                dimensions=(0.012, 0.012, wrist_h),
                position=(0.0, 0.0, FINGER_H + wrist_h / 2),
            )
            reach = 2 * finger_offset(g, g.fingers.high) + g.finger_thickness
            h[GRIP + "/palm"] = scene.add_box(
                GRIP + "/palm",
                color=(110, 110, 125),
                dimensions=(reach, g.finger_depth, 0.006),
                position=(0.0, 0.0, FINGER_H + 0.003),
            )
            off = finger_offset(g, g.fingers.initial)
            for name, sign in ((FINGER_L, -1.0), (FINGER_R, 1.0)):
                h[name] = scene.add_box(
                    name,
                    color=FINGER,
                    dimensions=(g.finger_thickness, g.finger_depth, FINGER_H),
                    position=(sign * off, 0.0, FINGER_H / 2),
                )
            if g.object is not None:
                o = g.object
                h[OBJECT] = scene.add_box(
                    OBJECT,
                    color=OBJECT_FREE,
                    dimensions=(o.width, o.depth, OBJECT_H),
                    position=(o.x, o.y, OBJECT_H / 2),
                )
            h[ROOT + "/markers"] = scene.add_frame(ROOT + "/markers", show_axes=False)
            h[ROOT + "/stops"] = scene.add_frame(ROOT + "/stops", show_axes=False)
            for label, (px, py) in sorted(g.markers.items()):
                name = f"{ROOT}/markers/{label}"
                h[name] = scene.add_box(
                    name,
                    color=(200, 40, 160) if label == "P2" else (40, 120, 200),
                    dimensions=(0.012, 0.012, 0.001),
                    position=(px, py, 0.0005),
                    opacity=0.8,
                )
                h[name + "/label"] = scene.add_label(
                    name + "/label", label, position=(0.0, 0.0, 0.01)
                )
            for (axis, side), name in STOPS.items():
                if axis == "x":
                    at = g.x.low if side == "low" else g.x.high
                    # the wrist's x limit, drawn just outside the travel
                    cx = at - STOP_T / 2 if side == "low" else at + STOP_T / 2
                    dims, pos = (STOP_T, y1 - y0, 0.012), (cx, (y0 + y1) / 2, 0.006)
                else:
                    at = g.y.low if side == "low" else g.y.high
                    cy = at - STOP_T / 2 if side == "low" else at + STOP_T / 2
                    dims, pos = (x1 - x0, STOP_T, 0.012), ((x0 + x1) / 2, cy, 0.006)
                h[name] = scene.add_box(
                    name, color=STOP_IDLE, dimensions=dims, position=pos, opacity=0.6
                )
            # in front of the table, above it: the whole travel fills a small view
            self.server.initial_camera.position = (
                (x0 + x1) / 2 - 0.05,
                y0 - 0.22,
                0.30,
            )
            self.server.initial_camera.look_at = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
            self.server.initial_camera.up = (0.0, 0.0, 1.0)
        initial = MachineState.from_channels(
            {
                "x.pos": g.x.initial,
                "y.pos": g.y.initial,
                "fingers.pos": g.fingers.initial,
                "object.present": 1.0 if g.object else 0.0,
                "object.x": g.object.x if g.object else float("nan"),
                "object.y": g.object.y if g.object else float("nan"),
            }
        )
        self.apply(frame(g, initial))

    def apply(self, f: Frame) -> None:
        """Assign what changed, inside atomic() (one client frame)."""
        with self.server.atomic():
            for name, pos in f.positions.items():
                self._set(name, "position", pos)
            for name, color in f.colors.items():
                self._set(name, "color", color)
            for name, vis in f.visible.items():
                self._set(name, "visible", vis)

    def _set(self, name: str, prop: str, value: Any) -> None:
        handle = self.handles.get(name)
        if handle is None:
            return
        key = (name, prop)
        last = self._applied.get(key)
        if last is not None and _close(last, value):
            return
        setattr(handle, prop, value)
        self._applied[key] = value


PROXY_HEADER = "X-Dualflow-Proxy"


def start_server(host: str = "127.0.0.1", port: int = 0, secret: str | None = None) -> Any:
    """A viser.ViserServer without its console panel (it prints even with verbose=False);
    the caller stops it (`stop_server`). Its websocket serves only connections whose
    handshake carries `X-Dualflow-Proxy: secret` (the app's proxy adds it; a browser
    cannot): any other is closed (1008) before the scene is sent (docs/security.md
    "The 3D view"). Without a `secret` a random one no one knows."""
    import contextlib
    import io
    import secrets

    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    _require_secret(server, secret or secrets.token_urlsafe(32))
    # viser's own control panel starts minimised (replayed to every client that connects):
    # the scene is the point of the view, and the run panel has its own controls.
    server.gui.main_panel.minimize()
    return server


def _require_secret(server: Any, secret: str) -> None:
    """viser (pinned, pyproject.toml) has no hook on its handshake; its websocket server
    runs its connect callbacks, in order and awaited, after it registered the raw
    connection and before it sends anything. The first callback closes a connection
    without the secret; the rest then finds it closed and ends (test_view3d_units.py)."""
    import hmac

    ws_server = server._websock_server
    expected = secret.encode()

    async def check(client: Any) -> None:
        connection = ws_server._live_connections.get(client.client_id)
        if connection is None:
            return
        given = connection.request.headers.get(PROXY_HEADER, "") if connection.request else ""
        if not hmac.compare_digest(given.encode(), expected):
            await connection.close(1008, "only through the Dualflow server's /viser proxy")

    ws_server._client_connect_cb.insert(0, check)


def stop_server(server: Any) -> None:
    import contextlib
    import io

    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
