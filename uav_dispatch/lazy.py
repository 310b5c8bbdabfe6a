"""Names of a package that load their module on first use (PEP 562 ``__getattr__``).

The package ``__init__`` files use it so that ``import uav_dispatch`` (which registers the
Gymnasium ids) and ``import uav_dispatch.world`` import no numba kernels or matplotlib.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_getattr(package: str, exports: Mapping[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: ``exports`` maps each public name to the
    module that defines it; the value is imported on first access and kept in the package."""

    def load(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        loaded = importlib.import_module(module)
        # A name that is the module itself (``uav_dispatch.fleet_v0``) is that module.
        value = loaded if module == f"{package}.{name}" else getattr(loaded, name)
        vars(importlib.import_module(package))[name] = value
        return value

    return load
