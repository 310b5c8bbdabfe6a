"""Rollout dispatch (Bertsekas' rollout of the greedy rule over sampled futures).

At each incident, for every UAV ``k`` that can reach it, :class:`RolloutPolicy` gives the
incident to ``k`` in a branch of the simulator and lets the greedy oracle rule dispatch ``H``
further incidents drawn from the scenario's own incident model (its rate, hotspots and
weights: :meth:`uav_dispatch.sim.incidents.IncidentSampler.sample`); ``M`` such futures are
drawn per decision from the policy's own generator, the same ``M`` for every candidate
(common random numbers, so the candidates are compared on equal futures). It sends the UAV
with the smallest

    ``etas[k] + mean over the M futures of the H incidents' summed response times``

(``etas[k]`` is the incident's own response time plus a constant), ties to the lowest index
within the oracle's tolerance. ``H = 0`` or ``M = 0`` is the oracle rule exactly.

What the policy knows is what an online dispatcher knows: the current decision (the env's
fleet state, through :meth:`~uav_dispatch.sim.simulator.DispatchSimulator.get_state`), the
episode's length and the incident model. The branches run on a simulator of their own, on a
snapshot whose incident stream is replaced by a sampled one (the current incident's service
time too, since the env does not reveal it): the episode's real future is never read.

Options: ``rollout:M=8,H=10`` (``samples``, ``horizon``). The defaults :data:`DEFAULT_SAMPLES`,
:data:`DEFAULT_HORIZON` were chosen by measurement on ``hotspots`` (``docs/baselines.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uav_dispatch.planner.rule import soonest
from uav_dispatch.policies.dispatch import DEFAULT_TIE_RTOL, DispatchPolicy, register_policy
from uav_dispatch.policies.rollout_kernel import RolloutTables, greedy_rollouts, rollout_tables
from uav_dispatch.policies.specs import parse_options
from uav_dispatch.sim.incidents import IncidentStream
from uav_dispatch.sim.simulator import DispatchSimulator, SimState

#: Sampled futures per decision (M) and incidents per future (H).
DEFAULT_SAMPLES = 64
DEFAULT_HORIZON = 10


class RolloutPolicy(DispatchPolicy):
    """Greedy rollout over ``samples`` sampled futures of ``horizon`` incidents (see module).

    Args:
        samples: M, futures per decision (>= 0).
        horizon: H, incidents per future (>= 0; cut at the episode's end).
        seed: Seed of the policy's generator when ``reset`` gets none.
        name: Name in tables.
        compiled: Play the branches in the compiled kernel
            (:mod:`~uav_dispatch.policies.rollout_kernel`) where the field has an all-pairs
            table; ``False``: on a simulator (the same costs, slower).
    """

    def __init__(
        self,
        samples: int = DEFAULT_SAMPLES,
        horizon: int = DEFAULT_HORIZON,
        seed: int | None = None,
        name: str = "rollout",
        compiled: bool = True,
    ) -> None:
        for key, value in (("samples", samples), ("horizon", horizon)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise TypeError(f"rollout {key} must be an integer, got {value!r}")
            if value < 0:
                raise ValueError(f"rollout {key} must be >= 0, got {value}")
        self.samples, self.horizon = int(samples), int(horizon)
        self.name = name
        self.rng = np.random.default_rng(seed)
        self.tie_rtol = DEFAULT_TIE_RTOL
        self.sim: DispatchSimulator | None = None
        self._branch: DispatchSimulator | None = None
        self.compiled = bool(compiled)
        self._tables: tuple[tuple, RolloutTables] | None = None

    def __repr__(self) -> str:
        return f"RolloutPolicy(samples={self.samples}, horizon={self.horizon})"

    def reset(self, env: Any, seed: int | None = None) -> None:
        base = env.unwrapped
        if seed is not None:
            # Its own stream, apart from the env's (seed + a constant would collide).
            self.rng = np.random.default_rng([seed, 0x5E11])
        sim: DispatchSimulator = base.sim
        if self._branch is None or self.sim is not sim:
            self._branch = DispatchSimulator(sim.field_config, sim.uav_config, sim.incident_config)
        self.sim = sim
        self.tie_rtol = float(getattr(base.oracle, "tie_rtol", DEFAULT_TIE_RTOL))
        self.n_incidents = sim.incident_config.n_incidents

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        if self.sim is None or self._branch is None:
            raise RuntimeError(f"{type(self).__name__}.reset(env) must be called before act")
        etas = np.asarray(info["etas"], dtype=np.float64)
        candidates = np.flatnonzero(np.isfinite(etas))
        state = self.sim.get_state()
        horizon = min(self.horizon, self.n_incidents - state.decided - 1)
        if candidates.size <= 1 or horizon <= 0 or self.samples == 0:
            chosen = soonest(etas, self.tie_rtol)
            return 0 if chosen is None else chosen
        costs = self.future_costs(state, candidates, horizon)
        scores = np.full(etas.size, np.inf)
        scores[candidates] = etas[candidates] + costs.mean(axis=0)
        chosen = soonest(scores, self.tie_rtol)
        return 0 if chosen is None else chosen

    def future_costs(self, state: SimState, candidates: np.ndarray, horizon: int) -> np.ndarray:
        """float64 ``(M, len(candidates))``: the summed response times of the ``horizon``
        sampled incidents after giving the current one to each candidate, per future."""
        future = state.sampler.sample(self.rng, (self.samples, horizon + 1))
        # Column 0 of the sample is only the current incident's unknown service time.
        times = state.time + (future.times[:, 1:] - future.times[:, :1])
        cells, service = future.cells[:, 1:], future.service
        tables = self._tables_for(state)
        if tables is None:
            return self._branch_costs(state, candidates, times, cells, service)
        fleet = state.timelines
        width = max(fleet.plan_cells.shape[1], tables.route_cells.shape[2])
        return greedy_rollouts(
            fleet.free_cell, fleet.free_time, _widened(fleet.plan_cells, width),
            _widened(fleet.plan_times, width), fleet.plan_len, fleet.pending, fleet.bases,
            fleet.speeds, fleet.returns, *tables, candidates.astype(np.int64), state.etas,
            state.incident, times, cells, service, self.tie_rtol,
        )  # fmt: skip

    def _tables_for(self, state: SimState) -> RolloutTables | None:
        """The compiled branches' tables of the state's field and bases (``None``: use the
        simulator branches, for fields without an all-pairs table or when not compiled)."""
        if not self.compiled or state.routes.oracle.engine != "floyd_warshall":
            return None
        key = (state.field, tuple(state.timelines.bases.tolist()))
        if self._tables is None or self._tables[0] != key:
            self._tables = (key, rollout_tables(state.routes, state.timelines.bases))
        return self._tables[1]

    def _branch_costs(self, state, candidates, times, cells, service) -> np.ndarray:
        """:meth:`future_costs` on the simulator branch (the compiled kernel's slow twin)."""
        branch = self._branch
        assert branch is not None
        n_futures, horizon = times.shape
        i = state.decided
        costs = np.empty((n_futures, candidates.size))
        length = i + 1 + horizon
        decided = slice(i + 1, length)
        for m in range(n_futures):
            stream_times = np.full(length, state.time)
            stream_cells = np.full(length, state.incident, dtype=np.int64)
            stream_service = np.zeros(length)
            stream_times[decided] = times[m]
            stream_cells[decided] = cells[m]
            stream_service[i:] = service[m]
            sampled = state._replace(
                stream=IncidentStream(
                    times=stream_times, cells=stream_cells, service=stream_service
                )
            )
            for c, k in enumerate(candidates.tolist()):
                branch.set_state(sampled)
                branch.decide(k)
                total = 0.0
                while not branch.done:
                    chosen = soonest(branch.etas, self.tie_rtol)
                    outcome = branch.decide(0 if chosen is None else chosen)
                    if outcome.served:
                        total += outcome.response_time
                costs[m, c] = total
        return costs


def _widened(array: np.ndarray, width: int) -> np.ndarray:
    if array.shape[1] >= width:
        return array
    out = np.zeros((array.shape[0], width), dtype=array.dtype)
    out[:, : array.shape[1]] = array
    return out


def make_rollout(argument: str) -> RolloutPolicy:
    """The ``"rollout:M=8,H=10"`` scheme."""
    spec = f"rollout:{argument}"
    options = parse_options(argument, {"M": (int, 0), "H": (int, 0)}, spec)
    return RolloutPolicy(
        samples=options.get("M", DEFAULT_SAMPLES),
        horizon=options.get("H", DEFAULT_HORIZON),
        name=spec,
    )


register_policy("rollout", RolloutPolicy)
register_policy("rollout", make_rollout, scheme=True)
