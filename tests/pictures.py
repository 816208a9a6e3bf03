"""Pictures for the docs (README, docs/*.md), taken by the browser tests.

A test hands its screenshot to `taken(name, png)`: the fresh picture is written to
`var/pictures/NAME` (never into the tree, so `make test` leaves `git status` clean) and
compared with the committed `docs/NAME`: same size in pixels, and a small grey thumbnail of
each within a tolerance, so a picture that no longer shows what the docs say fails the
test. `make docs-images` runs these tests with DUALFLOW_PICTURES=write (no comparison:
the change is deliberate) and copies the fresh pictures into docs/.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
FRESH = ROOT / "var" / "pictures"

THUMB = (48, 27)
# Mean absolute difference of the grey thumbnails, 0-255: the 3D scene's shading, the
# times shown and the plots' details vary between runs; a different layout, an empty
# view or another program does not stay under it.
TOLERANCE = 24.0


def _thumbnail(png: bytes) -> tuple[tuple[int, int], list[int]]:
    from PIL import Image

    image = Image.open(io.BytesIO(png))
    size = image.size
    grey = image.convert("L").resize(THUMB, Image.Resampling.BOX)
    return size, list(grey.tobytes())


def difference(a: bytes, b: bytes) -> tuple[tuple[int, int], tuple[int, int], float]:
    """Both pictures' sizes and the mean absolute difference of their thumbnails."""
    size_a, ta = _thumbnail(a)
    size_b, tb = _thumbnail(b)
    return size_a, size_b, sum(abs(x - y) for x, y in zip(ta, tb, strict=True)) / len(ta)


def taken(name: str, png: bytes) -> Path:
    """Write the fresh picture under var/pictures and check it against docs/NAME."""
    FRESH.mkdir(parents=True, exist_ok=True)
    fresh = FRESH / name
    fresh.write_bytes(png)
    if os.environ.get("DUALFLOW_PICTURES") == "write":
        return fresh
    committed = DOCS / name
    assert committed.is_file(), f"docs/{name} is missing: run `make docs-images`"
    size_new, size_old, diff = difference(png, committed.read_bytes())
    assert size_new == size_old, (
        f"{fresh} is {size_new} pixels, docs/{name} {size_old}: `make docs-images` after a "
        "deliberate change"
    )
    assert diff <= TOLERANCE, (
        f"{fresh} differs from docs/{name} by {diff:.1f} (at most {TOLERANCE}): "
        "`make docs-images` after a deliberate change"
    )
    return fresh
