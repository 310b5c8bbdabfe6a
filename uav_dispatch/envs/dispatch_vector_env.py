"""``DispatchVectorEnv``: N dispatch episodes stepped by one compiled call per ``step``.

``gymnasium.make_vec("uav_dispatch/Dispatch-v0", num_envs=N,
vectorization_mode="vector_entry_point", **config)`` builds it (the registry's
``vector_entry_point``); the same keywords as ``gymnasium.make``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from numbers import Integral
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uav_dispatch.envs.config import DispatchConfig
from uav_dispatch.envs.dispatch_env import DispatchEnv, feature_xy
from uav_dispatch.planner.oracle import TIE_RTOL
from uav_dispatch.sim import batch
from uav_dispatch.sim.batch import readonly_view
from uav_dispatch.sim.checks import check_keys, resolve_cell
from uav_dispatch.sim.config import UavConfig
from uav_dispatch.sim.incidents import IncidentSampler
from uav_dispatch.sim.routes import Routes, routes_for_config
from uav_dispatch.sim.simulator import episode_metrics, episode_seeds
from uav_dispatch.world import Field

#: Waypoints of a planned return the kernel stores (longer ones are walked at each decision).
PLAN_WAYPOINTS = 16
#: Largest per-env distance tables (bytes, all envs together) of a regenerated field.
MAX_REGENERATED_TABLE_BYTES = 4 * 1024**3


@functools.lru_cache(maxsize=2)
def _fixed_tables(routes: Routes) -> tuple[np.ndarray, np.ndarray]:
    """The all-pairs distances (float32, row ``r``: to free cell ``r``) and next hops (int32
    compact, row ``r``: toward free cell ``r``) of a fixed field's Floyd-Warshall oracle,
    read through its public API (once per field and process)."""
    oracle = routes.oracle
    free = oracle.field.free_cells
    compact = oracle.free_index
    dist = np.stack([oracle.free_distances_to(int(c)) for c in free]).astype(np.float32)
    hops = np.empty((free.size, free.size), dtype=np.int32)
    for r, cell in enumerate(free.tolist()):
        hops[r] = _compact_hops(oracle.next_hops(cell)[free], compact)
    for array in (dist, hops):
        array.setflags(write=False)
    return dist, hops


def _compact_hops(next_cells: np.ndarray, compact: np.ndarray) -> np.ndarray:
    return np.where(next_cells >= 0, compact[np.maximum(next_cells, 0)], -1)


def _check_autoreset(mode: AutoresetMode | str) -> AutoresetMode:
    supported = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
    for option in supported:
        if mode is option or mode == option.value:
            return option
    names = [m.value for m in supported]
    raise ValueError(f"autoreset_mode must be one of {names} (an AutoresetMode), got {mode!r}")


def _select(info: dict[str, Any], envs: np.ndarray) -> dict[str, Any]:
    """The entries of a batched info that belong to ``envs`` (masks ``&`` ``envs``; keys no
    selected env has are dropped, as ``SyncVectorEnv`` builds ``final_info``)."""
    out: dict[str, Any] = {}
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info[f"_{key}"] & envs
        if not mask.any():
            continue
        out[key] = _select(value, envs) if isinstance(value, dict) else value
        out[f"_{key}"] = mask
    return out


def quantile_columns(ordered: np.ndarray, q: float) -> np.ndarray:
    """:func:`~uav_dispatch.sim.simulator.sorted_quantile` of every row of ``ordered``
    (rows sorted, all of one length), with its arithmetic elementwise (so the same floats)."""
    n = ordered.shape[1]
    if q == 0.5:
        middle = n // 2
        if n % 2:
            return ordered[:, middle].copy()
        return (ordered[:, middle - 1] + ordered[:, middle]) / 2.0
    virtual = (n - 1) * q
    if virtual >= n - 1:
        return ordered[:, -1].copy()
    below = math.floor(virtual)
    gamma = virtual - below
    a, b = ordered[:, below], ordered[:, below + 1]
    diff = b - a
    return b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma


def full_episode_metrics(
    response: np.ndarray, flown: np.ndarray, assigned: np.ndarray, n_uavs: int
) -> dict[str, Any]:
    """:func:`~uav_dispatch.sim.simulator.episode_metrics` of each row of ``(E, n)`` logs in
    which every incident was served (all response times finite), in a few array calls: a
    list per key with one entry per row, the same values (row reductions along the last,
    contiguous axis sum as numpy sums one row)."""
    rows, n = response.shape
    ordered = np.sort(response, axis=1)
    counts = (assigned[:, :, None] == np.arange(n_uavs)).sum(axis=1)
    return {
        "response_times": response.tolist(),
        "mean_response_time": response.mean(axis=1).tolist(),
        "p50_response_time": quantile_columns(ordered, 0.5).tolist(),
        "p90_response_time": quantile_columns(ordered, 0.9).tolist(),
        "max_response_time": ordered[:, -1].tolist(),
        "served": [n] * rows,
        "dropped": [0] * rows,
        "n_incidents": [n] * rows,
        "mean_flight_distance": flown.mean(axis=1).tolist(),
        "total_flight_distance": flown.sum(axis=1).tolist(),
        "assigned_per_uav": counts.tolist(),
    }


def episode_generators(rng: np.random.Generator) -> list[np.random.Generator]:
    """:func:`~uav_dispatch.sim.simulator.spawn_episode_generators` without
    ``np.random.default_rng``'s argument dispatch: ``Generator(PCG64(seed))`` is what it
    builds from an int seed, so the streams are the same (the tests compare them); a third
    of the cost of an episode draw."""
    return [_generator(seed) for seed in episode_seeds(rng)]


def _generator(seed: int) -> np.random.Generator:
    """``np.random.default_rng(seed)`` for an int seed, without its argument dispatch."""
    return np.random.Generator(np.random.PCG64(seed))


def _check_engine(routes: Routes, where: str) -> None:
    if routes.oracle.engine != "floyd_warshall":
        raise ValueError(
            f"DispatchVectorEnv needs the all-pairs (floyd_warshall) table, but {where} "
            f"({routes.field.n_free} free cells) uses the {routes.oracle.engine!r} engine; "
            "use gymnasium.make_vec(..., vectorization_mode='sync') for this scenario"
        )


class DispatchVectorEnv(VectorEnv):
    """``num_envs`` ``uav_dispatch/Dispatch-v0`` episodes in one batch, stepped by one numba
    call (:func:`uav_dispatch.sim.batch.step_batch`) per :meth:`step`.

    Equivalent to ``SyncVectorEnv`` over ``num_envs`` ``gymnasium.make`` single envs: env
    ``i`` of ``reset(seed=s)`` is seeded ``s + i`` and draws its episodes (field, bases,
    incident stream) from its own generator exactly as :class:`DispatchEnv` does, so its
    observations, rewards, flags, infos, masks and metrics are the single env's, bit for bit
    (``tests/envs/test_dispatch_vector_env.py``).

    ## Autoreset
    ``metadata["autoreset_mode"]`` is ``AutoresetMode.NEXT_STEP`` by default
    (``SyncVectorEnv``'s default): the step on which env ``i`` terminates or truncates returns
    its last observation; on the next :meth:`step` its action is ignored and it is reset
    instead, returning the first observation of the new episode with reward 0, both flags
    false and the reset info (no ``response_time``/``dropped`` for it: their ``_key`` masks
    are false). ``autoreset_mode="SameStep"`` resets an env on the step it ends: that step
    returns the new episode's first observation and reset info, with the step's reward and
    flags, and the last observation and info in ``info["final_obs"]`` / ``info["final_info"]``
    (``SyncVectorEnv(autoreset_mode=SAME_STEP)``'s layout); the SB3 adapter
    (``uav_dispatch/tools/training/native_vec.py``) uses it.

    ## Spaces
    ``single_observation_space`` / ``single_action_space`` are the single env's;
    ``observation_space`` / ``action_space`` their ``batch_space`` (``Box (N, K*F+3)``,
    ``MultiDiscrete([K] * N)``).

    ## Info
    Gymnasium's vector convention: every key of the single env's info as an array over the
    envs (``etas`` ``(N, K)``, ``incident`` ``(N,)``...) with a bool mask ``_key``;
    ``metrics`` (a dict of such arrays, with ``_metrics``) on steps where some env
    terminated. :meth:`action_masks` is ``info["action_mask"]`` (``(N, K)``, MaskablePPO's
    layout); :meth:`oracle_actions` is the oracle policy's choice for every env.

    ## Limits
    Fields need the all-pairs table (fixed fields of up to 4,096 free cells, regenerated
    ones of up to 1,024; not the city maps: a clear ``ValueError``). A regenerated field gets
    per-env tables (``num_envs`` x the field's cells squared floats). ``obstacle_image`` is not
    supported. ``render_mode`` must be ``None`` and :meth:`render` raises
    ``NotImplementedError`` (render a single env instead).

    Args:
        num_envs: Number of episodes N (>= 1).
        render_mode: Only ``None``.
        config: A :class:`DispatchConfig` or its dict; keyword arguments override it.
        max_episode_steps: Truncate an episode after this many steps (``gymnasium.make_vec``
            passes the registered value; ``None``: never).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP`` (or their
            values, ``"NextStep"`` / ``"SameStep"``).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (VectorEnv declares it an instance variable)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        *,
        config: DispatchConfig | Mapping[str, Any] | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        self.autoreset_mode = _check_autoreset(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        if isinstance(num_envs, bool) or not isinstance(num_envs, Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(
                f"DispatchVectorEnv does not render (render_mode={render_mode!r}); "
                "render a single gymnasium.make('uav_dispatch/Dispatch-v0') env instead"
            )
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, Integral)
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be an integer >= 1, got {max_episode_steps!r}"
            )
        template = DispatchEnv(config=config, **kwargs)
        self.config: DispatchConfig = template.config
        if self.config.obstacle_image:
            raise ValueError(
                "DispatchVectorEnv does not support obstacle_image=True; "
                "use gymnasium.make_vec(..., vectorization_mode='sync')"
            )
        self.num_envs = int(num_envs)
        self.max_episode_steps: int | None = (
            None if max_episode_steps is None else int(max_episode_steps)
        )
        self.render_mode = None
        self.single_observation_space = template.observation_space
        self.single_action_space: spaces.Discrete = template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._template = template
        self._uavs: UavConfig = (
            self.config.uavs
        )  # a property that builds and checks a new UavConfig
        self._setup_fleet(template)
        self._setup_tables(template)
        self._allocate()
        # Fixed bases on a fixed field are the same cells every episode (drawing them takes
        # no randomness): resolved once instead of per episode.
        self._fixed_bases: np.ndarray | None = None
        if not self._regenerate and isinstance(self._uavs.bases, tuple):
            self._fixed_bases = self._uavs.draw_bases(self._sampler.field, seeding.np_random(0)[0])
        self._tables: tuple = self._kernel_tables()
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._started: bool = False

    # ------------------------------------------------------------------ set-up
    def _setup_fleet(self, template: DispatchEnv) -> None:
        cfg = self.config
        self._k = cfg.n_uavs
        self._n = cfg.incidents.n_incidents
        self._speeds = np.array(template.sim.speeds, dtype=np.float64)
        speed_feature = np.asarray(template._speed_feature, dtype=np.float32)
        self._fleet = (
            self._speeds,
            speed_feature,
            cfg.after_service == "return",
            bool(cfg.oracle_features),
            float(template._tau),
            float(cfg.reward_scale),
            float(cfg.drop_penalty),
            self.tie_rtol,
        )

    def _setup_tables(self, template: DispatchEnv) -> None:
        """The distance tables: one shared (fixed field) or one slot per env (regenerated)."""
        n_envs, k = self.num_envs, self._k
        self._regenerate = self.config.field.regenerate
        shape = self.config.field.sample().shape
        self._width = int(shape[1])
        n_cells = int(shape[0] * shape[1])
        self._xy = feature_xy(self.config.field.sample())
        self._fields: list[Field | None] = [None] * n_envs
        if not self._regenerate:
            routes = template.sim.routes
            assert routes is not None  # a fixed field's routes exist from __init__
            self._routes = routes
            self._sampler = IncidentSampler(routes.field, self.config.incidents)
            if self._sampler.sites is not None:
                self._setup_site_tables(routes)
            else:
                _check_engine(routes, f"the field {routes.field!r}")
                dist, hops = _fixed_tables(routes)
                self._dist, self._hops = dist, hops
                self._target_row = self._home_row = routes.oracle.free_index[None, :].copy()
                self._home = dist
                self._hop_of = routes.oracle.free_index
            self._dist_offset = np.zeros(n_envs, dtype=np.int64)
            self._compact = routes.oracle.free_index[None, :].copy()
            self._free = routes.field.free_cells[None, :].astype(np.int64)
            self._field_of = np.zeros(n_envs, dtype=np.int64)
            self._hop_row = np.zeros((n_envs, k), dtype=np.int64)
            self._fields = [routes.field] * n_envs
            return
        needed = n_envs * n_cells * n_cells * 4
        if needed > MAX_REGENERATED_TABLE_BYTES:
            raise ValueError(
                f"num_envs={n_envs} regenerated {shape[0]}x{shape[1]} fields need "
                f"{needed / 1024**3:.1f} GiB of distance tables (one per env), above "
                f"{MAX_REGENERATED_TABLE_BYTES / 1024**3:.0f} GiB: use fewer envs"
            )
        self._dist = np.full((n_envs * n_cells, n_cells), np.inf, dtype=np.float32)
        self._home = self._dist
        self._hops = np.full((n_envs * k, n_cells), -1, dtype=np.int32)
        self._dist_offset = np.arange(n_envs, dtype=np.int64) * n_cells
        self._compact = np.full((n_envs, n_cells), -1, dtype=np.int64)
        # Rows of a slot's table are its compact cells: the same map for targets and bases.
        self._target_row = self._home_row = self._compact
        self._free = np.zeros((n_envs, n_cells), dtype=np.int64)
        self._field_of = np.arange(n_envs, dtype=np.int64)
        self._hop_row = np.arange(n_envs * k, dtype=np.int64).reshape(n_envs, k)
        self._samplers: list[IncidentSampler | None] = [None] * n_envs
        self._routes_of: dict[int, Routes] = {}

    def _setup_site_tables(self, routes: Routes) -> None:
        """Demand sites: the kernel reads the site trees as its distance table (row: the
        site's, no copy) and one tree per fixed base for the ways home, exactly the trees the
        single env reads (:func:`uav_dispatch.sim.routes.use_demand_sites`)."""
        # The template env attached one tree set: the sites and the fixed bases.
        (trees,) = routes.site_trees
        field = routes.field
        self._dist = trees.dist
        self._target_row = trees.row_of[None, :].copy()
        returns = self.config.after_service == "return"
        bases = self._uavs.bases
        if returns and not isinstance(bases, tuple):
            raise ValueError(
                "DispatchVectorEnv with incidents.sites needs fixed bases (a list of cells) "
                "or after_service: stay: the way home to a random base has no tree"
            )
        homes: list[int] = []
        if returns and isinstance(bases, tuple):
            cells = [resolve_cell(b, field.shape, "bases") for b in bases]
            homes = sorted(set(cells))
        m = field.n_free
        home = np.full((max(len(homes), 1), m), np.inf, dtype=np.float32)
        hops = np.full((max(len(homes), 1), m), -1, dtype=np.int32)
        self._hop_of = np.zeros(field.n_cells, dtype=np.int64)
        compact = routes.oracle.free_index
        for r, cell in enumerate(homes):
            tree = routes.tree(cell)
            assert tree is not None  # the template attached every fixed base's tree
            home[r] = tree.free_distances(cell)
            hops[r] = _compact_hops(tree.next_hops(cell)[field.free_cells], compact)
            self._hop_of[cell] = r
        self._home, self._hops = home, hops
        self._home_row = self._hop_of[None, :].copy()

    def _allocate(self) -> None:
        n_envs, k, n = self.num_envs, self._k, self._n
        dim = int(np.prod(self.single_observation_space.shape or ()))
        self._streams = (
            np.zeros((n_envs, n)),
            np.zeros((n_envs, n), np.int64),
            np.zeros((n_envs, n)),
        )
        self._bases = np.zeros((n_envs, k), dtype=np.int64)
        self._episode = (
            self._bases,
            np.zeros((n_envs, k), dtype=np.int64),  # free_cell
            np.zeros((n_envs, k)),  # free_time
            np.zeros((n_envs, k), dtype=np.bool_),  # pending
            np.zeros((n_envs, k), dtype=np.int64),  # uav_cells
            np.zeros((n_envs, k)),  # ready
            np.zeros((n_envs, k)),  # distances to the incident
            np.zeros((n_envs, k)),  # etas
            np.zeros(n_envs, dtype=np.int64),  # index
            np.zeros(n_envs),  # time
            np.zeros(n_envs, dtype=np.int64),  # incident
            np.zeros((n_envs, k, PLAN_WAYPOINTS), dtype=np.int64),  # planned returns
            np.zeros((n_envs, k, PLAN_WAYPOINTS)),
            np.zeros((n_envs, k), dtype=np.int64),  # their lengths (0: none)
        )
        self._logs = (
            np.full((n_envs, n), np.inf),
            np.full((n_envs, n), np.inf),
            np.full((n_envs, n), -1, dtype=np.int64),
        )
        self._out = (
            np.zeros((n_envs, dim), dtype=np.float32),
            np.zeros((n_envs, k), dtype=np.bool_),  # idle
            np.zeros((n_envs, k), dtype=np.bool_),  # mask
            np.zeros(n_envs),  # reward
            np.zeros(n_envs, dtype=np.bool_),  # terminated
            np.zeros(n_envs),  # response time
            np.zeros(n_envs, dtype=np.bool_),  # dropped
            np.zeros(n_envs, dtype=np.int64),  # the oracle's choice
        )
        self._elapsed = np.zeros(n_envs, dtype=np.int64)
        self._autoreset = np.zeros(n_envs, dtype=np.bool_)
        self._no_actions = np.zeros(n_envs, dtype=np.int64)
        # Constants of a step where every env decides. The mode stays writable (never
        # written): numba compiles one kernel per array flag combination, and the other
        # modes are fresh arrays.
        self._all_step = np.full(n_envs, batch.STEP, dtype=np.int8)
        self._all_true = np.ones(n_envs, dtype=np.bool_)
        self._all_true.setflags(write=False)
        self._speeds_batch = np.tile(self._speeds, (n_envs, 1))

    # ------------------------------------------------------------------ episodes
    def _new_episodes(self, envs: list[int]) -> None:
        """Draw the next episode of each env of ``envs`` from its own generator (as
        ``DispatchSimulator.reset``: field, bases, incident stream, in that order per env);
        the per-env state is then cleared in a few array calls for all of them."""
        if not envs:
            return
        cfg, uavs, regenerate = self.config, self._uavs, self._regenerate
        times, cells, service = self._streams
        bases_, fixed = self._bases, self._fixed_bases
        for i in envs:
            rng = self._rngs[i]
            if rng is None:
                rng = self._rngs[i] = seeding.np_random(None)[0]
            # The three seeds are always drawn (episode_generators); a generator is built
            # only where it is used (a fixed field and fixed bases draw nothing), as a
            # generator costs more than an episode's incident stream.
            field_seed, base_seed, incident_seed = episode_seeds(rng)
            if regenerate:
                sampler = self._use_field(i, cfg.field.build(_generator(field_seed)))
            else:
                sampler = self._sampler
            if fixed is None:
                bases_[i] = bases = uavs.draw_bases(sampler.field, _generator(base_seed))
            else:
                bases_[i] = bases = fixed
            stream = sampler.draw(_generator(incident_seed))
            times[i], cells[i], service[i] = stream.times, stream.cells, stream.service
            if regenerate:
                self._set_base_hops(i, bases)
        free_cell, free_time, pending = self._episode[1:4]
        free_cell[envs] = bases_[envs]
        free_time[envs] = 0.0
        pending[envs] = False
        self._episode[8][envs] = 0
        self._episode[13][envs] = 0
        for log, fill in zip(self._logs, (np.inf, np.inf, -1), strict=True):
            log[envs] = fill
        if not regenerate:
            self._hop_row[envs] = self._hop_of[bases_[envs]]

    def _use_field(self, i: int, field: Field) -> IncidentSampler:
        """Env ``i``'s new field: its oracle (cached per field, as the single env's) and its
        tables in slot ``i``."""
        if field is self._fields[i]:
            sampler = self._samplers[i]
            assert sampler is not None
            return sampler
        self._uavs.check_field(field)
        routes = routes_for_config(self.config.field, field)
        _check_engine(routes, f"the regenerated field {field!r}")
        oracle = routes.oracle
        free = field.free_cells
        rows = slice(int(self._dist_offset[i]), int(self._dist_offset[i]) + free.size)
        self._dist[rows, : free.size] = np.stack([oracle.free_distances_to(int(c)) for c in free])
        self._compact[i] = oracle.free_index
        self._free[i, : free.size] = free
        self._fields[i] = field
        self._routes_of[i] = routes
        sampler = IncidentSampler(field, self.config.incidents)
        self._samplers[i] = sampler
        return sampler

    def _set_base_hops(self, i: int, bases: np.ndarray) -> None:
        oracle = self._routes_of[i].oracle
        free = oracle.field.free_cells
        for k, base in enumerate(bases.tolist()):
            row = self._hop_row[i, k]
            self._hops[row, : free.size] = _compact_hops(
                oracle.next_hops(base)[free], oracle.free_index
            )

    def _kernel_tables(self) -> tuple:
        """The ``tables`` argument of the kernel, built once: every array in it is updated
        in place (a regenerated field's slot), never replaced."""
        # The kernel only reads the distance tables; read-only views whatever their owners
        # (the oracle's table and the site trees are read-only, a regenerated slot table is
        # not), so numba compiles one specialisation of the kernel instead of three.
        return (
            readonly_view(self._dist),
            self._dist_offset,
            self._target_row,
            readonly_view(self._home),
            self._home_row,
            self._hops,
            self._hop_row,
            self._compact,
            self._free,
            self._field_of,
            self._xy,
            self._width,
        )

    def _run_kernel(self, mode: np.ndarray, actions: np.ndarray) -> None:
        batch.step_batch(
            mode, actions, self._tables, self._fleet, self._streams, self._episode, self._logs,
            self._out,
        )  # fmt: skip

    # ------------------------------------------------------------------ gym API
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env; an int ``seed`` seeds env ``i`` with ``seed + i`` (a list: one
        seed per env); ``options`` takes no keys."""
        if options:
            check_keys(options, [], "reset options")
        for i, s in enumerate(self._seeds(seed)):
            if s is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(s)[0]
        self._new_episodes(list(range(self.num_envs)))
        self._run_kernel(np.full(self.num_envs, batch.START, dtype=np.int8), self._no_actions)
        self._elapsed[:] = 0
        self._autoreset[:] = False
        self._started = True
        return self._out[0].copy(), self._info(None)

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, Integral) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(self.num_envs)]
        if isinstance(seed, Sequence) and len(seed) == self.num_envs:
            return list(seed)
        raise ValueError(
            f"seed must be None, an integer or {self.num_envs} seeds (one per env), got {seed!r}"
        )

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Give each env's pending incident to UAV ``actions[i]`` and advance it (see the
        class docstring for the autoreset of the envs that end)."""
        if not self._started:
            raise RuntimeError("DispatchVectorEnv.step() called before reset(); call reset() first")
        checked = self._check_actions(actions)
        if self._autoreset.any():
            self._new_episodes(np.flatnonzero(self._autoreset).tolist())
            mode = np.where(self._autoreset, batch.START, batch.STEP).astype(np.int8)
            stepped = mode == batch.STEP
        else:  # most steps: every env decides
            mode, stepped = self._all_step, self._all_true
        self._run_kernel(mode, checked)
        reward, terminated = self._out[3], self._out[4]
        reward = reward.copy()
        self._elapsed += 1
        if stepped is not self._all_true:
            self._elapsed[~stepped] = 0
        terminated = terminated & stepped
        truncated = np.zeros(self.num_envs, dtype=np.bool_)
        if self.max_episode_steps is not None:
            truncated = stepped & (self._elapsed >= self.max_episode_steps)
        info = self._info(stepped, terminated)
        done = terminated | truncated
        if self.autoreset_mode is AutoresetMode.SAME_STEP:
            if done.any():
                info = self._reset_now(done, stepped, info)
            done = np.zeros_like(done)
        self._autoreset = done
        return self._out[0].copy(), reward, terminated, truncated, info

    def _reset_now(self, done: np.ndarray, stepped: np.ndarray, info: dict) -> dict[str, Any]:
        """SAME_STEP: reset the ``done`` envs now; the step's observation and info of each
        go to ``info["final_obs"]`` / ``info["final_info"]`` (as ``SyncVectorEnv``)."""
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(done).tolist():
            final_obs[i] = self._out[0][i].copy()
        self._new_episodes(np.flatnonzero(done).tolist())
        final_info = _select(info, done)
        self._run_kernel(np.where(done, batch.START, batch.SKIP).astype(np.int8), self._no_actions)
        self._elapsed[done] = 0
        out = self._info(stepped & ~done, np.zeros_like(done))
        out["final_obs"], out["_final_obs"] = final_obs, done.copy()
        out["final_info"], out["_final_info"] = final_info, done.copy()
        return out

    def _check_actions(self, actions: Any) -> np.ndarray:
        """int64 ``(N,)`` UAV indices, or a ``TypeError``/``ValueError`` naming the env."""
        k = int(self.single_action_space.n)
        array = np.asarray(actions)
        # What policies pass: one reduction (as unsigned, a negative index is above any
        # valid one), where the general checks below cost a fifth of a city-map step.
        fast = array.dtype == np.int64 and array.shape == (self.num_envs,)
        if fast and array.view(np.uint64).max() < k:
            return array.copy()
        if array.shape != (self.num_envs,):
            raise ValueError(
                f"actions must have shape ({self.num_envs},) (one UAV index per env), "
                f"got shape {array.shape}"
            )
        if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.integer):
            raise TypeError(
                f"actions must be integer UAV indices (Discrete({k}) per env), "
                f"got dtype {array.dtype} (env 0: {array[0]!r})"
            )
        bad = (array < 0) | (array >= k)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"actions[{i}]={int(array[i])} (env {i}) is outside Discrete({k}): "
                f"UAV indices are 0..{k - 1}"
            )
        return array.astype(np.int64)

    # ------------------------------------------------------------------ info
    def _info(self, stepped: np.ndarray | None, terminated: np.ndarray | None = None) -> dict:
        """The batched info; ``stepped``: envs that decided an incident (``None``: reset)."""
        uav_cells, ready, etas, clock, incident = (self._episode[j] for j in (4, 5, 7, 9, 10))
        idle, mask, response, dropped = (self._out[j] for j in (1, 2, 5, 6))
        every = self._all_true  # copied per key below
        info: dict[str, Any] = {}
        arrays: dict[str, np.ndarray] = {
            "etas": etas,
            "action_mask": mask,
            "incident": incident,
            "uav_cells": uav_cells,
            "ready_times": ready,
            "speeds": self._speeds_batch,
            "time": clock,
            "idle": idle,
        }
        for key, value in arrays.items():
            info[key], info[f"_{key}"] = value.copy(), every.copy()
        if stepped is None or not stepped.any():
            return info  # as SyncVectorEnv: a key no env has is absent
        for key, outcome in (("response_time", response), ("dropped", dropped)):
            info[key] = np.where(stepped, outcome, np.zeros_like(outcome))
            info[f"_{key}"] = stepped.copy()
        assert terminated is not None
        if terminated.any():
            info["metrics"], info["_metrics"] = self._metrics(terminated), terminated.copy()
        return info

    def _metrics(self, ended: np.ndarray) -> dict[str, Any]:
        """``info["metrics"]`` of the ``ended`` envs, laid out as ``SyncVectorEnv``'s
        ``_add_info`` of each env's :func:`episode_metrics` (float64 / int64 arrays, object
        arrays for the lists, a ``_key`` mask each), computed for the envs that served every
        incident at once (:func:`full_episode_metrics`) and per env for the others."""
        envs = np.flatnonzero(ended)
        response, flown, assigned = (log[envs] for log in self._logs)
        full = np.isfinite(response).all(axis=1)
        batched = full_episode_metrics(response[full], flown[full], assigned[full], self._k)
        rows = envs[full].tolist()
        others = {
            int(envs[j]): episode_metrics(response[j], flown[j], assigned[j], self._k)
            for j in np.flatnonzero(~full).tolist()
        }
        template = next(iter(others.values())) if others else None
        out: dict[str, Any] = {}
        for key, values in batched.items():
            sample = values[0] if values else template[key]  # type: ignore[index]
            if isinstance(sample, list):
                array = np.full(self.num_envs, None, dtype=object)
                for i, value in zip(rows, values, strict=True):
                    array[i] = value
            else:
                array = np.zeros(self.num_envs, dtype=type(sample))
                array[rows] = values
            for i, metrics in others.items():
                array[i] = metrics[key]
            out[key], out[f"_{key}"] = array, ended.copy()
        return out

    # ------------------------------------------------------------------ public state
    def action_masks(self) -> np.ndarray:
        """bool ``(N, K)``: the current ``info["action_mask"]`` (sb3-contrib's MaskablePPO)."""
        return self._out[2].copy()

    @property
    def etas(self) -> np.ndarray:
        """float64 ``(N, K)``: the current ``info["etas"]`` (a copy)."""
        return self._episode[7].copy()

    @property
    def tie_rtol(self) -> float:
        """The oracle's ETA tie tolerance (``Oracle.tie_rtol`` of its float32 tables)."""
        return float(TIE_RTOL[np.dtype(np.float32)])

    def oracle_actions(self) -> np.ndarray:
        """int64 ``(N,)``: the oracle policy's choice in every env (the soonest UAV, ties to
        the lowest index within :attr:`tie_rtol`; 0 where none can reach the incident)."""
        return self._out[7].copy()  # the kernel's soonest_row of each env's ETAs

    @property
    def fields(self) -> list[Field | None]:
        """Each env's current field (``None`` before the first reset of a regenerated one)."""
        return list(self._fields)

    def render(self) -> None:
        """Not supported: raises ``NotImplementedError`` (render a single env instead)."""
        raise NotImplementedError(
            "DispatchVectorEnv does not render; render a single "
            "gymnasium.make('uav_dispatch/Dispatch-v0', render_mode='rgb_array') env"
        )

    def close_extras(self, **kwargs: Any) -> None:
        """Drop the per-env tables."""
        self._streams = self._logs = ()  # type: ignore[assignment]
