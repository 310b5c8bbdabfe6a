"""The incident stream: Poisson arrivals at free cells, hotspot weighting, service times.

With ``incidents.sites`` the cells are drawn from the demand sites only, each with its own
cell's weight (``weights: hotspots``) or all alike (``weights: uniform``).

A whole episode's stream is drawn at once, at reset, from a generator of its own (see
:func:`uav_dispatch.sim.simulator.spawn_episode_generators`), so it depends on the seed only and
never on the dispatch decisions: policies compared on the same seeds meet the same incidents.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from uav_dispatch.sim.checks import resolve_cell
from uav_dispatch.sim.config import IncidentConfig
from uav_dispatch.world import Field


@dataclass(frozen=True, eq=False)
class IncidentStream:
    """The incidents of one episode, in arrival order (read-only arrays of length N).

    Attributes:
        times: Arrival times, non-decreasing, float64.
        cells: Free cell of each incident, int64.
        service: Service time of each incident, float64.
    """

    times: np.ndarray
    cells: np.ndarray
    service: np.ndarray

    def __post_init__(self) -> None:
        for array in (self.times, self.cells, self.service):
            array.setflags(write=False)

    def __len__(self) -> int:
        return int(self.times.size)


class IncidentSample(NamedTuple):
    """M sampled futures of H incidents (:meth:`IncidentSampler.sample`): ``(M, H)`` arrays of
    arrival times after the present, cells and service times."""

    times: np.ndarray
    cells: np.ndarray
    service: np.ndarray


def incident_weights(field: Field, config: IncidentConfig) -> np.ndarray:
    """Sampling weight of every free cell (float64, aligned with ``field.free_cells``).

    ``background_weight`` everywhere plus, for each hotspot, its ``weight`` on the free cells
    whose centre lies within ``radius`` of the hotspot's centre.

    Raises:
        ValueError: A hotspot outside the grid, or every free cell has weight 0.
    """
    free = field.free_cells
    weights = np.full(free.size, config.background_weight, dtype=np.float64)
    rows, cols = np.divmod(free, field.width)
    for i, spot in enumerate(config.hotspots):
        centre = resolve_cell(spot.cell, field.shape, f"incidents.hotspots[{i}].cell")
        row, col = divmod(centre, field.width)
        inside = np.hypot(rows - row, cols - col) <= spot.radius
        weights[inside] += spot.weight
    if not weights.sum() > 0:
        raise ValueError(f"incident weights are all zero on {field!r} (no free cell in a hotspot)")
    return weights


class IncidentSampler:
    """Draws incident streams on one field (the weights are prepared once).

    Args:
        field: The field; incidents land on its free cells (its demand sites, with
            ``config.sites``).
        config: The incident options.

    Attributes:
        sites: The demand-site cells (int64, read-only), or ``None`` for incidents anywhere.
        cells: The cells an incident can land on: the sites, or every free cell (int64).
        probabilities: The probability of each of ``cells`` (float64, sums to 1): the model
            a planner may know (coverage rules, sampled futures).
    """

    def __init__(self, field: Field, config: IncidentConfig) -> None:
        self.field = field
        self.config = config
        weights = incident_weights(field, config)
        self.sites: np.ndarray | None = None
        self.cells = field.free_cells
        self._uniform = not config.hotspots
        if config.sites is not None:
            self.sites = config.sites.cells_on(field)
            self.cells = self.sites
            if config.sites.weights == "uniform":
                weights = np.ones(self.sites.size)
                self._uniform = True
            else:
                index = np.full(field.n_cells, -1, dtype=np.int64)
                index[field.free_cells] = np.arange(field.n_free)
                weights = weights[index[self.sites]]
                if not weights.sum() > 0:
                    raise ValueError(
                        "incidents.sites: every site has weight 0 (no site in a hotspot and "
                        "background_weight 0)"
                    )
        cdf = np.cumsum(weights)
        self._cdf = cdf / cdf[-1]
        self.probabilities = np.asarray(weights, dtype=np.float64) / np.sum(weights)
        for array in (self.cells, self.probabilities):
            array.setflags(write=False)

    def draw(self, rng: np.random.Generator) -> IncidentStream:
        """One episode's stream of ``config.n_incidents`` incidents."""
        config = self.config
        n = config.n_incidents
        times = np.cumsum(rng.exponential(1.0 / config.rate, size=n))
        free = self.cells
        if self._uniform:
            picks = rng.integers(0, free.size, size=n)
        else:
            picks = np.searchsorted(self._cdf, rng.random(n), side="right")
            np.minimum(picks, free.size - 1, out=picks)  # cdf[-1] may round below 1
        cells = free[picks]
        return IncidentStream(times=times, cells=cells, service=self._service(rng, n))

    def sample(self, rng: np.random.Generator, shape: tuple[int, int]) -> IncidentSample:
        """``shape = (M, H)``: M independent futures of H incidents each, from the same model
        as :meth:`draw` (what a planner may know of the incidents to come, never the episode's
        own stream). Times are gaps after the present (cumulative: the arrival process is
        memoryless, so the future starts now whatever the last arrival).
        """
        m, h = shape
        gaps = np.cumsum(rng.exponential(1.0 / self.config.rate, size=(m, h)), axis=1)
        free = self.cells  # the demand sites, where the scenario has them
        if self._uniform:
            picks = rng.integers(0, free.size, size=(m, h))
        else:
            picks = np.searchsorted(self._cdf, rng.random((m, h)), side="right")
            np.minimum(picks, free.size - 1, out=picks)
        service = self._service(rng, m * h).reshape(m, h)
        return IncidentSample(times=gaps, cells=free[picks], service=service)

    def _service(self, rng: np.random.Generator, n: int) -> np.ndarray:
        mean = self.config.service_time
        kind = self.config.service_distribution
        if kind == "exponential" and mean > 0:
            return rng.exponential(mean, size=n)
        if kind == "uniform":
            return rng.uniform(0.0, 2.0 * mean, size=n)
        return np.full(n, mean)
