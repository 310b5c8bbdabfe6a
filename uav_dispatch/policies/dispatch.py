"""Dispatch policies for ``uav_dispatch/Dispatch-v0``: the oracle, naive baselines, and the
interface learned policies implement.

A policy sees what an agent sees: ``act(obs, info)`` after ``reset(env, seed)``. The env's
``info`` carries ``etas``, ``action_mask``, ``incident``, ``uav_cells``, ``ready_times``,
``speeds``, ``time`` and ``idle`` (see the env's docstring); ``reset`` may read the field,
oracle and config from ``env.unwrapped``.

Policies are made by name with :func:`make_policy`. Plain names come from :data:`POLICIES`;
a name ``"scheme:argument"`` goes to the factory in :data:`POLICY_SCHEMES`: ``"sb3"``
(``make_policy("sb3:runs/ppo/model.zip")`` returns
:class:`uav_dispatch.policies.learned.SB3Policy`), whose
module is imported on first use (:data:`SCHEME_MODULES`; torch loads slowly). Both tables are
filled with :func:`register_policy`.

Example:
    >>> policy = make_policy("oracle")
    >>> policy.act(None, {"etas": np.array([3.0, 1.0, 1.0])})
    1
"""

from __future__ import annotations

import abc
import importlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from uav_dispatch.planner.rule import soonest, soonest_rows

#: Relative tolerance for ETA ties when the env's oracle does not say (float32 tables).
DEFAULT_TIE_RTOL = 1e-5


