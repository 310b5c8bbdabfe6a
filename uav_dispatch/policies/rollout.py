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
from uav_dispatch.policies.specs import parse_options
from uav_dispatch.sim.incidents import IncidentStream
from uav_dispatch.sim.simulator import DispatchSimulator, SimState

#: Sampled futures per decision (M) and incidents per future (H).
DEFAULT_SAMPLES = 8
DEFAULT_HORIZON = 10


class RolloutPolicy(DispatchPolicy):
    """Greedy rollout over ``samples`` sampled futures of ``horizon`` incidents (see module).

    Args:
        samples: M, futures per decision (>= 0).
        horizon: H, incidents per future (>= 0; cut at the episode's end).
        seed: Seed of the policy's generator when ``reset`` gets none.
        name: Name in tables.
    """

    def __init__(
        self,
        samples: int = DEFAULT_SAMPLES,
        horizon: int = DEFAULT_HORIZON,
        seed: int | None = None,
        name: str = "rollout",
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
        horizon = min(self.horizon, self.n_incidents - state.index - 1)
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
        branch = self._branch
        assert branch is not None
        i = state.index
        future = state.sampler.sample(self.rng, (self.samples, horizon + 1))
        costs = np.empty((self.samples, candidates.size))
        length = i + 1 + horizon
        times = np.full(length, state.time)
        cells = np.full(length, state.incident, dtype=np.int64)
        service = np.zeros(length)
        decided = slice(i + 1, length)
        for m in range(self.samples):
            # Column 0 of the sample is only the current incident's unknown service time.
            times[decided] = state.time + future.times[m, 1:] - future.times[m, 0]
            cells[decided] = future.cells[m, 1:]
            service[i:] = future.service[m]
            sampled = state._replace(
                stream=IncidentStream(
                    times=times.copy(), cells=cells.copy(), service=service.copy()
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
