"""uav-dispatch: multi-UAV dispatch environments over obstacle fields with an exact oracle."""

from uav_dispatch.world import Field

__version__ = "0.1.0"

__all__ = ["Field", "__version__"]
