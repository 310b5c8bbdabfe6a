"""A coverage-aware dispatch rule: the arrival time traded against the cover left behind.

The greedy oracle sends the UAV that arrives first, even when that strips the busiest region
of its only nearby UAV. Jagtenberg, Bhulai and van der Mei ("An efficient heuristic for
real-time ambulance redeployment" and "Is the closest-idle policy always optimal?", 2017)
show that a dispatcher which weighs the coverage its choice leaves behind beats closest-idle.
:class:`CoveragePolicy` scores each UAV ``k`` that can reach the incident by

    ``score[k] = etas[k] + weight * cover[k]``

where ``cover[k]`` is the expected response time to the *next* incident if ``k`` takes this
one: the next incident is expected at ``t' = time + 1 / rate`` at a free cell drawn from the
scenario's incident model (its background and hotspot weights:
:func:`uav_dispatch.sim.incidents.incident_weights`), and the fleet is the one after the
assignment (``k`` free at the incident, after its arrival plus the mean service time; the
others as they are), each UAV answering after ``max(ready - t', 0)`` plus its flight time.
It uses only what an online dispatcher knows: the incident model, never the episode's stream.
With demand sites (``incidents.sites``) the next incident is drawn from the sites and their
weights, as the episodes are, and a UAV's flight time to each site is a column of the site
trees (one look-up per site; a full tree search per cell on a city map otherwise).

``weight=0`` is the oracle rule exactly (same ETAs, same tie tolerance). The default
:data:`DEFAULT_WEIGHT` was chosen by a seed sweep on ``hotspots`` and ``paper_10x10``
(``docs/baselines.md``). One decision costs a few K x (demand cells) numpy operations on rows
of the oracle's all-pairs table or of the site trees (cached per cell): tens of microseconds on
the shipped fields, about a millisecond with 2,000 sites and 20 UAVs.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np

from uav_dispatch.planner.rule import soonest
from uav_dispatch.planner.site_trees import SiteTrees
from uav_dispatch.policies.dispatch import DEFAULT_TIE_RTOL, DispatchPolicy, register_policy
from uav_dispatch.policies.specs import parse_options
from uav_dispatch.sim.routes import Routes

#: Weight of the cover term (measured: see the module docstring).
DEFAULT_WEIGHT = 2.0
#: Distance rows kept per field (one per cell a UAV or an incident was at).
ROW_CACHE_SIZE = 4096


class CoveragePolicy(DispatchPolicy):
    """Send the UAV with the smallest ``eta + weight * expected next response`` (see module).

    Args:
        weight: Weight of the expected response time to the next incident (>= 0; 0: the
            oracle's rule).
        name: Name in tables (default ``"coverage"``, or the spec it was made from).
    """

    def __init__(self, weight: float = DEFAULT_WEIGHT, name: str = "coverage") -> None:
        if isinstance(weight, bool) or not isinstance(weight, (int, float, np.floating)):
            raise TypeError(f"coverage weight must be a number, got {weight!r}")
        if not (np.isfinite(weight) and weight >= 0):
            raise ValueError(f"coverage weight must be finite and >= 0, got {weight}")
        self.weight = float(weight)
        self.name = name
        self.tie_rtol = DEFAULT_TIE_RTOL
        self._field: Any = None
        self._rows: OrderedDict[int, np.ndarray] = OrderedDict()
        self._site_rows: tuple[SiteTrees, np.ndarray] | None = None

    def __repr__(self) -> str:
        return f"CoveragePolicy(weight={self.weight})"

    def reset(self, env: Any, seed: int | None = None) -> None:
        base = env.unwrapped
        self.oracle = base.oracle
        self.tie_rtol = float(getattr(self.oracle, "tie_rtol", DEFAULT_TIE_RTOL))
        incidents = base.config.incidents
        self.lead = 1.0 / incidents.rate
        self.service = incidents.service_time
        if base.field is not self._field:  # a regenerated field: new demand and new rows
            self._field = base.field
            # The cells incidents land on (the demand sites, or every free cell) and their
            # probabilities: the scenario's incident model.
            sampler = base.sim.get_state().sampler
            self.points, self.demand = sampler.cells, sampler.probabilities
            self._site_rows = _site_rows(base.sim.routes, sampler.sites)
            self._rows.clear()

    def _row(self, cell: int) -> np.ndarray:
        """float64 distances from ``cell`` to every demand cell (``self.points``)."""
        row = self._rows.get(cell)
        if row is None:
            if self._site_rows is not None:
                trees, rows = self._site_rows
                row = trees.dist[rows, trees.compact[cell]].astype(np.float64)
            else:  # the all-pairs row (symmetric), at the demand cells
                row = np.asarray(self.oracle.free_distances_to(cell), dtype=np.float64)
                if self.points.size != row.size:
                    row = row[self.oracle.free_index[self.points]]
            self._rows[cell] = row
            if len(self._rows) > ROW_CACHE_SIZE:
                self._rows.popitem(last=False)
        return row

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        etas = np.asarray(info["etas"], dtype=np.float64)
        if self.weight == 0.0 or np.isfinite(etas).sum() <= 1:
            chosen = soonest(etas, self.tie_rtol)  # one or no candidate: nothing to trade
            return 0 if chosen is None else chosen
        scores = etas + self.weight * self.covers(info)
        chosen = soonest(scores, self.tie_rtol)
        return 0 if chosen is None else chosen

    def covers(self, info: Mapping[str, Any]) -> np.ndarray:
        """float64 ``(K,)``: the expected response time to the next incident after giving
        this one to each UAV (``inf`` for a UAV that cannot reach it)."""
        etas = np.asarray(info["etas"], dtype=np.float64)
        speeds = np.asarray(info["speeds"], dtype=np.float64)
        ready = np.asarray(info["ready_times"], dtype=np.float64)
        cells = np.asarray(info["uav_cells"], dtype=np.int64).tolist()
        t_next = float(info["time"]) + self.lead
        flights = np.stack([self._row(c) for c in cells]) / speeds[:, None]
        answer = np.maximum(ready - t_next, 0.0)[:, None] + flights  # (K, free cells)
        # Cells no UAV can reach stay unreachable whatever is chosen (a UAV keeps to its
        # component), and cells without demand never see an incident: both are left out.
        reach = np.isfinite(answer.min(axis=0)) & (self.demand > 0)
        answer = answer[:, reach]
        demand = self.demand[reach] / self.demand[reach].sum()
        k = len(cells)
        # The fleet without UAV k: per cell the best answer, or the second best where k is it.
        order = np.argsort(answer, axis=0, kind="stable")[: min(2, k)]
        best = np.take_along_axis(answer, order[:1], axis=0)[0]
        second = (
            np.take_along_axis(answer, order[1:2], axis=0)[0]
            if k > 1
            else np.full_like(best, np.inf)
        )
        without = np.where(order[0][None, :] == np.arange(k)[:, None], second, best)
        moved = self._row(int(info["incident"]))[reach]
        after = np.maximum(etas + self.service - t_next, 0.0)[:, None] + moved / speeds[:, None]
        covers = np.minimum(without, after) @ demand
        covers[~np.isfinite(etas)] = np.inf
        return covers


def _site_rows(routes: Routes, sites: np.ndarray | None) -> tuple[SiteTrees, np.ndarray] | None:
    """The site trees that hold every demand site and the sites' rows in them (``None``
    without sites, or when the sites' trees are split over several sets)."""
    if sites is None or sites.size == 0:
        return None
    trees = routes.tree(int(sites[0]))
    if trees is None or (trees.row_of[sites] < 0).any():
        return None
    return trees, trees.row_of[sites]


def make_coverage(argument: str) -> CoveragePolicy:
    """The ``"coverage:weight=W"`` scheme."""
    options = parse_options(argument, {"weight": (float, 0.0)}, f"coverage:{argument}")
    return CoveragePolicy(**options, name=f"coverage:{argument}")


register_policy("coverage", CoveragePolicy)
register_policy("coverage", make_coverage, scheme=True)
