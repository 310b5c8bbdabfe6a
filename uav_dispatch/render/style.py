"""Colours and sizes of the paper's Figure 5 look, in one place.

Obstacles are dark squares on a light grid, sources (UAVs, bases) are green, the destination
is red, and shortest paths are lines through cell centres.
"""

from __future__ import annotations

#: Free cells.
FREE_COLOR = "#f7f7f2"
#: Obstacle squares.
OBSTACLE_COLOR = "#2f2f2f"
#: Cell boundaries (drawn only while cells are large enough to see them).
GRID_COLOR = "#cfcfc8"
#: Sources: the paper's green dots (UAV cells in a dispatch plot, bases in an env frame).
SOURCE_COLOR = "#2ca02c"
#: The destination: the paper's red dot (the incident being dispatched).
TARGET_COLOR = "#d62728"
#: Pending incidents that wait for a later decision.
INCIDENT_COLOR = "#ff9896"
#: The chosen UAV's path in a dispatch plot.
CHOSEN_COLOR = "#1f4fd6"
#: Every other reachable UAV's path in a dispatch plot.
OTHER_PATH_COLOR = "#6b8fb3"
#: The cross over a UAV that cannot reach the target (the paper's Figure 5a).
UNREACHABLE_COLOR = "#111111"
#: Per-UAV colours in env frames: matplotlib's tab10 without its green and red, which mean
#: sources and the destination here (cycled for larger fleets).
UAV_COLORS = (
    "#1f77b4",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
)
#: Fields with at most this many rows and columns get grid lines by default.
GRID_MAX_CELLS = 64


def uav_color(k: int) -> str:
    """The colour of UAV ``k`` (and of its path) in env frames."""
    return UAV_COLORS[k % len(UAV_COLORS)]
