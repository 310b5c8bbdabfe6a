"""The fleet environment's frozen configuration and its YAML scenario files.

:class:`FleetEnvConfig` follows :class:`~uav_dispatch.envs.config.DispatchConfig`: every key is
also a keyword of ``fleet_v0.parallel_env``, the sub-configs ``field`` and ``incidents`` are
nested dicts (a nested dict *replaces* the default sub-config), unknown keys are an error::

    fleet_v0.parallel_env(
        n_uavs=4,
        field={"kind": "city", "params": {"height": 24, "width": 24}, "seed": 1},
        incidents={"rate": 0.3, "n_incidents": 30},
        action_type="discrete",
        min_separation=0.5,
    )

A scenario file (shipped in ``uav_dispatch/scenarios/fleet``) is read by
:func:`uav_dispatch.envs.scenarios.load_scenario`::

    env_id: uav_dispatch/Fleet-v0      # optional, this is the default
    description: one line              # optional
    kwargs:                            # FleetEnvConfig keys
      n_uavs: 10
      field: {kind: uniform, params: {height: 60, width: 60, n_obstacles: 100}, seed: 0}
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np

from uav_dispatch.sim import checks
from uav_dispatch.sim.config import TIME_RESOLUTION, FlightConfig, IncidentConfig
from uav_dispatch.world.memory import check_memory

ActionType = Literal["continuous", "discrete"]
#: The env id of the fleet environment (a PettingZoo env: not registered with Gymnasium).
FLEET_ENV_ID = "uav_dispatch/Fleet-v0"
#: Bytes per observed feature and agent: the float32 observation, the per-agent space's low
#: and high bounds and the copies handed to the learner.
OBS_BYTES_PER_FEATURE = 4 * 4


def _default_incidents() -> IncidentConfig:
    return IncidentConfig(rate=0.2, n_incidents=20, service_time=1.0)


@dataclasses.dataclass(frozen=True)
class FleetEnvConfig(FlightConfig):
    """Everything that defines the fleet environment (see :class:`FleetEnv`).

    The scenario keys (``field``, ``incidents``, ``n_uavs``, ``speeds``, ``bases``,
    ``after_service``) are :class:`~uav_dispatch.sim.config.ScenarioConfig`'s (here
    ``incidents`` defaults to 20 incidents at rate 0.2, service time 1); ``dt``,
    ``arrival_radius`` and ``min_separation`` are the flight simulator's
    (:class:`~uav_dispatch.sim.config.FlightConfig`; with discrete headings keep
    ``arrival_radius`` at least about half a step). The env adds:

    Args:
        max_cycles: Steps after which the episode is truncated.
        action_type: ``"continuous"`` (``Box(-1, 1, (2,))`` velocity) or ``"discrete"``
            (``Discrete(17)``: 16 headings at full speed, then hover).
        patch_size: Side of the egocentric obstacle patch (odd, cells).
        n_neighbors: Number of nearest other UAVs observed (zero-padded beyond K - 1).
        waypoint_obs: Observe the oracle's next waypoint.
        gamma: Discount of the potential-based shaping (use the learner's discount).
        progress_scale: Scale of the potential (reward per cell of planner distance).
        arrival_bonus: Reward for reaching an assigned incident.
        blocked_penalty: Penalty for a blocked move (obstacle or border).
        conflict_penalty: Penalty per step for being closer than ``min_separation`` to another
            UAV.
    """

    incidents: IncidentConfig = dataclasses.field(default_factory=_default_incidents)
    max_cycles: int = 500
    action_type: ActionType = "continuous"
    patch_size: int = 5
    n_neighbors: int = 2
    waypoint_obs: bool = True
    gamma: float = 0.99
    progress_scale: float = 1.0
    arrival_bonus: float = 10.0
    blocked_penalty: float = 1.0
    conflict_penalty: float = 1.0

    OWNER: ClassVar[str] = "FleetEnvConfig"

    def __post_init__(self) -> None:
        super().__post_init__()
        cycles = checks.check_int(self.max_cycles, "max_cycles", minimum=1)
        end = float(cycles) * self.dt
        if not np.spacing(end) <= TIME_RESOLUTION * self.dt:
            raise ValueError(
                f"max_cycles={cycles} with dt={self.dt:g}: the clock would reach t={end:.3g}, "
                f"where float64 times are {np.spacing(end):.3g} apart, too coarse for a step "
                "of dt to register; use fewer cycles"
            )
        checks.check_literal(self.action_type, ActionType, "action_type")
        size = checks.check_int(self.patch_size, "patch_size", minimum=1)
        if size % 2 == 0:
            raise ValueError(f"patch_size must be odd (the UAV's cell in the middle), got {size}")
        neighbors = checks.check_int(self.n_neighbors, "n_neighbors", minimum=0)
        self._check_observation(size, neighbors)
        checks.check_bool(self.waypoint_obs, "waypoint_obs")
        gamma = checks.check_real(self.gamma, "gamma", 0.0, strict=True)
        if gamma > 1:
            raise ValueError(f"gamma must be in (0, 1], got {gamma}")
        for name in ("progress_scale", "arrival_bonus", "blocked_penalty", "conflict_penalty"):
            checks.check_real(getattr(self, name), name, 0.0)

    def _check_observation(self, patch_size: int, n_neighbors: int) -> None:
        """``ValueError`` for a patch wider than any view of the field can use, or an
        observation too large for the machine's memory."""
        height, width = self.field.sample().shape
        widest = 2 * max(height, width) - 1
        if patch_size > widest:
            raise ValueError(
                f"patch_size={patch_size} is wider than 2 * max(height, width) - 1 = {widest} "
                f"on the {height}x{width} field: from any cell, the patch's cells beyond that "
                "are always outside the field"
            )
        features = 14 + patch_size**2 + 3 * n_neighbors
        check_memory(
            self.n_uavs * features * OBS_BYTES_PER_FEATURE,
            f"the observation of n_uavs={self.n_uavs} with patch_size={patch_size} and "
            f"n_neighbors={n_neighbors} ({features} features each)",
            hint="lower patch_size or n_neighbors",
        )


def check_fleet_kwargs(kwargs: Mapping[str, Any], where: str) -> None:
    """Check the fleet env's keyword arguments by building a :class:`FleetEnvConfig`; errors
    name ``where`` (a file) and the key."""
    try:
        FleetEnvConfig.from_dict(dict(kwargs))
    except (TypeError, ValueError) as error:
        raise type(error)(f"{where}: {error}") from None
