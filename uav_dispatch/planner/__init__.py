"""Planner layer: exact visibility, Floyd-Warshall, single-target searches and the oracle.

Kernels are plain numba functions on arrays; :class:`Oracle` holds the state and calls them.
"""

from uav_dispatch.planner.dijkstra import dense_dijkstra
from uav_dispatch.planner.floyd_warshall import floyd_warshall
from uav_dispatch.planner.oracle import Dispatch, Oracle, check_fleet, field_hash
from uav_dispatch.planner.paths import path_from_distances, reconstruct_path
from uav_dispatch.planner.visibility import cells_see, free_visibility_graph, visibility_graph
from uav_dispatch.planner.visibility_search import VisibilityTable, build_runs

__all__ = [
    "Dispatch",
    "Oracle",
    "VisibilityTable",
    "build_runs",
    "cells_see",
    "check_fleet",
    "dense_dijkstra",
    "field_hash",
    "floyd_warshall",
    "free_visibility_graph",
    "path_from_distances",
    "reconstruct_path",
    "visibility_graph",
]
