"""Exact single-source visibility: every free cell a cell sees, in one sweep.

The rule is the one of :mod:`uav_dispatch.planner.visibility`: two free cells see each other
when the closed segment between their centres meets no closed obstacle square. Instead of one
test per pair, the sweep walks the eight octants around the source column by column and keeps
the set of ray slopes that no obstacle met so far blocks (shadow casting). Every slope is a
fraction of small integers and every comparison is an integer cross-multiplication, so the
sweep is exact; the tests compare it with ``_cells_see`` and with the Fraction twin in
:mod:`uav_dispatch.planner.reference_visibility`.

Geometry of one octant (source centre at the origin, ``x >= 1`` the major offset,
``0 <= y <= x`` the minor one, both in cells). The segment to the centre of target ``(x, y)``
has slope ``s = y / x``. An obstacle square ``(ox, oy)`` spans
``[ox - 1/2, ox + 1/2] x [oy - 1/2, oy + 1/2]``;
the closed ray of slope ``s`` meets it exactly when ``s`` lies in the closed interval
``[(2 oy - 1) / (2 ox + 1), (2 oy + 1) / (2 ox - 1)]`` (``oy >= 1``; for ``oy = 0`` the lower end
is negative). It meets it before the target's centre when ``ox < x`` (the square ends at
``ox + 1/2 <= x - 1/2``) and after it when ``ox > x``. In the target's own column the segment only
covers ``y - s/2 .. y`` over ``x - 1/2 .. x``, which touches a neighbouring square only on the
diagonal ``s = 1`` (the corner of ``(x, x - 1)``). In column 0 only ``(0, 1)`` touches a ray of
the octant, again only ``s = 1``. So ``(x, y)`` is visible exactly when ``y / x`` is in none of the
intervals of obstacles in columns ``1 .. x - 1``, and neither of those two diagonal cases applies.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from uav_dispatch.planner.reference_visibility import cells_see_reference
from uav_dispatch.world import Field

# One open slope interval: numerator and denominator of its low and high end and whether each
# end is included. Stored as rows of an int64 array.
_LN, _LD, _LC, _HN, _HD, _HC = range(6)
_OCTANTS = np.array(
    # (swap, sign_major, sign_minor): swap = 0 walks columns, 1 walks rows.
    [
        [0, 1, 1],
        [0, 1, -1],
        [0, -1, 1],
        [0, -1, -1],
        [1, 1, 1],
        [1, 1, -1],
        [1, -1, 1],
        [1, -1, -1],
    ],
    dtype=np.int64,
)


@nb.njit(cache=True)
def _le(an: int, ad: int, bn: int, bd: int) -> bool:  # pragma: no cover - compiled
    """``an / ad <= bn / bd`` for positive denominators."""
    return an * bd <= bn * ad


@nb.njit(cache=True)
def _lt(an: int, ad: int, bn: int, bd: int) -> bool:  # pragma: no cover - compiled
    return an * bd < bn * ad


@nb.njit(cache=True)
def _inside(iv: np.ndarray, n: int, d: int) -> bool:  # pragma: no cover - compiled
    """Whether slope ``n / d`` lies in interval ``iv`` (with its open or closed ends)."""
    if iv[_LC]:
        if not _le(iv[_LN], iv[_LD], n, d):
            return False
    elif not _lt(iv[_LN], iv[_LD], n, d):
        return False
    if iv[_HC]:
        return _le(n, d, iv[_HN], iv[_HD])
    return _lt(n, d, iv[_HN], iv[_HD])


@nb.njit(cache=True)
def _push(out: np.ndarray, count: int, ln, ld, lc, hn, hd, hc):  # pragma: no cover - compiled
    """Append an interval unless it is empty (grows ``out`` when full); ``(out, count)``."""
    if _lt(hn, hd, ln, ld) or (not _lt(ln, ld, hn, hd) and not (lc and hc)):
        return out, count
    if count >= out.shape[0]:
        bigger = np.empty((2 * out.shape[0], 6), dtype=np.int64)
        bigger[:count] = out[:count]
        out = bigger
    out[count, _LN] = ln
    out[count, _LD] = ld
    out[count, _LC] = lc
    out[count, _HN] = hn
    out[count, _HD] = hd
    out[count, _HC] = hc
    return out, count + 1


@nb.njit(cache=True)
def _is_obstacle(obstacles: np.ndarray, r: int, c: int) -> bool:  # pragma: no cover - compiled
    # Squares outside the grid never touch a segment between two centres inside it.
    if r < 0 or c < 0 or r >= obstacles.shape[0] or c >= obstacles.shape[1]:
        return False
    return obstacles[r, c] != 0


@nb.njit(cache=True)
def _cell(r0: int, c0: int, swap: int, sm: int, sn: int, x: int, y: int):  # pragma: no cover
    """Grid ``(row, col)`` of octant offset ``(x, y)``."""
    if swap:
        return r0 + sm * x, c0 + sn * y
    return r0 + sn * y, c0 + sm * x


@nb.njit(cache=True)
def _octant(
    obstacles: np.ndarray,
    r0: int,
    c0: int,
    swap: int,
    sm: int,
    sn: int,
    out: np.ndarray,
    n: int,
    stamp: np.ndarray,
    mark: int,
) -> int:  # pragma: no cover - compiled
    """Append the cells visible in one octant to ``out[n:]`` (flat indices); return the new end.

    Cells on the octant's boundary rays may have come from a previous octant already: those
    carry ``stamp == mark`` and are skipped.

    ``cur`` holds the slope intervals still open after the columns walked so far, in
    increasing order; each column subtracts the closed intervals of its obstacles.
    """
    height, width = obstacles.shape
    if swap:
        x_max = (height - 1 - r0) if sm > 0 else r0
        y_max = (width - 1 - c0) if sn > 0 else c0
    else:
        x_max = (width - 1 - c0) if sm > 0 else c0
        y_max = (height - 1 - r0) if sn > 0 else r0
    cur = np.empty((16, 6), dtype=np.int64)
    nxt = np.empty((16, 6), dtype=np.int64)
    # Column 0: only the square (0, 1) touches a ray of the octant, and only at slope 1.
    r1, c1 = _cell(r0, c0, swap, sm, sn, 0, 1)
    cur, count = _push(cur, 0, 0, 1, 1, 1, 1, 0 if _is_obstacle(obstacles, r1, c1) else 1)
    for x in range(1, x_max + 1):
        if count == 0:
            break
        new_count = 0
        for k in range(count):
            iv = cur[k]
            # Minor offsets that this interval or an obstacle meeting it can reach (a superset).
            y_lo = max((iv[_LN] * x) // iv[_LD] - 1, 0)
            if y_lo > y_max:
                continue  # every later column lies further off the grid: drop the interval
            y_hi = min((iv[_HN] * x) // iv[_HD] + 1, x + 1, y_max)
            lo_n, lo_d, lo_c = iv[_LN], iv[_LD], iv[_LC]
            for y in range(y_lo, y_hi + 1):
                r, c = _cell(r0, c0, swap, sm, sn, x, y)
                if obstacles[r, c]:
                    bl_n, bl_d = 2 * y - 1, 2 * x + 1
                    bh_n, bh_d = 2 * y + 1, 2 * x - 1
                    # The closed blocker [bl, bh] against what is left of the interval.
                    if iv[_HC]:
                        meets = _le(bl_n, bl_d, iv[_HN], iv[_HD])
                    else:
                        meets = _lt(bl_n, bl_d, iv[_HN], iv[_HD])
                    if lo_c:
                        meets = meets and _le(lo_n, lo_d, bh_n, bh_d)
                    else:
                        meets = meets and _lt(lo_n, lo_d, bh_n, bh_d)
                    if meets:
                        nxt, new_count = _push(nxt, new_count, lo_n, lo_d, lo_c, bl_n, bl_d, 0)
                        lo_n, lo_d, lo_c = bh_n, bh_d, 0
                elif y <= x and _inside(iv, y, x):
                    if y == x:
                        # The diagonal grazes the corner of (x, x - 1) in the same column.
                        rd, cd = _cell(r0, c0, swap, sm, sn, x, x - 1)
                        if obstacles[rd, cd]:
                            continue
                    cell = r * width + c
                    if stamp[cell] != mark:
                        stamp[cell] = mark
                        out[n] = cell
                        n += 1
            nxt, new_count = _push(nxt, new_count, lo_n, lo_d, lo_c, iv[_HN], iv[_HD], iv[_HC])
        cur, nxt = nxt, cur
        count = new_count
    return n


@nb.njit(cache=True)
def visible_from(
    obstacles: np.ndarray, r0: int, c0: int, out: np.ndarray, stamp: np.ndarray, mark: int
) -> int:  # pragma: no cover - compiled
    """Every cell the free cell ``(r0, c0)`` sees (itself included) into ``out``; the count.

    ``out`` needs room for all cells of the grid. Cells on an octant boundary come from two
    octants: ``stamp`` (one int per cell, never equal to ``mark`` on entry for a cell not yet
    output in this call) removes the duplicates; the caller passes a fresh ``mark`` per call.
    """
    width = obstacles.shape[1]
    out[0] = r0 * width + c0
    stamp[out[0]] = mark
    n = 1
    for o in range(8):
        swap, sm, sn = _OCTANTS[o, 0], _OCTANTS[o, 1], _OCTANTS[o, 2]
        n = _octant(obstacles, r0, c0, swap, sm, sn, out, n, stamp, mark)
    return n


def visible_from_reference(field: Field, cell: int) -> set[int]:
    """Twin of :func:`visible_from`: the free cells ``cell`` sees, pair by pair in Fractions."""
    return {int(b) for b in field.free_cells if b == cell or cells_see_reference(field, cell, b)}
