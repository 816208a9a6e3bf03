"""The 3D view of the simulated machine (docs/editor.md, issue #6), with viser 1.1.1.

    geometry.py      Geometry from a scenario (+ the program's targets)   pure
    poses.py         machine state (trace row / progress line) → scene frame   pure
    interference.py  trace arrays → interference intervals   pure
    traces.py        a run's trace loaded once (cached), states at a tick
    scene.py         the viser scene tree built from a Geometry, frames applied
    service.py       View3D: the app's viser server (lazy, stopped at shutdown), live, replay
    export.py        a self-contained HTML replay from a separate ViserServer(port=0)
    proxy.py         the client page at /viser/ and the same-origin websocket proxy

See docs/view3d.md.
"""

from .geometry import Geometry, geometry_from_scenario, targets_from_document
from .interference import Interval, interference
from .poses import Frame, MachineState, frame

__all__ = [
    "Frame",
    "Geometry",
    "Interval",
    "MachineState",
    "frame",
    "geometry_from_scenario",
    "interference",
    "targets_from_document",
]
