"""uav-dispatch: multi-UAV dispatch environments over obstacle fields with an exact oracle."""

from uav_dispatch import envs as _envs  # noqa: F401  (registers the gymnasium ids)
from uav_dispatch.planner import Dispatch, Oracle
from uav_dispatch.world import Field

__version__ = "0.1.0"

__all__ = ["Dispatch", "Field", "Oracle", "__version__"]
