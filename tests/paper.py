"""Test data from the seed paper: the Figure 1 field and its Figure 3 weight matrix."""

from __future__ import annotations

import math

import numpy as np

INF = math.inf
R2, R5 = math.sqrt(2), math.sqrt(5)

#: The paper's Figure 1: 16 grids, obstacles in its grids 2, 7, 8 and 10 (numbered from 1).
PAPER_FIELD = """
    .@..
    ..@@
    .@..
    ....
"""

#: The paper's Figure 3, row by row as printed (numbered from 1). Row 14 is printed with 15
#: entries: the missing one is the inf at column 11 (grids 11 and 14 do not see each other,
#: and the matrix is symmetric: row 11 has inf at column 14).
PAPER_W_ROWS = [
    [0, INF, INF, INF, 1, INF, INF, INF, 2, INF, INF, INF, 3, INF, INF, INF],
    [INF, 0, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF],
    [INF, INF, 0, 1, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF],
    [INF, INF, 1, 0, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF],
    [1, INF, INF, INF, 0, 1, INF, INF, 1, INF, INF, INF, 2, INF, INF, INF],
    [INF, INF, INF, INF, 1, 0, INF, INF, INF, INF, INF, INF, INF, INF, INF, INF],
    [INF, INF, INF, INF, INF, INF, 0, INF, INF, INF, INF, INF, INF, INF, INF, INF],
    [INF, INF, INF, INF, INF, INF, INF, 0, INF, INF, INF, INF, INF, INF, INF, INF],
    [2, INF, INF, INF, 1, INF, INF, INF, 0, INF, INF, INF, 1, INF, INF, INF],
    [INF, INF, INF, INF, INF, INF, INF, INF, INF, 0, INF, INF, INF, INF, INF, INF],
    [INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, 0, 1, INF, INF, 1, R2],
    [INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, 1, 0, INF, R5, R2, 1],
    [3, INF, INF, INF, 2, INF, INF, INF, 1, INF, INF, INF, 0, 1, 2, 3],
    [INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, R5, 1, 0, 1, 2],  # as printed
    [INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, 1, R2, 2, 1, 0, 1],
    [INF, INF, INF, INF, INF, INF, INF, INF, INF, INF, R2, 1, 3, 2, 1, 0],
]


def paper_matrix() -> np.ndarray:
    rows = [list(row) for row in PAPER_W_ROWS]
    assert len(rows[13]) == 15  # the printed typo, repaired here
    rows[13].insert(10, INF)
    return np.array(rows, dtype=float)


#: The paper's Figure 3 (4x4 field, obstacles in its grids 2, 7, 8, 10), 0-based, with the
#: missing entry of its printed row 14 restored (inf at column 11; the matrix is symmetric).
PAPER_W = paper_matrix()
