"""The paper's timing scenarios 2-4 (section III), point by point, and their fields.

- Scenario 2: square fields 10x10 .. 100x100 in steps of 10, then 128x128 and 256x256 (the
  city scale: only the exact search fits there; the table engines are extrapolated from their
  own fits and marked so), 100 obstacles, 1 source. The
  paper lists 80x80 as "6100" grids: a typo for 6,400 (80 x 80), which is what is run. A 10x10
  field has only 100 cells, so it cannot hold 100 obstacles and a free cell: there the paper's
  own 10x10 setting (scenario 1: 20 obstacles) is used.
- Scenario 3: a 60x60 field, obstacles 1, 100, 200, ..., 1000, 1 source.
- Scenario 4: a 60x60 field, 100 obstacles, sources 1, 5, 10, 20, 50, 100, 200, 400, 500, 600,
  1000. Within one repeat every point uses the same field and target, and the sources of a
  point are the first K of one fixed draw, so only K changes along the x axis.

Fields are ``Field.random(size, size, obstacles, seed)`` (the paper's uniform random field);
repeat ``r`` uses seed ``seed + r``. Sources and target are distinct free cells drawn from a
second stream of the same seed, ``numpy.random.default_rng([seed, 1])``.

``--quick`` (CI) keeps the shape of each scenario on smaller grids: scenario 2 up to 30x30, and
scenarios 3 and 4 on a 30x30 field with a few x values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uav_dispatch import Field

__all__ = [
    "PAPER_FIT_SCENARIO2",
    "SCENARIOS",
    "Case",
    "Point",
    "Scenario",
    "make_case",
    "paper_obstacles",
    "scenario",
]

SCENARIOS = ("scenario2", "scenario3", "scenario4")
#: The paper's Figure 6 regression (section IV), highest power first: time in seconds vs cells.
#: Its conclusion prints a different form (3e-3 x^2, -0.0074 x, R^2 = 0.9995); section IV's is
#: the one consistent with its ~30 s at 3,600 cells, so it is the one compared with.
PAPER_FIT_SCENARIO2 = (6e-10, 3e-6, 0.0, -0.0074)
PAPER_R2 = {"scenario2": 0.995, "scenario3": 0.0532, "scenario4": 7e-5}
#: Obstacles on the 10x10 field of scenario 2 (100 would fill it; scenario 1 uses 20).
OBSTACLES_10X10 = 20


@dataclass(frozen=True)
class Point:
    """One x value of a scenario: the field to build and how many sources to dispatch from."""

    x: int
    size: int
    n_obstacles: int
    n_sources: int

    @property
    def n_cells(self) -> int:
        """Cells of the square field."""
        return self.size * self.size


@dataclass(frozen=True)
class Scenario:
    """A timing scenario: its points, its x axis and how to fit time against x.

    Attributes:
        name: ``scenario2`` .. ``scenario4``.
        title: What varies, for plots and the summary.
        x_label: The x axis label.
        points: The x values in increasing order.
        degree: Degree of the polynomial fitted to time vs x (3 for cells, 1 otherwise).
        ascending: Measure points in increasing x (costs grow along x, so a time budget runs
            out at the large end); otherwise spread (ends first) so a budget covers the range.
        paper_r2: The paper's R^2 for this figure.
        quick: Whether this is the small ``--quick`` variant.
    """

    name: str
    title: str
    x_label: str
    points: tuple[Point, ...]
    degree: int
    ascending: bool
    paper_r2: float
    quick: bool = False

    def order(self) -> list[int]:
        """Indices of :attr:`points` in the order they are measured within one repeat."""
        n = len(self.points)
        if self.ascending:
            return list(range(n))
        return _spread(n)


def _spread(n: int) -> list[int]:
    """0, n-1, then midpoints of the widest remaining gaps: 0, 10, 5, 2, 7, ... for n = 11."""
    if n <= 2:
        return list(range(n))
    order = [0, n - 1]
    gaps = [(0, n - 1)]
    while len(order) < n:
        gaps.sort(key=lambda gap: (-(gap[1] - gap[0]), gap[0]))
        lo, hi = gaps.pop(0)
        if hi - lo < 2:
            continue
        mid = (lo + hi) // 2
        order.append(mid)
        gaps += [(lo, mid), (mid, hi)]
    return order


def paper_obstacles(size: int) -> int:
    """Obstacles on a ``size`` x ``size`` field of scenario 2 (100; 20 on 10x10)."""
    return OBSTACLES_10X10 if size * size <= 100 else 100


def scenario(name: str, quick: bool = False) -> Scenario:
    """The scenario called ``name`` (``scenario2``, ``scenario3`` or ``scenario4``).

    Raises:
        ValueError: Unknown name.
    """
    if name == "scenario2":
        # 128x128 and 256x256: the city scale, where only the exact search is measured.
        sizes = (10, 20, 30) if quick else (*range(10, 101, 10), 128, 256)
        points = tuple(Point(s * s, s, paper_obstacles(s), 1) for s in sizes)
        title, x_label, degree = "time vs size of field", "cells in the field (H x W)", 3
    elif name == "scenario3":
        size = 30 if quick else 60
        counts = (1, 100, 200, 300) if quick else (1, *range(100, 1001, 100))
        points = tuple(Point(c, size, c, 1) for c in counts)
        title, x_label, degree = f"time vs obstacles ({size}x{size})", "obstacles", 1
    elif name == "scenario4":
        size = 30 if quick else 60
        ks = (1, 10, 100, 500) if quick else (1, 5, 10, 20, 50, 100, 200, 400, 500, 600, 1000)
        points = tuple(Point(k, size, 100, k) for k in ks)
        title, x_label, degree = f"time vs UAVs ({size}x{size})", "sources (UAVs)", 1
    else:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return Scenario(
        name=name,
        title=title,
        x_label=x_label,
        points=points,
        degree=degree,
        ascending=name == "scenario2",
        paper_r2=PAPER_R2[name],
        quick=quick,
    )


@dataclass(frozen=True)
class Case:
    """One field of one repeat with its dispatch question.

    Attributes:
        point: The scenario point.
        repeat: Repeat index.
        seed: Field seed (``base seed + repeat``).
        field: The random field.
        sources: Cell of each UAV (K distinct free cells).
        target: The incident's cell (free, distinct from the sources).
    """

    point: Point
    repeat: int
    seed: int
    field: Field
    sources: np.ndarray
    target: int


def make_case(point: Point, repeat: int, base_seed: int, max_sources: int) -> Case:
    """Build the field and dispatch question of ``point`` in repeat ``repeat``.

    Args:
        point: The scenario point.
        repeat: Repeat index (the field seed is ``base_seed + repeat``).
        base_seed: Seed of repeat 0.
        max_sources: The largest K of the scenario: the draw of sources is the same for every
            point, and a point takes its first ``point.n_sources``.
    """
    seed = base_seed + repeat
    field = Field.random(point.size, point.size, point.n_obstacles, seed=seed)
    rng = np.random.default_rng([seed, 1])
    draw = min(max_sources, field.n_free - 1)
    if point.n_sources > draw:
        raise ValueError(
            f"{point.n_sources} sources and a target need more than the {field.n_free} free "
            f"cells of a {point.size}x{point.size} field with {point.n_obstacles} obstacles"
        )
    cells = rng.choice(field.free_cells, size=draw + 1, replace=False).astype(np.int64)
    return Case(point, repeat, seed, field, cells[: point.n_sources], int(cells[-1]))
