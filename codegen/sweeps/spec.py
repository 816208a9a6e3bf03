"""The sweep document (docs/sweeps.md): a program, a base scenario, language, mapping and
axes of variation over numeric scenario fields and global attribute overrides, as a grid
(`values` or `linspace` per axis) or random samples (`samples`: a distribution per axis,
a seed, N). `expand` turns it into the list of runs, each a validated scenario.

Every size is bounded (the constants below, docs/sweeps.md "Bounds"); a document over a
bound or naming a field that does not exist is refused with `SweepError`, whose `field`
is the dotted path into the sweep document (`axes.1.path`).
"""

from __future__ import annotations

import copy
import itertools
import math
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_AXES = 8
MAX_VALUES_PER_AXIS = 1000
MAX_RUNS = 100_000  # one sweep; the server's bound is lower (server/settings.py)
MAX_PROGRAMS = 64  # distinct attribute overrides: each one is generated and compiled once
MAX_PATH = 128


class SweepError(ValueError):
    """A sweep document that cannot be run. `field` names the place in the document."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


MAX_MAGNITUDE = 1e12  # every number of a sweep document lies within ±this
Finite = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]


class Linspace(_Model):
    """`num` values evenly from `start` to `stop`, both included (numpy.linspace)."""

    start: Finite
    stop: Finite
    num: int = Field(ge=1, le=MAX_VALUES_PER_AXIS)


class Uniform(_Model):
    kind: Literal["uniform"] = "uniform"
    low: Finite
    high: Finite


class Normal(_Model):
    kind: Literal["normal"] = "normal"
    mean: Finite
    std: Annotated[float, Field(allow_inf_nan=False, ge=0, le=MAX_MAGNITUDE)]


class Integers(_Model):
    """Whole numbers from `low` to `high`, both included."""

    kind: Literal["integers"] = "integers"
    low: int = Field(ge=-(2**53), le=2**53)
    high: int = Field(ge=-(2**53), le=2**53)


class Choice(_Model):
    kind: Literal["choice"] = "choice"
    values: list[Finite] = Field(min_length=1, max_length=MAX_VALUES_PER_AXIS)


Distribution = Annotated[Uniform | Normal | Integers | Choice, Field(discriminator="kind")]


class Axis(_Model):
    """One axis of variation. `path` is a dotted path into the base scenario as written
    out in full (`object.x`, `machine.noise`, `machine.axes.x.mass`, `faults.0.at`,
    `seed`, `duration`) or `attributes.NAME`, a global attribute override. With
    `offset` the values are added to the base scenario's value (an attribute's base is
    its value in the base scenario's `attributes`, so an offset needs one there).
    A grid axis has `values` or `linspace`; an axis of a random sweep has `distribution`."""

    path: str = Field(min_length=1, max_length=MAX_PATH, pattern=r"^[A-Za-z0-9_.]+$")
    offset: bool = False
    values: list[Finite] | None = Field(None, min_length=1, max_length=MAX_VALUES_PER_AXIS)
    linspace: Linspace | None = None
    distribution: Distribution | None = None
    label: str | None = Field(None, max_length=64, description="for tables and the map")

    def grid(self) -> list[float]:
        if self.values is not None:
            return list(self.values)
        if self.linspace is not None:
            s = self.linspace
            if s.num == 1:
                return [s.start]
            step = (s.stop - s.start) / (s.num - 1)
            # rounded to 12 significant digits: -0.03 + 1 * 0.01 is -0.02, not -0.019999…
            return [float(f"{s.start + i * step:.12g}") for i in range(s.num - 1)] + [s.stop]
        raise SweepError("axes", "a grid axis needs values or linspace")


class Samples(_Model):
    """A random sweep: `n` runs, each axis drawn from its distribution (numpy's PCG64
    generator seeded with `seed`, the axes drawn in their order)."""

    n: int = Field(ge=1, le=MAX_RUNS)
    seed: int = Field(0, ge=0, le=2**63 - 1)


class ProgramRef(_Model):
    """The program: a document file (CLI: relative to the sweep file) or, on the server,
    a stored program's id with its revision (the newest when left out)."""

    file: str | None = Field(None, max_length=1024)
    id: str | None = Field(None, max_length=128)
    revision: int | None = Field(None, ge=1, le=2**53)


