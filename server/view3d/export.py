"""A run's replay as one self-contained HTML file (viser's client with the recording
inside): no server, no network.

    replay_html(run_trace, fps=30) -> str

Built on a *separate* ViserServer(port=0), never the app's: a recorder captures every
broadcast of its server, so recording on the shared one would make its viewers see the
export play at full speed (docs/view3d.md). The frames are the trace sampled at `fps`
(the last tick at or before each frame time) on viser's virtual clock, so building does
not wait in real time.
"""

from __future__ import annotations

from .poses import frame
from .scene import MachineScene, start_server, stop_server
from .traces import RunTrace

MAX_FRAMES = 30 * 600  # 10 minutes at 30 fps


def replay_html(rt: RunTrace, fps: float = 30.0, *, dark_mode: bool = False) -> str:
    server = start_server("127.0.0.1", 0)
    try:
        scene = MachineScene(server)
        scene.build(rt.geometry)
        scene.apply(frame(rt.geometry, rt.state(0), pushed=rt.pushed(0)))
        ser = server.get_scene_serializer()
        step = 1.0 / fps
        n = min(MAX_FRAMES, int(rt.duration * fps) + 1)
        last_k = -1
        for i in range(n + 1):
            k = rt.tick_at(min(i * step, rt.duration)) if i < n else rt.ticks - 1
            if k != last_k:
                scene.apply(frame(rt.geometry, rt.state(k), pushed=rt.pushed(k)))
                last_k = k
            ser.insert_sleep(step)
        return ser.as_html(dark_mode=dark_mode)
    finally:
        stop_server(server)
