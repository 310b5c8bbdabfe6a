"""Exact visibility between cell centres and the weight matrix ``W`` of the cost model.

Two free cells see each other when the closed segment between their centres meets no closed
obstacle square. The test is done in exact integer arithmetic: coordinates are doubled so that
centres sit on odd integers and square edges on even ones, and for every column the segment
crosses, the exact range of rows it touches (both rows when it passes through a corner) is
checked against a per-column prefix sum of obstacles. No tolerance can flip a touching case.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import DTypeLike

from uav_dispatch.planner.threads import parallel_and_serial, run_serially
from uav_dispatch.world import Field


@nb.njit(cache=True)
def _strip_clear(
    lines: np.ndarray, box: np.ndarray, a0: int, b0: int, a1: int, b1: int
) -> bool:  # pragma: no cover - compiled
    """Whether the segment from cell ``(a0, b0)`` to ``(a1, b1)`` touches no obstacle.

    ``a`` is the coordinate walked strip by strip (the longer axis, ``a0 < a1``), ``b`` the
    other one; ``lines[a, b]`` counts obstacles in strip ``a`` with index below ``b`` and
    ``box[a, b]`` those with both indices below.

    In doubled coordinates (centres on odd integers, square edges on even ones) the segment
    is ``y(x) = y0 + (x - x0) dy / dx``. The closed square of line ``b`` spans
    ``[2b, 2b + 2]``, so inside strip ``a`` the segment touches lines
    ``ceil(y_left / 2) - 1 .. floor(y_right / 2)`` (for ``dy >= 0``; mirrored otherwise),
    which counts both lines when it passes exactly through a corner. ``y * dx`` at each strip
    boundary is an integer; its quotient and remainder by ``2 dx`` are carried from strip to
    strip with additions only, since a slope of at most 1 moves the quotient by at most one.
    """
    lo_b = min(b0, b1)
    hi_b = max(b0, b1)
    # The segment never leaves the cells' bounding box: no obstacle there means visible.
    if box[a1 + 1, hi_b + 1] - box[a0, hi_b + 1] - box[a1 + 1, lo_b] + box[a0, lo_b] == 0:
        return True
    dx = 2 * (a1 - a0)
    dy = 2 * (b1 - b0)
    period = 2 * dx
    step = 2 * dy
    # y * dx at the first strip boundary, x = 2 a0 + 2, one unit right of the centre.
    y_dx = (2 * b0 + 1) * dx + dy
    quotient = y_dx // period
    remainder = y_dx - quotient * period
    # At the starting centre y = 2 b0 + 1, so floor(y / 2) = b0 and ceil(y / 2) - 1 = b0.
    prev_floor = b0
    prev_ceil_less = b0
    for a in range(a0, a1):
        floor_here = quotient
        ceil_less = quotient - (remainder == 0)
        if dy >= 0:
            lo, hi = prev_ceil_less, floor_here
        else:
            lo, hi = ceil_less, prev_floor
        if lines[a, hi + 1] != lines[a, lo]:
            return False
        prev_floor = floor_here
        prev_ceil_less = ceil_less
        # Branch-free carry: these comparisons are unpredictable, a select is not.
        remainder += step
        up = remainder >= period
        quotient += up
        remainder -= period * up
        down = remainder < 0
        quotient -= down
        remainder += period * down
    # The last strip ends at the target centre, on line b1.
    if dy >= 0:
        lo, hi = prev_ceil_less, b1
    else:
        lo, hi = b1, prev_floor
    return lines[a1, hi + 1] == lines[a1, lo]


@nb.njit(cache=True)
def _cells_see(
    by_col: np.ndarray,
    by_row: np.ndarray,
    box_cr: np.ndarray,
    box_rc: np.ndarray,
    r1: int,
    c1: int,
    r2: int,
    c2: int,
) -> bool:  # pragma: no cover - compiled
    """Closed-square visibility between the centres of cells ``(r1, c1)`` and ``(r2, c2)``."""
    if abs(c2 - c1) >= abs(r2 - r1):
        if c1 == c2:  # the same cell
            return True
        if c1 < c2:
            return _strip_clear(by_col, box_cr, c1, r1, c2, r2)
        return _strip_clear(by_col, box_cr, c2, r2, c1, r1)
    if r1 < r2:
        return _strip_clear(by_row, box_rc, r1, c1, r2, c2)
    return _strip_clear(by_row, box_rc, r2, c2, r1, c1)


@nb.njit(cache=True)
def _fill_row(
    tables: tuple,
    labels: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    out: np.ndarray,
    out_index: np.ndarray,
    a: int,
) -> None:  # pragma: no cover - compiled
    by_col, by_row, box_cr, box_rc = tables
    ra = rows[a]
    ca = cols[a]
    ia = out_index[a]
    for b in range(a + 1, rows.shape[0]):
        # Different components never see each other: skip the geometry.
        if labels[a] != labels[b]:
            continue
        rb = rows[b]
        cb = cols[b]
        if _cells_see(by_col, by_row, box_cr, box_rc, ra, ca, rb, cb):
            d = np.sqrt(float((ra - rb) ** 2 + (ca - cb) ** 2))
            ib = out_index[b]
            out[ia, ib] = d
            out[ib, ia] = d


def _visibility_impl(
    tables: tuple,
    labels: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
    out: np.ndarray,
    out_index: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Fill ``out[out_index[a], out_index[b]]`` with the centre distance of visible pairs.

    Vertex ``a`` is the cell ``(rows[a], cols[a])`` in component ``labels[a]``. ``out`` must
    arrive filled with ``inf`` and a zero diagonal. Each task takes rows ``p`` and
    ``m - 1 - p`` of the upper triangle, so that the threads get equal shares of work.
    """
    m = rows.shape[0]
    for p in nb.prange((m + 1) // 2):
        _fill_row(tables, labels, rows, cols, out, out_index, p)
        if m - 1 - p != p:
            _fill_row(tables, labels, rows, cols, out, out_index, m - 1 - p)


#: The parallel kernel and the same source compiled serially; the twin tests compare both.
_visibility_kernel, _visibility_kernel_serial = parallel_and_serial(_visibility_impl)
#: Below this many free cells the serial compile runs. Measured with
#: ``uav_dispatch/tools/benchmarks/crossover.py`` (load average 0.8-1.4): serial / parallel
#: 1.5-1.8 from 924 free cells in both conditions (idle, and the other core kept busy); below,
#: it won idle but lost up to 0.73 under the extra load (a sleeping worker beside a run of a
#: few milliseconds), so parallel starts at about a thousand.
VISIBILITY_SERIAL_BELOW = 1024


def _prefix_tables(
    obstacles: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Obstacle counts: per column and per row (1-D prefix), and 2-D prefix in both orders.

    Returns:
        ``(by_col, by_row, box_cr, box_rc)`` int32, the first four arguments of
        :func:`_cells_see`.
    """
    grid = obstacles.astype(np.int32)
    columns = np.ascontiguousarray(grid.T)
    return _line_prefix(columns), _line_prefix(grid), _box_prefix(columns), _box_prefix(grid)


def _line_prefix(lines: np.ndarray) -> np.ndarray:
    """``prefix[a, b]``: obstacles in line ``a`` with index below ``b``."""
    prefix = np.zeros((lines.shape[0], lines.shape[1] + 1), dtype=np.int32)
    prefix[:, 1:] = np.cumsum(lines, axis=1)
    return prefix


def _box_prefix(lines: np.ndarray) -> np.ndarray:
    """``box[a, b]``: obstacles with line index below ``a`` and index below ``b``."""
    box = np.zeros((lines.shape[0] + 1, lines.shape[1] + 1), dtype=np.int32)
    box[1:, 1:] = lines.cumsum(axis=0).cumsum(axis=1)
    return box


def _check_field(field: object) -> Field:
    if not isinstance(field, Field):
        raise TypeError(f"field must be a uav_dispatch.Field, got {type(field).__name__}")
    return field


def _check_dtype(dtype: DTypeLike) -> np.dtype:
    resolved = np.dtype(dtype)
    if resolved not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype must be float32 or float64, got {resolved}")
    return resolved


def free_visibility_graph(field: Field, dtype: DTypeLike = np.float32) -> np.ndarray:
    """The weight matrix restricted to free cells, in ``field.free_cells`` order.

    This is what the planner works on internally: obstacle cells have no edges, so leaving them
    out saves memory and time. Entry ``[a, b]`` refers to cells ``free_cells[a]`` and
    ``free_cells[b]``.

    Args:
        field: The obstacle field.
        dtype: ``float32`` (default, half the memory) or ``float64``.

    Returns:
        ``(n_free, n_free)`` C-contiguous matrix: 0 on the diagonal, the centre distance for
        pairs that see each other, ``inf`` otherwise.
    """
    field = _check_field(field)
    dtype = _check_dtype(dtype)
    cells = np.asarray(field.free_cells, dtype=np.int64)
    m = cells.shape[0]
    out = np.full((m, m), np.inf, dtype=dtype)
    np.fill_diagonal(out, 0.0)
    _fill(field, cells, out, np.arange(m, dtype=np.int64))
    return out


def visibility_graph(field: Field) -> np.ndarray:
    """The weight matrix ``W`` of the field over all cells (the cost model of ``docs/DESIGN.md``).

    ``W[i, i] = 0``; ``W[i, j]`` is the Euclidean distance between the centres of cells ``i``
    and ``j`` when both are free and see each other, ``inf`` otherwise (obstacle cells have no
    edges). Cells are numbered row-major from 0.

    Args:
        field: The obstacle field.

    Returns:
        ``(n_cells, n_cells)`` float64 matrix.

    Example:
        >>> from uav_dispatch import Field
        >>> W = visibility_graph(Field.from_ascii('''.@
        ...                                          ..'''))
        >>> W.round(3).tolist()
        [[0.0, inf, 1.0, inf], [inf, 0.0, inf, inf], [1.0, inf, 0.0, 1.0], [inf, inf, 1.0, 0.0]]
    """
    field = _check_field(field)
    n = field.n_cells
    out = np.full((n, n), np.inf, dtype=np.float64)
    np.fill_diagonal(out, 0.0)
    cells = np.asarray(field.free_cells, dtype=np.int64)
    _fill(field, cells, out, cells)
    return out


def _fill(field: Field, cells: np.ndarray, out: np.ndarray, out_index: np.ndarray) -> None:
    rows, cols = np.divmod(cells, field.width)
    labels = np.ascontiguousarray(field.components[cells])
    kernel = _visibility_kernel
    if run_serially(cells.shape[0], VISIBILITY_SERIAL_BELOW):
        kernel = _visibility_kernel_serial
    kernel(_prefix_tables(field.obstacles), labels, rows, cols, out, out_index)


def cells_see(field: Field, a: int, b: int) -> bool:
    """Whether free cells ``a`` and ``b`` see each other (the closed-square rule)."""
    field = _check_field(field)
    a = field.check_free(a, "a")
    b = field.check_free(b, "b")
    (r1, c1), (r2, c2) = divmod(a, field.width), divmod(b, field.width)
    return bool(_cells_see(*_prefix_tables(field.obstacles), r1, c1, r2, c2))