class MapSpec(_Model):
    """The success map's two axes (by path); default: the sweep's first two axes."""

    x: str | None = Field(None, max_length=MAX_PATH)
    y: str | None = Field(None, max_length=MAX_PATH)


class Sweep(_Model):
    """A robustness sweep (docs/sweeps.md)."""

    name: str = Field("sweep", min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    program: ProgramRef
    scenario: Annotated[str, Field(max_length=1024)] | dict[str, Any] = Field(
        description="the base scenario: the name of a scenario of examples/scenarios, a "
        "scenario file (CLI, relative to the sweep file) or the scenario itself"
    )
    language: Literal["c", "python"] = "c"
    mapping: str = Field("single", max_length=64, pattern=r"^(sequential|single|multi(:\d{1,3})?)$")
    axes: list[Axis] = Field(min_length=1, max_length=MAX_AXES)
    samples: Samples | None = None
    map: MapSpec = Field(default_factory=MapSpec)
    metrics: bool = Field(
        True,
        description="the metrics from the plant's channels of every tick (grip, slip, "
        "drive forces, settle, overshoot); false: the outcome alone, several times faster",
    )

    def size(self) -> int:
        """The number of runs (the document's rules checked first: `check`)."""
        check(self)
        if self.samples is not None:
            return self.samples.n
        return math.prod(len(a.grid()) for a in self.axes)


def check(sweep: Sweep) -> None:
    """The rules of a sweep document that its JSON Schema does not say (so that a
    schema-valid document is refused naming its field, never as malformed): one kind of
    values per axis, distributions exactly in random sweeps, ranges in order, distinct
    paths, one way to name the program."""
    p = sweep.program
    if (p.file is None) == (p.id is None):
        raise SweepError("program", "a program is given by exactly one of file, id")
    seen: set[str] = set()
    for i, a in enumerate(sweep.axes):
        given = [k for k in ("values", "linspace", "distribution") if getattr(a, k) is not None]
        if len(given) != 1:
            raise SweepError(
                f"axes.{i}", "an axis has exactly one of values, linspace, distribution"
            )
        if a.path in seen:
            raise SweepError(f"axes.{i}.path", f"the path {a.path!r} is on two axes")
        seen.add(a.path)
        if sweep.samples is None and a.distribution is not None:
            raise SweepError(
                f"axes.{i}.distribution", "a distribution needs samples (a random sweep)"
            )
        if sweep.samples is not None and a.distribution is None:
            raise SweepError(f"axes.{i}", "a random sweep draws every axis from a distribution")
        d = a.distribution
        if isinstance(d, Uniform | Integers) and not d.low <= d.high:
            raise SweepError(
                f"axes.{i}.distribution", f"low ({d.low}) must not exceed high ({d.high})"
            )


@dataclass(frozen=True)
class Point:
    """One run of a sweep: its index, the axes' values (in axis order), the scenario (as
    validated JSON) and its attribute overrides (which pick the generated program)."""

    index: int
    values: tuple[float, ...]
    scenario: dict[str, Any]
    attributes: tuple[tuple[str, str], ...]


def _draw(axes: list[Axis], samples: Samples) -> list[tuple[float, ...]]:
    import numpy as np

    rng = np.random.Generator(np.random.PCG64(samples.seed))
    cols: list[list[float]] = []
    for a in axes:
        d = a.distribution
        n = samples.n
        if isinstance(d, Uniform):
            col = rng.uniform(d.low, d.high, n)
        elif isinstance(d, Normal):
            col = rng.normal(d.mean, d.std, n)
        elif isinstance(d, Integers):
            col = rng.integers(d.low, d.high, n, endpoint=True).astype(float)
        else:
            assert isinstance(d, Choice)
            col = np.asarray(d.values, dtype=float)[rng.integers(0, len(d.values), n)]
        cols.append([float(v) for v in col])
    return list(zip(*cols, strict=True))


def _locate(data: Any, path: str, field: str) -> tuple[Any, str | int]:
    """The container and key that `path` names in a scenario written out in full."""
    parts = path.split(".")
    node = data
    for j, p in enumerate(parts):
        last = j == len(parts) - 1
        if isinstance(node, list):
            key: str | int
            if p.isdigit() and int(p) < len(node):
                key = int(p)
            else:
                names = [x.get("name") if isinstance(x, dict) else None for x in node]
                if p not in names:
                    raise SweepError(field, f"{'.'.join(parts[: j + 1])!r} names no element")
                key = names.index(p)
        elif isinstance(node, dict):
            if p not in node:
                raise SweepError(field, f"the scenario has no field {'.'.join(parts[: j + 1])!r}")
            key = p
        else:
            raise SweepError(field, f"{'.'.join(parts[:j])!r} is a number, not a group")
        if last:
            return node, key
        node = node[key]
    raise SweepError(field, "empty path")  # pragma: no cover - the pattern forbids it


def check_axes(sweep: Sweep, base: dict[str, Any]) -> None:
    """Every axis names a numeric field of the base scenario (or an attribute)."""
    for i, a in enumerate(sweep.axes):
        field = f"axes.{i}.path"
        if a.path.startswith("attributes."):
            name = a.path.removeprefix("attributes.")
            if not name:
                raise SweepError(field, "attributes. needs an attribute's name")
            if a.offset and name not in base.get("attributes", {}):
                raise SweepError(field, f"an offset needs the attribute {name!r} in the base")
            continue
        node, key = _locate(base, a.path, field)
        v = node[key]  # type: ignore[index]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise SweepError(field, f"{a.path!r} is not a number (it is {v!r})")


def _apply(data: dict[str, Any], a: Axis, value: float) -> None:
    if a.path.startswith("attributes."):
        name = a.path.removeprefix("attributes.")
        attrs = data.setdefault("attributes", {})
        if a.offset:
            value = float(attrs[name]) + value
        attrs[name] = repr(float(value))
        return
    node, key = _locate(data, a.path, a.path)
    old = node[key]  # type: ignore[index]
    new = old + value if a.offset else value
    if isinstance(old, int) and not isinstance(old, bool):
        if float(new) != int(new):
            raise SweepError(a.path, f"{a.path!r} takes whole numbers, got {new!r}")
        new = int(new)
    node[key] = new  # type: ignore[index]


def expand(sweep: Sweep, base: dict[str, Any]) -> list[Point]:
    """The runs of a sweep over a base scenario (validated, written out in full by
    `machine.dumps_scenario`'s form): every point's scenario is validated, an invalid one
    refused naming the axis values that make it so."""
    from machine import ScenarioError, scenario_from_json

    n = sweep.size()  # checks the document's rules first
    if n > MAX_RUNS:
        raise SweepError("axes", f"the sweep has {n} runs, more than the bound {MAX_RUNS}")
    check_axes(sweep, base)
    if sweep.samples is not None:
        combos = _draw(sweep.axes, sweep.samples)
    else:
        combos = list(itertools.product(*(a.grid() for a in sweep.axes)))
    points: list[Point] = []
    programs: set[tuple[tuple[str, str], ...]] = set()
    for i, values in enumerate(combos):
        data = copy.deepcopy(base)
        data["name"] = f"{sweep.name}-{i}"[:64]
        data["expect"] = None
        for a, v in zip(sweep.axes, values, strict=True):
            _apply(data, a, v)
        try:
            sc = scenario_from_json(data)
        except ScenarioError as exc:
            where = ", ".join(f"{a.path}={v:g}" for a, v in zip(sweep.axes, values, strict=True))
            raise SweepError("axes", f"run {i} ({where}): {exc.message}") from None
        attrs = tuple(sorted(sc.attributes.items()))
        programs.add(attrs)
        if len(programs) > MAX_PROGRAMS:
            raise SweepError(
                "axes",
                f"more than {MAX_PROGRAMS} distinct attribute overrides (each one is a "
                "program generated and compiled)",
            )
        points.append(Point(i, tuple(float(v) for v in values), sc.model_dump(mode="json"), attrs))
    return points


def axis_label(a: Axis) -> str:
    return a.label or a.path