class DispatchPolicy(abc.ABC):
    """The interface of every dispatch policy, baseline or learned.

    Attributes:
        name: Short name used in tables and result files.
    """

    name: str = "policy"

    def reset(self, env: Any, seed: int | None = None) -> None:  # noqa: B027 (optional hook)
        """Start an episode. ``env`` is the (possibly wrapped) env just reset with ``seed``.

        The default keeps nothing; baselines read ``env.unwrapped.field`` / ``.oracle`` here.
        """

    @abc.abstractmethod
    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        """The UAV to send to ``info["incident"]`` (an index in ``0..K-1``)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


def _first_min(values: np.ndarray, rtol: float = 0.0) -> int:
    """The paper's rule (:func:`~uav_dispatch.planner.rule.soonest`); all values infinite
    (nothing can reach the incident): index 0, an arbitrary valid action."""
    chosen = soonest(values, rtol)
    return 0 if chosen is None else chosen


class OraclePolicy(DispatchPolicy):
    """The paper's rule: the UAV with the smallest ETA, ties to the lowest index.

    Gives the same UAV as ``env.unwrapped.oracle.dispatch(uav_cells, incident, speeds,
    ready_times).uav``: it reads the env's ETAs and uses the oracle's tie tolerance. When no
    UAV can reach the incident it returns 0 (the incident is dropped whatever is chosen).
    """

    name = "oracle"

    def __init__(self) -> None:
        self.tie_rtol = DEFAULT_TIE_RTOL

    def reset(self, env: Any, seed: int | None = None) -> None:
        oracle = getattr(env.unwrapped, "oracle", None)
        self.tie_rtol = float(getattr(oracle, "tie_rtol", DEFAULT_TIE_RTOL))

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        return _first_min(np.asarray(info["etas"], dtype=np.float64), self.tie_rtol)

    def act_batch(self, obs: Any, info: Mapping[str, Any]) -> np.ndarray:
        """int64 ``(N,)``: :meth:`act` of every env of a vector env's batched ``info``
        (``info["etas"]`` of shape ``(N, K)``, as ``DispatchVectorEnv`` and ``SyncVectorEnv``
        give it)."""
        return soonest_rows(np.asarray(info["etas"], dtype=np.float64), self.tie_rtol)


class NearestStraightLinePolicy(DispatchPolicy):
    """Ignores obstacles: the smallest ``ready_time + straight-line distance / speed``.

    The distance is Euclidean between cell centres. It may pick a UAV walled off from the
    incident (which is then dropped), or one whose real path is long: that is what it
    measures against the oracle. Ties go to the lowest index.
    """

    name = "nearest_straight_line"

    def __init__(self) -> None:
        self.width: int | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.width = int(env.unwrapped.field.width)

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        if self.width is None:
            raise RuntimeError(f"{type(self).__name__}.reset(env) must be called before act")
        cells = np.asarray(info["uav_cells"], dtype=np.int64)
        rows, cols = np.divmod(cells, self.width)
        target_row, target_col = divmod(int(info["incident"]), self.width)
        distance = np.hypot(rows - target_row, cols - target_col)
        etas = np.asarray(info["ready_times"], dtype=np.float64) + distance / np.asarray(
            info["speeds"], dtype=np.float64
        )
        return int(np.argmin(etas))


class NearestIdlePolicy(DispatchPolicy):
    """Sends the idle UAV with the shortest obstacle-free path to the incident.

    Idle UAVs are those with ``info["idle"]``; the distance is the planner's (speeds and
    ready times are ignored, as a dispatcher who only looks at the map would). When no idle
    UAV can reach the incident it falls back to the oracle rule (smallest ETA, i.e. the UAV
    that will be free and there soonest). Ties go to the lowest index.
    """

    name = "nearest_idle"

    #: Relative gap below which two float32 site-tree distances of different cells are
    #: a near tie that the float64 search decides (far above float32 rounding, 6e-8).
    SITE_TIE_RTOL = 1e-6

    def __init__(self) -> None:
        self.oracle: Any = None
        self.routes: Any = None
        self._fallback = OraclePolicy()

    def reset(self, env: Any, seed: int | None = None) -> None:
        self.oracle = env.unwrapped.oracle
        self.routes = getattr(getattr(env.unwrapped, "sim", None), "routes", None)
        self._fallback.reset(env, seed)

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        if self.oracle is None:
            raise RuntimeError(f"{type(self).__name__}.reset(env) must be called before act")
        idle = np.asarray(info["idle"], dtype=bool)
        if idle.any():
            cells = np.asarray(info["uav_cells"], dtype=np.int64)
            distance = self.idle_distances(cells, idle, int(info["incident"]))
            if np.isfinite(distance).any():
                return int(np.argmin(distance))
        return self._fallback.act(obs, info)

    def idle_distances(self, cells: np.ndarray, idle: np.ndarray, target: int) -> np.ndarray:
        """Float64 distances of the idle UAVs' ``cells`` to ``target`` (``inf`` for the busy
        ones) whose argmin is the argmin of the oracle's exact float64 ``distances_to``.

        An incident at a demand site reads its tree (a look-up; the full search is half a
        second on a city map). The float32 tree is the rounding of an exact distance, and
        rounding is monotone, so a minimum that beats every other cell's distance by more
        than :attr:`SITE_TIE_RTOL` is the exact search's minimum too; a near tie between
        different cells is decided by the exact search, as before.
        """
        tree = self.routes.tree(target) if self.routes is not None else None
        if tree is not None:
            distance = tree.distances(cells, target)
            distance[~idle] = np.inf
            best = distance.min()
            near = distance <= best * (1.0 + self.SITE_TIE_RTOL)
            if not np.isfinite(best) or (cells[near] == cells[np.argmin(distance)]).all():
                return distance
        distance = self.oracle.distances_to(target)[cells]
        distance[~idle] = np.inf
        return distance


class RandomPolicy(DispatchPolicy):
    """A UAV drawn uniformly among those that can reach the incident (``action_mask``).

    Draws from its own generator, seeded by ``reset(env, seed)`` (or the constructor), so a
    run is reproducible and never touches global random state. With an all-false mask it
    draws among all UAVs.
    """

    name = "random"

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env: Any, seed: int | None = None) -> None:
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, obs: Any, info: Mapping[str, Any]) -> int:
        mask = np.asarray(info["action_mask"], dtype=bool)
        choices = np.flatnonzero(mask) if mask.any() else np.arange(mask.size)
        return int(choices[self.rng.integers(choices.size)])


#: Policy name -> factory taking no argument.
POLICIES: dict[str, Callable[[], DispatchPolicy]] = {
    "oracle": OraclePolicy,
    "nearest_straight_line": NearestStraightLinePolicy,
    "nearest_idle": NearestIdlePolicy,
    "random": RandomPolicy,
}
#: The baselines every evaluation runs by default (cheap, and defined in this module).
BASELINES = tuple(POLICIES)
#: Scheme -> factory taking the text after ``"scheme:"`` (e.g. a model path).
POLICY_SCHEMES: dict[str, Callable[[str], DispatchPolicy]] = {}
#: Scheme -> module that registers it when imported (lazily: it imports torch).
SCHEME_MODULES: dict[str, str] = {
    "sb3": "uav_dispatch.policies.learned",
    "rllib": "uav_dispatch.policies.rllib_policy",
}
#: Policy name -> module that registers it (the name, and the ``"name:KEY=VALUE,..."``
#: scheme of its options) when imported, on first use: these modules build on this one.
POLICY_MODULES: dict[str, str] = {
    "coverage": "uav_dispatch.policies.coverage",
    "rollout": "uav_dispatch.policies.rollout",
    "hindsight": "uav_dispatch.policies.hindsight_replay",
}


def register_policy(
    name: str, factory: Callable[..., DispatchPolicy], *, scheme: bool = False
) -> Callable[..., DispatchPolicy]:
    """Add a policy factory under ``name`` (or a ``"name:..."`` scheme); returns ``factory``."""
    if not name.isidentifier():
        raise ValueError(f"policy name must be an identifier, got {name!r}")
    (POLICY_SCHEMES if scheme else POLICIES)[name] = factory
    return factory


def make_policy(spec: str) -> DispatchPolicy:
    """A new policy from its name (``"oracle"``) or ``"scheme:argument"`` spec.

    Raises:
        TypeError: ``spec`` is not a string.
        ValueError: An unknown name or scheme (the message lists the known ones).
    """
    if not isinstance(spec, str):
        raise TypeError(f"policy must be given by name (str), got {type(spec).__name__}")
    name = spec.strip()
    scheme, sep, argument = name.partition(":")
    module = POLICY_MODULES.get(scheme)
    if module is not None and scheme not in POLICIES:
        importlib.import_module(module)
    if sep:
        if scheme not in POLICY_SCHEMES and scheme in SCHEME_MODULES:
            importlib.import_module(SCHEME_MODULES[scheme])
        factory = POLICY_SCHEMES.get(scheme)
        if factory is None or not argument:
            known = ", ".join(f"{s}:PATH" for s in sorted({*POLICY_SCHEMES, *SCHEME_MODULES}))
            raise ValueError(f"unknown policy {spec!r}: known schemes are {known}")
        return factory(argument)
    if name not in POLICIES:
        schemes = ", ".join(f"{s}:PATH" for s in sorted({*POLICY_SCHEMES, *SCHEME_MODULES}))
        known = ", ".join(dict.fromkeys([*POLICIES, *POLICY_MODULES]))
        raise ValueError(
            f"unknown policy {spec!r}; known policies: {known}, or {schemes} (a trained model file)"
        )
    return POLICIES[name]()
