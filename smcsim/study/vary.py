"""What a robustness study varies, and the samples it draws.

A variation is ``name=SPEC`` over any numeric scenario parameter (``smcsim list --params
SCENARIO``), usually a ``true_*`` plant parameter the controller does not know:

- ``name=lo:hi``: uniform Monte Carlo (a whole-number parameter draws whole numbers
  from ``lo`` to ``hi`` inclusive);
- ``name=lo:hi:n``: a grid axis of ``n`` evenly spaced values;
- ``name=a,b,c``: a list axis (also for text parameters such as ``integrator``);
- ``name=*lo:hi`` (or ``*lo:hi:n``, ``*a,b``): relative to the nominal value, the
  controller model's value for a ``true_*`` parameter, else the scenario's.

The grid and list axes form a product of cells; each cell holds ``samples`` draws of
the uniform variations. Sample ``i`` (``i = cell * samples + j``) draws its uniform
values from its own generator ``(seed, i, 0)`` and its noise from ``(seed, i)``, so it
is the same sample whatever the chunking, worker count or backend.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from smcsim._validate import SIZES, check_size
from smcsim.scenarios import ScenarioConfig
from smcsim.scenarios.params import Param

__all__ = ["Design", "Variation", "design", "parse_variation", "plain"]


@dataclass(frozen=True)
class Variation:
    """One varied parameter: ``kind`` ``uniform`` (``low``, ``high``), ``grid`` or ``list``
    (``values``), already scaled where the spec was relative."""

    name: str
    kind: str
    low: float = math.nan
    high: float = math.nan
    values: tuple[Any, ...] = ()
    integer: bool = False
    text: str = ""

    @property
    def is_axis(self) -> bool:
        return self.kind != "uniform"


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{what}: {text!r} must be finite")
    return value


def _nominal(config: ScenarioConfig, name: str, param: Param) -> float:
    value = param.model_value(config.values)
    value = float(config[name]) if value is None else value
    if not math.isfinite(value) or value == 0:
        raise ValueError(
            f"--vary {name}=*...: the nominal value is {value:g}; give absolute values"
        )
    return value


def parse_variation(text: str, config: ScenarioConfig) -> Variation:
    """``name=SPEC`` as a :class:`Variation`, every value checked against the parameter's
    range (``ValueError`` naming it, or listing the valid names)."""
    schema = config.scenario.schema()
    name, sep, spec = text.partition("=")
    name, spec = name.strip(), spec.strip()
    what = f"--vary {text}"
    if not sep or not spec:
        raise ValueError(f"{what}: expected name=lo:hi, name=lo:hi:n or name=a,b,c")
    numeric = sorted(k for k, p in schema.items() if p.kind in (int, float))
    if name not in schema:
        raise ValueError(
            f"{what}: unknown parameter {name!r} for {config.name}; valid names: "
            f"{', '.join(sorted(schema))}"
        )
    param = schema[name]
    relative = spec.startswith("*")
    spec = spec.removeprefix("*")
    if param.kind not in (int, float):
        if relative or ":" in spec:
            raise ValueError(
                f"{what}: {name} takes a list of values ({', '.join(param.choices or ())})"
            )
        values = tuple(param.parse(name, v.strip()) for v in spec.split(","))
        return Variation(name, "list", values=values, text=text)
    scale = _nominal(config, name, param) if relative else 1.0
    integer = param.kind is int
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) not in (2, 3):
            raise ValueError(f"{what}: expected lo:hi or lo:hi:n")
        low, high = (_number(p, what) for p in parts[:2])
        if low > high:
            raise ValueError(f"{what}: lo must not exceed hi, got {parts[0]} > {parts[1]}")
        low, high = sorted((low * scale, high * scale))  # a negative nominal flips them
        if len(parts) == 3:
            count = _number(parts[2], what)
            if count != int(count) or not 1 <= count <= 10_000:
                raise ValueError(f"{what}: the number of grid points must be 1..10000")
            grid = np.linspace(low, high, int(count))
            if integer:
                grid = np.unique(np.round(grid))
            variation = Variation(
                name,
                "grid",
                values=tuple(_cast(v, integer) for v in grid),
                integer=integer,
                text=text,
            )
        else:
            if integer and (low != int(low) or high != int(high)):
                raise ValueError(f"{what}: {name} is a whole number; give whole bounds")
            variation = Variation(name, "uniform", low, high, integer=integer, text=text)
    else:
        values = tuple(_cast(_number(v, what) * scale, integer) for v in spec.split(","))
        if integer and any(v != round(v) for v in values):
            raise ValueError(f"{what}: {name} is a whole number")
        variation = Variation(name, "list", values=values, integer=integer, text=text)
    checked = variation.values if variation.is_axis else (variation.low, variation.high)
    try:
        param.check(name, np.asarray(checked, dtype=np.float64))
    except ValueError as err:
        raise ValueError(f"{what}: {err}; numeric names: {', '.join(numeric)}") from None
    config.scenario.family.check_values(config.values, {name: np.asarray(checked, dtype=float)})
    return variation


def _cast(value: float, integer: bool) -> Any:
    return round(value) if integer else float(value)


@dataclass(frozen=True)
class Design:
    """The samples of a study: per-sample values of every variation and each sample's
    cell (its place in the product of the grid and list axes)."""

    variations: tuple[Variation, ...]
    samples_per_cell: int
    seed: int
    values: dict[str, np.ndarray]  # name -> (N,) values (object arrays for text)
    cell: np.ndarray  # (N,) cell index
    axes: tuple[tuple[str, tuple[Any, ...]], ...]

    @property
    def size(self) -> int:
        return int(self.cell.size)

    def sample(self, i: int) -> dict[str, Any]:
        """The varied values of sample ``i``."""
        return {name: plain(arr[i]) for name, arr in self.values.items()}


def plain(value: Any) -> Any:
    """A numpy scalar as the Python value (anything else unchanged)."""
    return value.item() if hasattr(value, "item") else value


def design(variations: tuple[Variation, ...], samples: int | None, seed: int) -> Design:
    """Every sample of the study: the product of the axes times ``samples`` draws per cell
    (``samples`` defaults to 1 for a pure grid and must be given with uniform variations)."""
    names = [v.name for v in variations]
    if len(set(names)) != len(names):
        raise ValueError(f"--vary: a parameter is varied twice ({', '.join(names)})")
    axes = tuple((v.name, v.values) for v in variations if v.is_axis)
    uniform = [v for v in variations if not v.is_axis]
    if samples is None:
        if uniform:
            raise ValueError("--samples is needed with a uniform variation (name=lo:hi)")
        samples = 1
    check_size("samples", samples)
    cells = list(itertools.product(*(values for _, values in axes))) or [()]
    total = len(cells) * samples
    if total > SIZES["samples"][1]:
        raise ValueError(
            f"the study has {len(cells)} cells x {samples} samples = {total} samples; at most "
            f"{SIZES['samples'][1]:,}"
        )
    cell = np.repeat(np.arange(len(cells)), samples)
    values: dict[str, np.ndarray] = {}
    for k, (name, axis_values) in enumerate(axes):
        column = [c[k] for c in cells]
        kind = object if any(isinstance(v, str) for v in axis_values) else None
        values[name] = np.repeat(np.asarray(column, dtype=kind), samples)
    if uniform:
        draws = np.empty((total, len(uniform)))
        for i in range(total):
            rng = np.random.default_rng([seed, i, 0])
            for j, v in enumerate(uniform):
                draws[i, j] = (
                    rng.integers(int(v.low), int(v.high) + 1)
                    if v.integer
                    else rng.uniform(v.low, v.high)
                )
        for j, v in enumerate(uniform):
            values[v.name] = draws[:, j].astype(np.int64) if v.integer else draws[:, j]
    return Design(tuple(variations), samples, seed, values, cell, axes)
