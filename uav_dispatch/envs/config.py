"""The dispatch environment's configuration and the YAML scenario files.

:class:`DispatchConfig` is a frozen dataclass: every key is also a ``gymnasium.make`` keyword,
the sub-configs ``field`` and ``incidents`` are given as nested dicts (a nested dict *replaces*
the default sub-config, it is not merged with it). Fleet options are top-level keys::

    gymnasium.make(
        "uav_dispatch/Dispatch-v0",
        n_uavs=5,
        speeds=[1.0, 1.0, 1.5, 1.5, 2.0],
        field={"kind": "city", "params": {"height": 32, "width": 32}, "seed": 3},
        incidents={"rate": 0.4, "n_incidents": 100, "hotspots": [[[8, 8], 3.0, 20.0]]},
    )

Scenario files (shipped in ``uav_dispatch/scenarios``) hold the same keys under ``kwargs``;
see :mod:`uav_dispatch.envs.scenarios`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

from uav_dispatch.envs.registry import ENV_IDS, registered_kwargs
from uav_dispatch.sim import checks
from uav_dispatch.sim.config import ScenarioConfig, expected_end
from uav_dispatch.world.memory import check_memory

#: Largest reward magnitude a config may produce: sums over an episode stay finite in the
#: float32 buffers of the learners (float32 ends at 3.4e38).
MAX_REWARD = 1e20
#: Slack over the expected episode end for the longest response time: the end of a Poisson
#: stream exceeds 100 times its mean with probability below e^-100.
RESPONSE_SLACK = 100.0
#: Bytes per image pixel (H * s x W * s): three uint8 channels in the observation, the
#: space's low and high bounds and a copy, plus the obstacle mask and its temporary.
IMAGE_BYTES_PER_PIXEL = 3 * 4 + 2


@dataclasses.dataclass(frozen=True)
class DispatchConfig(ScenarioConfig):
    """Everything that defines a ``Dispatch`` environment (see the env's docstring).

    The scenario keys (``field``, ``incidents``, ``n_uavs``, ``speeds``, ``bases``,
    ``after_service``) are :class:`~uav_dispatch.sim.config.ScenarioConfig`'s; the env adds:

    Args:
        reward_scale: Reward of a served incident is ``-reward_scale * response_time``.
        drop_penalty: Reward of a dropped incident is ``-drop_penalty``.
        oracle_features: Add each UAV's ETA to the observation.
        obstacle_image: Observe a ``Dict`` with an obstacle image beside the vector.
        image_scale: Pixels per cell side of the image (CnnPolicy wants >= 36 pixels a side).
        time_scale: Duration at which the observation's squashed time features reach 0.5;
            ``None``: the time to fly across the field, ``max(height, width) / mean(speeds)``.
    """

    reward_scale: float = 1.0
    drop_penalty: float = 100.0
    oracle_features: bool = True
    obstacle_image: bool = False
    image_scale: int = 1
    time_scale: float | None = None

    OWNER: ClassVar[str] = "DispatchConfig"

    def __post_init__(self) -> None:
        super().__post_init__()
        checks.check_real(self.reward_scale, "reward_scale", 0.0)
        checks.check_real(self.drop_penalty, "drop_penalty", 0.0)
        checks.check_bool(self.oracle_features, "oracle_features")
        checks.check_bool(self.obstacle_image, "obstacle_image")
        scale = checks.check_int(self.image_scale, "image_scale", minimum=1)
        if self.time_scale is not None:
            checks.check_real(self.time_scale, "time_scale", 0.0, strict=True)
        self._check_rewards()
        if self.obstacle_image:
            height, width = self.field.sample().shape
            check_memory(
                height * scale * width * scale * IMAGE_BYTES_PER_PIXEL,
                f"image_scale={scale} on the {height}x{width} field (an obstacle image of "
                f"{height * scale}x{width * scale} pixels)",
                hint="lower image_scale",
            )

    def _check_rewards(self) -> None:
        """``ValueError`` unless every reward stays below :data:`MAX_REWARD` in magnitude:
        ``reward_scale`` times a bound on the response time, and ``drop_penalty``."""
        if self.drop_penalty > MAX_REWARD:
            raise ValueError(
                f"drop_penalty={self.drop_penalty:g} is above {MAX_REWARD:g}: "
                "returns would overflow float32"
            )
        field = self.field.sample()
        slowest = float(self.uavs.speed_array().min())
        # The clock at the end plus the longest path (through every cell once) at the slowest.
        longest = RESPONSE_SLACK * expected_end(self.incidents) + 1.5 * field.n_cells / slowest
        if self.reward_scale * longest > MAX_REWARD:
            raise ValueError(
                f"reward_scale={self.reward_scale:g}: response times reach about "
                f"{longest:.3g} here, so rewards of -reward_scale * response_time would exceed "
                f"{MAX_REWARD:g} in magnitude (returns overflow float32); use at most "
                f"{MAX_REWARD / longest:.3g}"
            )

    @property
    def resolved_time_scale(self) -> float:
        """The observation's time unit (``time_scale`` or its default)."""
        if self.time_scale is not None:
            return float(self.time_scale)
        height, width = self.field.sample().shape
        return max(height, width) / float(self.uavs.speed_array().mean())


def check_dispatch_kwargs(env_id: str, kwargs: Mapping[str, Any], where: str) -> None:
    """Check a dispatch env's keyword arguments (over the id's registered ones) by building a
    :class:`DispatchConfig`; errors name ``where`` (a file) and the key."""
    if env_id not in ENV_IDS:
        raise ValueError(f"{where}: env_id {env_id!r} is not one of {list(ENV_IDS)}")
    try:
        DispatchConfig.from_dict({**registered_kwargs(env_id), **kwargs})
    except (TypeError, ValueError) as error:
        raise type(error)(f"{where}: {error}") from None
