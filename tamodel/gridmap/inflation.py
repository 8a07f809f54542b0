"""The planning grid: every cell that is not free, inflated (Chebyshev) by the robot size.

The planner reads `planning_blocked`, where unknown counts as occupied and everything
not free grows by ceil(inflation / resolution) cells in x and y (DESIGN §3).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from tamodel.gridmap.grid import OccupancyMap


def _dilate_axis(a: npt.NDArray[np.bool_], r: int, axis: int) -> npt.NDArray[np.bool_]:
    """1-D max filter of half-width r along one axis: a window sum over a cumulative sum."""
    n = a.shape[axis]
    shape = list(a.shape)
    shape[axis] = 1
    csum = np.concatenate(
        [np.zeros(shape, dtype=np.int64), np.cumsum(a, axis=axis, dtype=np.int64)], axis=axis
    )
    idx = np.arange(n)
    hi = np.minimum(idx + r + 1, n)
    lo = np.maximum(idx - r, 0)
    window = np.take(csum, hi, axis=axis) - np.take(csum, lo, axis=axis)
    return np.asarray(window > 0)


def inflate(blocked: npt.NDArray[np.bool_], radius_cells: int) -> npt.NDArray[np.bool_]:
    """Chebyshev dilation: a cell is blocked if any blocked cell is within radius_cells in x and y.

    The square kernel is separable, so two 1-D passes do it; cells past the map edge
    are not blocked (no wrap-around), so a wall at one edge never leaks to the other.
    """
    grid = np.asarray(blocked, dtype=bool)
    if grid.ndim != 2:
        raise ValueError(f"inflate needs a 2-D array, got shape {grid.shape}")
    if radius_cells < 0:
        raise ValueError(f"inflation radius must be >= 0 cells, got {radius_cells}")
    if radius_cells == 0 or grid.size == 0:
        return grid.copy()
    # a radius past the map's size blocks as much as the map's size does (and fits int64)
    radius_cells = min(radius_cells, max(grid.shape))
    return _dilate_axis(_dilate_axis(grid, radius_cells, 1), radius_cells, 0)


def inflation_cells(m: OccupancyMap, inflation_m: float) -> int:
    """Inflation radius in cells: ceil(inflation / resolution), tolerant of float noise."""
    if not math.isfinite(inflation_m) or inflation_m < 0:
        raise ValueError(f"inflation must be a finite number >= 0 m, got {inflation_m}")
    cells = inflation_m / m.resolution - 1e-9
    return max(0, math.ceil(min(cells, float(max(m.width, m.height)))))


def planning_blocked(m: OccupancyMap, inflation_m: float) -> npt.NDArray[np.bool_]:
    """The planner's obstacle grid [y, x]: every not-free cell (unknown too), inflated."""
    return inflate(~m.free_mask(), inflation_cells(m, inflation_m))
