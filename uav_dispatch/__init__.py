"""uav-dispatch: multi-UAV dispatch environments over obstacle fields with an exact oracle.

``import uav_dispatch`` registers the Gymnasium ids (``uav_dispatch/Dispatch-v0`` and the rows
of :data:`uav_dispatch.envs.registry.ENV_SPECS`) and nothing heavier: the names below load
their modules on first use, so ``import uav_dispatch.world`` does not compile or import numba.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from uav_dispatch.envs.registry import register_envs
from uav_dispatch.lazy import lazy_getattr

#: The package version (the one place it is written; ``pyproject.toml`` reads it).
__version__ = "0.2.0"

register_envs()

#: Public name -> module that defines it (loaded on first attribute access).
_EXPORTS: dict[str, str] = {
    "Dispatch": "uav_dispatch.planner",
    "Field": "uav_dispatch.world",
    "Oracle": "uav_dispatch.planner",
    "fleet_v0": "uav_dispatch.fleet_v0",
    "make_field": "uav_dispatch.world",
}

if TYPE_CHECKING:
    from uav_dispatch import fleet_v0
    from uav_dispatch.planner import Dispatch, Oracle
    from uav_dispatch.world import Field, make_field

__all__ = ["Dispatch", "Field", "Oracle", "__version__", "fleet_v0", "make_field"]


__getattr__ = lazy_getattr("uav_dispatch", _EXPORTS)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
