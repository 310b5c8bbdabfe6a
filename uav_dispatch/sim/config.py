"""Frozen, validated configuration of the simulator: field, fleet and incident stream.

Each config is a frozen dataclass checked in ``__post_init__`` (errors name the option, e.g.
``incidents.rate must be > 0``) with ``from_dict`` (unknown keys are an error) and
``to_dict`` (plain lists, dicts and scalars: YAML/JSON ready, and ``from_dict(to_dict())`` gives
the same config). The gym-free simulator and every environment share them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np

from uav_dispatch.planner.oracle import Engine
from uav_dispatch.planner.site_trees import check_tree_memory
from uav_dispatch.sim import checks
from uav_dispatch.sim.flight import LATTICE, MAX_SIDE
from uav_dispatch.world import GENERATORS, Field, make_field
from uav_dispatch.world.atomic import user_cache_dir
from uav_dispatch.world.memory import check_memory

FieldKind = Literal["uniform", "clustered", "city", "rooms", "ascii", "movingai", "map"]
#: Loaded kinds -> the attribute that holds their source.
LOADED_SOURCES = {"ascii": "ascii", "movingai": "path", "map": "map"}
AfterService = Literal["return", "stay"]
ServiceDistribution = Literal["constant", "exponential", "uniform"]
SiteWeights = Literal["hotspots", "uniform"]
CellSpec = int | tuple[int, int]

#: Bytes per incident of an episode: the drawn stream and the simulators' per-incident arrays
#: (times, cells, service, assignment, response, distance, flight legs).
INCIDENT_BYTES = 128
#: Bytes per UAV and cell of the flight simulator: each UAV's distance field and next hops.
FLIGHT_BYTES_PER_UAV_CELL = 16
#: Share of the shortest flight time (one cell at the fastest speed) that the float64 spacing
#: of times near the episode's expected end may reach: beyond, adding a flight time to the
#: clock loses it (at t = 1e300 a flight of 10 time units changes nothing).
TIME_RESOLUTION = 1e-6
#: Field used when ``field.params`` is omitted for ``kind="uniform"``: the paper's small field.
PAPER_SMALL_FIELD = {"height": 10, "width": 10, "n_obstacles": 20}


class ConfigMixin:
    """``from_dict`` / ``to_dict`` for the frozen config dataclasses (here and in ``envs/``)."""

    #: Name used in error messages (``field``, ``incidents``...).
    OWNER: ClassVar[str] = "config"

    if TYPE_CHECKING:
        # Every subclass is a dataclass: this lets ``dataclasses.fields`` accept ``cls``/``self``.
        __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None = None, **overrides: Any) -> Any:
        """Build from a mapping (a YAML block); unknown keys raise ``ValueError``."""
        merged = {**(values or {}), **overrides}
        checks.check_keys(merged, [f.name for f in dataclasses.fields(cls)], cls.OWNER)
        return cls(**merged)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, dicts, scalars) that ``from_dict`` turns back into this config."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.to_dict() if isinstance(value, ConfigMixin) else checks.thaw(value)
        return out


def sub_config(value: object, kind: type[ConfigMixin], name: str) -> Any:
    """A nested config given as its dataclass or as a plain mapping (a YAML block)."""
    if isinstance(value, kind):
        return value
    if isinstance(value, Mapping):
        return kind.from_dict(value)
    raise TypeError(f"{name} must be a dict or a {kind.__name__}, got {type(value).__name__}")


@dataclasses.dataclass(frozen=True)
class FieldConfig(ConfigMixin):
    """Where the obstacle field comes from.

    Args:
        kind: A generator of :data:`uav_dispatch.world.GENERATORS` (``"uniform"``,
            ``"clustered"``, ``"city"``, ``"rooms"``), ``"ascii"`` (the map in ``ascii``),
            ``"movingai"`` (the ``.map`` file at ``path``) or ``"map"`` (the shipped benchmark
            map named ``map``, see :func:`uav_dispatch.world.map_names`).
        params: The generator's keyword arguments (``height``, ``width``, ...; not ``seed``).
            Omitted for ``"uniform"``: the paper's 10x10 field with 20 obstacles.
        seed: Seed of a fixed generated field (used when ``regenerate`` is false).
        regenerate: Draw a new field at every reset from the environment's ``np_random``
            (generator kinds only); otherwise the field is fixed and its oracle is built once.
        ascii: The map for ``kind="ascii"`` (``.`` free, ``@``/``#`` obstacle).
        path: The MovingAI ``.map`` file for ``kind="movingai"``.
        map: The name of a shipped map for ``kind="map"`` (for example ``"Berlin_1_256"``).
        engine: The oracle engine (:class:`uav_dispatch.planner.Oracle`); ``"auto"`` keeps
            Floyd-Warshall for fixed fields of up to 4,096 free cells
            (:func:`uav_dispatch.sim.routes.engine_for`).
        oracle_cache: A folder where the prepared oracle of each field is saved and loaded
            again (``Oracle.save`` / ``Oracle.load``, by a hash of the grid), so that parallel
            env workers and repeated runs prepare a city map once; ``None``: not saved;
            ``"default"``: the user cache folder (:func:`uav_dispatch.world.atomic.user_cache_dir`:
            ``$UAV_DISPATCH_CACHE``, else ``$XDG_CACHE_HOME/uav-dispatch``, else
            ``~/.cache/uav-dispatch``), resolved when the field is first used. The demand-site
            trees of ``incidents.sites`` are kept in the same folder.
    """

    OWNER: ClassVar[str] = "field"

    kind: FieldKind = "uniform"
    params: Any = None
    seed: int | None = 0
    regenerate: bool = False
    ascii: str | None = None
    path: str | None = None
    map: str | None = None
    engine: Engine = "auto"
    oracle_cache: str | None = None

    def __post_init__(self) -> None:
        kind = checks.check_literal(self.kind, FieldKind, "field.kind")
        checks.check_literal(self.engine, Engine, "field.engine")
        checks.check_bool(self.regenerate, "field.regenerate")
        checks.check_optional_str(self.ascii, "field.ascii")
        checks.check_optional_str(self.path, "field.path")
        checks.check_optional_str(self.map, "field.map")
        checks.check_optional_str(self.oracle_cache, "field.oracle_cache")
        generated = kind in GENERATORS
        params = self.params
        if params is None:
            params = PAPER_SMALL_FIELD if kind == "uniform" else {}
        if isinstance(params, tuple):  # already frozen (dataclasses.replace)
            params = dict(params)
        checks.check_keys(params, _generator_args(kind) if generated else [], "field.params")
        if "seed" in params:
            raise ValueError("field.params must not hold 'seed': use field.seed")
        object.__setattr__(self, "params", tuple(sorted(checks.freeze(dict(params)).items())))
        if self.seed is not None:
            checks.check_int(self.seed, "field.seed", minimum=0)
        if generated:
            self._check_generated()
        else:
            self._check_loaded(kind)
        self.sample()  # builds (and caches) the field: bad generator arguments fail here

    def _check_generated(self) -> None:
        for source in LOADED_SOURCES.values():
            if getattr(self, source) is not None:
                raise ValueError(f"field.{source} is not used with kind {self.kind!r}")
        if not self.regenerate and self.seed is None:
            raise ValueError(
                "field.seed must be an integer for a fixed generated field "
                "(or set field.regenerate to true)"
            )

    def _check_loaded(self, kind: str) -> None:
        if self.regenerate:
            raise ValueError(f"field.regenerate needs a generator kind, not {kind!r}")
        for loaded, source in LOADED_SOURCES.items():
            given = getattr(self, source) is not None
            if loaded == kind and not given:
                raise ValueError(f"field.{source} is required for kind {kind!r}")
            if loaded != kind and given:
                raise ValueError(f"field.{source} is not used with kind {kind!r}")

    @property
    def cache_folder(self) -> str | None:
        """``oracle_cache`` with ``"default"`` resolved to the user cache folder now."""
        if self.oracle_cache == "default":
            return str(user_cache_dir())
        return self.oracle_cache

    @property
    def kwargs(self) -> dict[str, Any]:
        """The generator arguments as a dict (lists come back as tuples)."""
        return dict(self.params)

    def to_dict(self) -> dict[str, Any]:
        """Plain data; ``params`` as a dict."""
        out = super().to_dict()
        out["params"] = {key: checks.thaw(value) for key, value in self.params}
        return out

    def sample(self) -> Field:
        """The fixed field, or for ``regenerate`` an example drawn with seed 0 (cached)."""
        return _build_fixed(self)

    def build(self, rng: np.random.Generator | None = None) -> Field:
        """The field of one episode: the fixed field, or a new one drawn from ``rng``."""
        if not self.regenerate:
            return _build_fixed(self)
        if rng is None:
            raise ValueError("field.regenerate needs a random generator to draw the field")
        return make_field(self.kind, **self.kwargs, seed=rng)


@functools.lru_cache(maxsize=64)
def _build_fixed(config: FieldConfig) -> Field:
    if config.kind == "ascii":
        return Field.from_ascii(config.ascii, name="ascii")  # type: ignore[arg-type]
    if config.kind == "movingai":
        try:
            return Field.from_movingai(Path(config.path))  # type: ignore[arg-type]
        except OSError as error:
            # Named as the key to fix (a scenario file's reader adds the file).
            reason = error.strerror or type(error).__name__
            raise ValueError(f"field.path {config.path!r} cannot be read: {reason}") from None
    if config.kind == "map":
        return Field.from_map(config.map)  # type: ignore[arg-type]
    seed = 0 if config.regenerate else config.seed
    return make_field(config.kind, **config.kwargs, seed=seed)


def _generator_args(kind: str) -> list[str]:
    return [name for name in inspect.signature(GENERATORS[kind]).parameters if name != "seed"]


@dataclasses.dataclass(frozen=True)
class UavConfig(ConfigMixin):
    """The UAVs: how many, how fast, where they live, what they do after a service.

    Args:
        n_uavs: Number of UAVs K (>= 1, at most the number of free cells).
        speeds: One speed for all or one per UAV, in cells per unit time (> 0).
        bases: ``"random"`` (K distinct free cells drawn at every reset) or one base per UAV,
            each a cell index or ``(row, col)`` (fixed fields only).
        after_service: ``"return"`` to base (interruptible) or ``"stay"`` where the service was.
    """

    OWNER: ClassVar[str] = "uavs"

    n_uavs: int = 3
    speeds: float | tuple[float, ...] = 1.0
    bases: str | tuple[CellSpec, ...] = "random"
    after_service: AfterService = "return"

    def __post_init__(self) -> None:
        k = checks.check_int(self.n_uavs, "n_uavs", minimum=1)
        checks.check_literal(self.after_service, AfterService, "after_service")
        if isinstance(self.speeds, (list, tuple, np.ndarray)):
            if len(self.speeds) != k:
                raise ValueError(f"speeds has {len(self.speeds)} entries for n_uavs={k}")
            speeds: float | tuple[float, ...] = tuple(
                checks.check_real(s, f"speeds[{i}]", 0.0, strict=True)
                for i, s in enumerate(self.speeds)
            )
        else:
            speeds = checks.check_real(self.speeds, "speeds", 0.0, strict=True)
        object.__setattr__(self, "speeds", speeds)
        if isinstance(self.bases, str):
            if self.bases != "random":
                raise ValueError(f"bases must be 'random' or a list of cells, got {self.bases!r}")
        elif isinstance(self.bases, (list, tuple, np.ndarray)):  # an array like speeds
            if isinstance(self.bases, np.ndarray) and self.bases.ndim not in (1, 2):
                raise ValueError(
                    f"bases must be K cell indices or a (K, 2) array of (row, col), "
                    f"got an array of shape {self.bases.shape}"
                )
            if len(self.bases) != k:
                raise ValueError(f"bases has {len(self.bases)} entries for n_uavs={k}")
            bases = tuple(
                checks.check_cell_spec(b, f"bases[{i}]") for i, b in enumerate(self.bases)
            )
            object.__setattr__(self, "bases", bases)
        else:
            raise TypeError(f"bases must be 'random' or a list of cells, got {self.bases!r}")

    def speed_array(self) -> np.ndarray:
        """Read-only float64 ``(K,)`` speeds."""
        speeds = np.broadcast_to(np.asarray(self.speeds, dtype=np.float64), (self.n_uavs,))
        out = np.array(speeds)
        out.setflags(write=False)
        return out

    def check_field(self, field: Field) -> None:
        """Check the UAVs fit ``field``: K free cells, fixed bases inside and free."""
        if self.n_uavs > field.n_free:
            raise ValueError(
                f"n_uavs={self.n_uavs} is more than the {field.n_free} free cells of {field!r}"
            )
        if isinstance(self.bases, tuple):
            for i, spec in enumerate(self.bases):
                cell = checks.resolve_cell(spec, field.shape, f"bases[{i}]")
                field.check_free(cell, f"bases[{i}]")

    def draw_bases(self, field: Field, rng: np.random.Generator) -> np.ndarray:
        """The base cells of one episode (``int64 (K,)``): fixed, or K distinct free cells."""
        if isinstance(self.bases, tuple):
            return np.array(
                [checks.resolve_cell(b, field.shape, "bases") for b in self.bases], dtype=np.int64
            )
        self.check_field(field)
        return rng.choice(field.free_cells, size=self.n_uavs, replace=False).astype(np.int64)


@dataclasses.dataclass(frozen=True)
class Hotspot(ConfigMixin):
    """A disc of cells where incidents are more likely.

    Args:
        cell: Centre, a cell index or ``(row, col)``.
        radius: Cells whose centre lies within this Euclidean distance of the centre's belong.
        weight: Added to the sampling weight of each free cell of the disc.
    """

    OWNER: ClassVar[str] = "incidents.hotspots[]"

    cell: CellSpec = 0
    radius: float = 2.0
    weight: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "cell", checks.check_cell_spec(self.cell, "hotspot.cell"))
        # Stored as floats: an integer weight beside float ones must not make an int array.
        object.__setattr__(self, "radius", checks.check_real(self.radius, "hotspot.radius", 0.0))
        object.__setattr__(self, "weight", checks.check_real(self.weight, "hotspot.weight", 0.0))


@dataclasses.dataclass(frozen=True)
class SitesConfig(ConfigMixin):
    """Demand sites: the finite set of cells incidents are drawn from.

    Each site gets one exact single-target tree (:mod:`uav_dispatch.planner.site_trees`), so
    every dispatch ETA toward an incident, and every next hop of a flight to it, is a look-up.

    Args:
        count: Draw this many distinct free cells (uniformly, with ``seed``); or
        cells: The sites themselves, each a cell index or ``(row, col)``.
        seed: Seed of the drawn sites (``count`` only).
        weights: ``"hotspots"``: an incident lands at site ``s`` with probability
            proportional to the cell weight of ``s`` (``background_weight`` plus the covering
            hotspots' weights, as for incidents anywhere); ``"uniform"``: every site alike.
    """

    OWNER: ClassVar[str] = "incidents.sites"

    count: int | None = None
    cells: tuple[CellSpec, ...] | None = None
    seed: int = 0
    weights: SiteWeights = "hotspots"

    def __post_init__(self) -> None:
        checks.check_literal(self.weights, SiteWeights, "incidents.sites.weights")
        checks.check_int(self.seed, "incidents.sites.seed", minimum=0)
        if (self.count is None) == (self.cells is None):
            raise ValueError("incidents.sites needs exactly one of count and cells")
        if self.count is not None:
            checks.check_int(self.count, "incidents.sites.count", minimum=1)
        else:
            if not isinstance(self.cells, (list, tuple)) or not self.cells:
                raise TypeError("incidents.sites.cells must be a non-empty list of cells")
            cells = tuple(
                checks.check_cell_spec(c, f"incidents.sites.cells[{i}]")
                for i, c in enumerate(self.cells)
            )
            object.__setattr__(self, "cells", cells)

    @property
    def n_sites(self) -> int:
        """The number of sites."""
        return int(self.count) if self.count is not None else len(self.cells or ())

    def cells_on(self, field: Field) -> np.ndarray:
        """The site cells on ``field`` (int64, read-only): the drawn ones sorted, the listed
        ones in their order.

        Raises:
            ValueError: More sites than free cells; a listed site outside the grid, on an
                obstacle or listed twice (the message names it).
        """
        return _site_cells(self, field)


@functools.lru_cache(maxsize=16)
def _site_cells(config: SitesConfig, field: Field) -> np.ndarray:
    if config.count is not None:
        if config.count > field.n_free:
            raise ValueError(
                f"incidents.sites.count={config.count} is more than the {field.n_free} free "
                f"cells of {field!r}"
            )
        rng = np.random.default_rng(config.seed)
        cells = np.sort(rng.choice(field.free_cells, size=config.count, replace=False))
    else:
        assert config.cells is not None
        out = []
        for i, spec in enumerate(config.cells):
            name = f"incidents.sites.cells[{i}]"
            cell = checks.resolve_cell(spec, field.shape, name)
            if field.obstacles.flat[cell]:
                row, col = divmod(cell, field.width)
                raise ValueError(f"{name} = cell {cell} (row {row}, col {col}) is an obstacle")
            out.append(cell)
        cells = np.array(out, dtype=np.int64)
        if np.unique(cells).size != cells.size:
            raise ValueError("incidents.sites.cells lists a cell twice")
    cells = cells.astype(np.int64)
    cells.setflags(write=False)
    return cells


def _as_sites(value: object) -> SitesConfig | None:
    if value is None or isinstance(value, SitesConfig):
        return value
    if isinstance(value, Mapping):
        return SitesConfig.from_dict(value)
    if isinstance(value, (list, tuple)):
        return SitesConfig(cells=tuple(value))
    raise TypeError(
        "incidents.sites must be a dict ({count: N, seed: S, weights: hotspots}) or a list "
        f"of cells, got {type(value).__name__}"
    )


@dataclasses.dataclass(frozen=True)
class IncidentConfig(ConfigMixin):
    """The incident stream of an episode.

    Args:
        rate: Poisson arrival rate, incidents per unit time (> 0).
        n_incidents: Incidents per episode (>= 1); one dispatch decision each.
        service_time: Mean time a UAV spends at an incident (>= 0).
        service_distribution: ``"constant"``, ``"exponential"`` (with that mean) or
            ``"uniform"`` on ``[0, 2 * service_time]``.
        hotspots: Discs of extra weight (:class:`Hotspot`, or dicts / ``[cell, radius,
            weight]`` lists). A free cell is drawn with probability proportional to
            ``background_weight + sum of the weights of the hotspots covering it``.
        background_weight: Weight of every free cell (>= 0).
        sites: Draw incidents from a finite set of demand sites (:class:`SitesConfig`, or
            its dict, or a list of cells) instead of from every free cell; ``None``: anywhere.
    """

    OWNER: ClassVar[str] = "incidents"

    rate: float = 0.2
    n_incidents: int = 50
    service_time: float = 1.0
    service_distribution: ServiceDistribution = "constant"
    hotspots: tuple[Hotspot, ...] = ()
    background_weight: float = 1.0
    sites: SitesConfig | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "sites", _as_sites(self.sites))
        rate = checks.check_real(self.rate, "incidents.rate", 0.0, strict=True)
        object.__setattr__(self, "rate", rate)
        n = checks.check_int(self.n_incidents, "incidents.n_incidents", minimum=1)
        check_memory(
            n * INCIDENT_BYTES,
            f"incidents.n_incidents={n}: the incident stream",
            hint="use fewer incidents per episode",
        )
        service = checks.check_real(self.service_time, "incidents.service_time", 0.0)
        object.__setattr__(self, "service_time", service)
        checks.check_literal(
            self.service_distribution, ServiceDistribution, "incidents.service_distribution"
        )
        background = checks.check_real(self.background_weight, "incidents.background_weight", 0.0)
        object.__setattr__(self, "background_weight", background)
        if not isinstance(self.hotspots, (list, tuple)):
            raise TypeError(
                f"incidents.hotspots must be a list, got {type(self.hotspots).__name__}"
            )
        spots = tuple(_as_hotspot(h, i) for i, h in enumerate(self.hotspots))
        object.__setattr__(self, "hotspots", spots)
        if self.background_weight == 0 and not any(h.weight > 0 for h in spots):
            raise ValueError("incidents.background_weight is 0 and no hotspot has a weight > 0")

    def to_dict(self) -> dict[str, Any]:
        """Plain data; hotspots as dicts."""
        out = super().to_dict()
        out["hotspots"] = [h.to_dict() for h in self.hotspots]
        out["sites"] = None if self.sites is None else self.sites.to_dict()
        return out

    def check_field(self, shape: tuple[int, int]) -> None:
        """Check that every hotspot centre lies inside a grid of ``shape``."""
        for i, spot in enumerate(self.hotspots):
            checks.resolve_cell(spot.cell, shape, f"incidents.hotspots[{i}].cell")

    def check_sites(self, field: Field, regenerate: bool = False) -> None:
        """Check the demand sites on ``field`` (inside, free, distinct) and that their trees
        fit in memory, before anything is allocated (the error names the estimate)."""
        if self.sites is None:
            return
        if regenerate:
            raise ValueError("incidents.sites need a fixed field (field.regenerate is true)")
        check_tree_memory(self.sites.n_sites, field)
        self.sites.cells_on(field)


def expected_end(incidents: IncidentConfig) -> float:
    """The expected time of the last arrival plus one service per incident: the magnitude
    the episode's clock reaches (``inf`` if it overflows)."""
    with np.errstate(over="ignore"):
        return float(
            np.float64(incidents.n_incidents) * (1.0 / incidents.rate + incidents.service_time)
        )


def check_time_resolution(incidents: IncidentConfig, uavs: UavConfig) -> None:
    """``ValueError`` unless float64 times near the episode's expected end still resolve
    :data:`TIME_RESOLUTION` of the shortest flight (one cell at the fastest speed).

    A tiny ``incidents.rate`` (or huge service times) puts the clock where float64 times are
    spaced wider than a flight takes: every response time would come out as 0.
    """
    end = expected_end(incidents)
    shortest = 1.0 / float(uavs.speed_array().max())
    spacing = float(np.spacing(end)) if np.isfinite(end) else float("inf")
    if spacing <= TIME_RESOLUTION * shortest:
        return
    if spacing <= TIME_RESOLUTION:
        # At one cell per time unit the clock would resolve flights: the speed is to blame.
        fastest = float(uavs.speed_array().max())
        raise ValueError(
            f"speeds: the fastest speed, {fastest:g} cells per time unit, flies a cell in "
            f"{shortest:.3g} time units, finer than float64 times resolve near the episode's "
            f"end (t={end:.3g}, {spacing:.3g} apart): use speeds of at most "
            f"{TIME_RESOLUTION / spacing:.3g} (or a shorter episode: a higher incidents.rate)"
        )
    raise ValueError(
        f"incidents.rate={incidents.rate:g} (n_incidents={incidents.n_incidents}, "
        f"service_time={incidents.service_time:g}): the episode would end near t={end:.3g}, "
        f"where float64 times are {spacing:.3g} apart, too coarse for a flight of one cell "
        f"({shortest:.3g} time units at the fastest speed) to register; raise the rate, "
        "shorten the service time or use fewer incidents"
    )


def _as_hotspot(value: object, index: int) -> Hotspot:
    name = f"incidents.hotspots[{index}]"
    if isinstance(value, Hotspot):
        return value
    if isinstance(value, Mapping):
        checks.check_keys(value, ["cell", "radius", "weight"], name)
        return Hotspot(**value)
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return Hotspot(cell=value[0], radius=value[1], weight=value[2])
    raise TypeError(f"{name} must be a dict or a [cell, radius, weight] list, got {value!r}")


@dataclasses.dataclass(frozen=True)
class ScenarioConfig(ConfigMixin):
    """What both simulators share: the field, the incident stream and the UAVs.

    The dispatch env's :class:`~uav_dispatch.envs.config.DispatchConfig` and the flight
    simulator's :class:`FlightConfig` extend it; every key is a top-level keyword (the UAV
    options too), the sub-configs ``field`` and ``incidents`` are nested dicts (a nested dict
    *replaces* the default sub-config, it is not merged with it).

    Args:
        field: The field (:class:`FieldConfig` or its dict).
        incidents: The incident stream (:class:`IncidentConfig` or its dict).
        n_uavs: Number of UAVs K.
        speeds: One speed, or one per UAV (cells per unit time).
        bases: ``"random"`` or one cell (index or ``[row, col]``) per UAV.
        after_service: ``"return"`` to base (interruptible) or ``"stay"``.
    """

    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    incidents: IncidentConfig = dataclasses.field(default_factory=IncidentConfig)
    n_uavs: int = 3
    speeds: float | tuple[float, ...] = 1.0
    bases: str | tuple[CellSpec, ...] = "random"
    after_service: AfterService = "return"

    OWNER: ClassVar[str] = "ScenarioConfig"

    def __post_init__(self) -> None:
        object.__setattr__(self, "field", sub_config(self.field, FieldConfig, "field"))
        incidents = sub_config(self.incidents, IncidentConfig, "incidents")
        object.__setattr__(self, "incidents", incidents)
        uavs = self.uavs  # validates n_uavs, speeds, bases, after_service
        object.__setattr__(self, "speeds", uavs.speeds)
        object.__setattr__(self, "bases", uavs.bases)
        sample = self.field.sample()
        self.check_field_size(sample)
        if self.field.regenerate and isinstance(uavs.bases, tuple):
            raise ValueError(
                "bases: fixed bases need a fixed field (field.regenerate is true); "
                "use bases: random"
            )
        uavs.check_field(sample)
        incidents.check_field(sample.shape)
        incidents.check_sites(sample, self.field.regenerate)
        check_time_resolution(incidents, uavs)

    def check_field_size(self, field: Field) -> None:
        """Hook for simulators with a size limit (none here)."""

    @property
    def uavs(self) -> UavConfig:
        """The UAV options as a :class:`UavConfig`."""
        return UavConfig(self.n_uavs, self.speeds, self.bases, self.after_service)


@dataclasses.dataclass(frozen=True)
class FlightConfig(ScenarioConfig):
    """The flight simulator (:class:`~uav_dispatch.sim.flight_state.FlightState`): a scenario
    flown in time steps.

    Args:
        dt: Time step (time units); a UAV moves at most ``speed * dt`` cells per step.
        arrival_radius: A UAV has reached its incident within this distance of its centre
            (cells).
        min_separation: Two UAVs closer than this are in conflict (0: not checked).
    """

    dt: float = 0.5
    arrival_radius: float = 0.3
    min_separation: float = 0.0

    OWNER: ClassVar[str] = "FlightConfig"

    def __post_init__(self) -> None:
        super().__post_init__()
        checks.check_real(self.dt, "dt", 0.0, strict=True)
        checks.check_real(self.arrival_radius, "arrival_radius", 0.0, strict=True)
        checks.check_real(self.min_separation, "min_separation", 0.0)
        field = self.field.sample()
        check_memory(
            self.n_uavs * field.n_cells * FLIGHT_BYTES_PER_UAV_CELL,
            f"n_uavs={self.n_uavs} on the {field.height}x{field.width} field: the flight "
            "simulator's distance table",
            hint="use fewer UAVs or a smaller field",
        )
        self._check_step(field)

    def _check_step(self, field: Field) -> None:
        """``ValueError`` if a move can never happen: shorter than the position lattice
        resolves, or longer at full speed than the field's diagonal (it always leaves)."""
        speeds = self.uavs.speed_array()
        shortest, longest = float(speeds.min()) * self.dt, float(speeds.max()) * self.dt
        if shortest * LATTICE < 1:
            raise ValueError(
                f"dt={self.dt:g}: a step of speed * dt = {shortest:.3g} cells is below the "
                f"position resolution of 1/{LATTICE} cell, the UAV would never move; raise dt"
            )
        diagonal = float(np.hypot(field.height, field.width))
        if longest > diagonal:
            raise ValueError(
                f"dt={self.dt:g}: a step of speed * dt = {longest:.3g} cells is longer than "
                f"the {field.height}x{field.width} field's diagonal ({diagonal:.3g} cells), so "
                "every full-speed move leaves the field and is blocked; lower dt"
            )

    def check_field_size(self, field: Field) -> None:
        """The lattice positions of the flight kernels bound the field's sides."""
        if max(field.shape) > MAX_SIDE:
            raise ValueError(
                f"field: the fleet env supports sides up to {MAX_SIDE} cells, got {field.shape}"
            )
