"""Route planning (DESIGN §5): deterministic A*, the study's planner, the zig-zag rule.

The model explores every detour a robot may take, so a planner must give one fixed
answer for one question. `GridPlanner` (`planner.algorithm: astar`) is the optimal
8-connected A*: costs are exact integers (straight 1000, diagonal 1414) so no
floating-point ties exist, and ties between equal costs are broken by a fixed rule
(see `GridPlanner.astar`). `StudyPlanner` (`algorithm: study`) is the 2023 study's own
planner, rule by rule, quirks included, so the thesis scenarios drive the study's
routes; it is deterministic too (insertion order breaks its float ties). Both end with
the study's local zig-zag rule (`zigzag`). Routes are lists of cells (x, y); grids are
bool arrays `blocked[y, x]` (True = not traversable); outside the grid is blocked.

The route tree calls a planner thousands of times on one grid, so both planners keep
the grid as one byte per cell with a ring of blocked cells around it (no bounds tests,
no per-cell objects: memory stays one byte per cell on a 2000 x 2000 map); the
module-level functions are conveniences.
"""

from __future__ import annotations

import heapq
import math
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TypeVar, cast

import numpy as np
import numpy.typing as npt

from tamodel.discretization import (
    HEADINGS,
    crossing_ms,
    heading_of,
    turn_ms,
)
from tamodel.gridmap import Cell, OccupancyMap, inflate, inflation_cells, planning_blocked
from tamodel.scenario import RobotSpec, Scenario

STRAIGHT_COST = 1000
DIAGONAL_COST = 1414

BoolGrid = npt.NDArray[np.bool_]
_T = TypeVar("_T")


def octile(a: Cell, b: Cell) -> int:
    """Octile distance in the planner's integer cost units (exact on an empty grid)."""
    dx = abs(a[0] - b[0])
    dy = abs(a[1] - b[1])
    return DIAGONAL_COST * min(dx, dy) + STRAIGHT_COST * abs(dx - dy)


def path_cost(path: Sequence[Cell]) -> int:
    """Integer cost of a path of 8-neighbour steps."""
    return sum(
        DIAGONAL_COST if a[0] != b[0] and a[1] != b[1] else STRAIGHT_COST
        for a, b in zip(path, path[1:], strict=False)
    )


def path_headings(path: Sequence[Cell]) -> list[int]:
    """Heading of every move of a path (one fewer than cells)."""
    return [heading_of(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:], strict=False)]


def _shifted(a: BoolGrid, dx: int, dy: int) -> BoolGrid:
    """out[y, x] = a[y + dy, x + dx], False past the edge."""
    out = np.zeros_like(a)
    h, w = a.shape
    ys, yd = (slice(dy, h), slice(0, h - dy)) if dy >= 0 else (slice(0, h + dy), slice(-dy, h))
    xs, xd = (slice(dx, w), slice(0, w - dx)) if dx >= 0 else (slice(0, w + dx), slice(-dx, w))
    out[yd, xd] = a[ys, xs]
    return out


def _steps_by_mask(stride: int) -> tuple[tuple[tuple[int, int], ...], ...]:
    """For each of the 256 legal-step masks, its steps (offset, cost) in heading order."""
    steps = [(dx + dy * stride, DIAGONAL_COST if dx and dy else STRAIGHT_COST)
             for dx, dy in HEADINGS]
    return tuple(tuple(steps[d] for d in range(8) if mask >> d & 1) for mask in range(256))


def _block_masks(stride: int) -> tuple[tuple[int, int], ...]:
    """(offset from a blocked cell c, steps lost there): for u = c - (dx, dy), the step
    d into c, and when c is u's straight neighbour, the two diagonals beside it."""
    out = []
    for d, (dx, dy) in enumerate(HEADINGS):
        mask = 1 << d
        if not (dx and dy):
            for e, (ex, ey) in enumerate(HEADINGS):
                if ex and ey and ((dx and ex == dx) or (dy and ey == dy)):
                    mask |= 1 << e
        out.append((-(dx + dy * stride), mask))
    return tuple(out)


def _remember(cache: dict[Cell, list[_T]], goal: Cell, table: list[_T]) -> None:
    """Keep a per-goal table, forgetting all of them past 2^23 entries in all (memory)."""
    if sum(len(t) for t in cache.values()) + len(table) > 1 << 23:
        cache.clear()
    cache[goal] = table


class GridPlanner:
    """A* and zig-zag merging on one fixed planning grid.

    Tie-break (fully deterministic): the open list is a heap keyed by
    (f, h, insertion counter), so among equal f the node nearer the goal (smaller h,
    larger g) wins and remaining ties go to the node pushed first; neighbours are
    pushed in heading order E, NE, N, NW, W, SW, S, SE, and a node's parent is only
    replaced by a strictly cheaper one. The start cell may be blocked (a robot can
    always plan from where it stands); the goal must be free. A diagonal step needs
    both orthogonal neighbours free (no corner cutting).
    """

    def __init__(self, blocked: BoolGrid) -> None:
        grid = np.asarray(blocked, dtype=bool)
        if grid.ndim != 2:
            raise ValueError(f"planning grid must be 2-D, got shape {grid.shape}")
        self.height, self.width = (int(n) for n in grid.shape)
        self._free = bytearray((~grid).astype(np.uint8).ravel().tobytes())
        # The search runs on the grid with a ring of blocked cells around it, index
        # (y+1)*(W+2) + x+1, so every neighbour is a valid index. Each cell holds one
        # byte, the set of its legal steps (bit d: heading d's cell free and, on a
        # diagonal, both orthogonal cells free); `_STEPS_BY_MASK[mask]` lists them in
        # heading order. No per-cell objects: a 2000 x 2000 grid costs 4 MB, not GBs.
        self._stride = stride = self.width + 2
        ring = np.ones((self.height + 2, self.width + 2), dtype=bool)
        ring[1:-1, 1:-1] = grid
        free = ~ring
        legal = np.zeros(ring.shape, dtype=np.uint8)
        inner = (slice(1, -1), slice(1, -1))
        for d, (dx, dy) in enumerate(HEADINGS):
            ok = _shifted(free, dx, dy)
            if dx and dy:
                ok = ok & _shifted(free, dx, 0) & _shifted(free, 0, dy)
            legal[inner] |= (ok[inner].astype(np.uint8) << d)
        self._legal = bytearray(legal.tobytes())
        self._steps = _steps_by_mask(stride)
        # blocking one cell c takes away, for the cell at c - (dx, dy), the step into c
        # and, where c is one of its orthogonals, the diagonals through that side
        self._block_masks = _block_masks(stride)
        self._heuristics: dict[Cell, list[int]] = {}

    def in_bounds(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def is_free(self, cell: Cell) -> bool:
        """Traversable on the planning grid (outside the grid is not)."""
        return self.in_bounds(cell) and bool(self._free[cell[1] * self.width + cell[0]])

    def relevant(self, cells: Iterable[Cell]) -> frozenset[Cell]:
        """The cells of a set that change a plan: inside the grid and free.

        Lanes marked occupied often stick out of the map or lie on walls; dropping
        those cells gives one canonical key per distinct planning question.
        """
        return frozenset(c for c in cells if self.is_free(c))

    def astar(
        self, start: Cell, goal: Cell, extra_blocked: frozenset[Cell] = frozenset()
    ) -> list[Cell] | None:
        """Cheapest 8-connected path start..goal, or None; see the class for the tie-break.

        The extra cells are written into the ringed grid for the search and restored
        after it, so one test per cell covers the grid and the extra cells alike.
        """
        if not self.in_bounds(start):
            raise ValueError(f"start {start} is outside the {self.width}x{self.height} grid")
        if not self.is_free(goal) or goal in extra_blocked:
            return None
        if start == goal:
            return [start]
        stride = self._stride
        legal = self._legal
        saved: list[tuple[int, int]] = []
        for c in extra_blocked:
            if self.is_free(c):
                centre = (c[1] + 1) * stride + c[0] + 1
                for off, mask in self._block_masks:
                    cell = centre + off
                    saved.append((cell, legal[cell]))
                    legal[cell] &= ~mask & 0xFF
        try:
            return self._search(start, goal)
        finally:
            for cell, was in reversed(saved):
                legal[cell] = was

    def _heuristic(self, goal: Cell) -> list[int]:
        """Octile distance to `goal` in cost units for every ringed index, once per goal."""
        table = self._heuristics.get(goal)
        if table is None:
            dx = np.abs(np.arange(-1, self.width + 1, dtype=np.int64) - goal[0])[None, :]
            dy = np.abs(np.arange(-1, self.height + 1, dtype=np.int64) - goal[1])[:, None]
            low, high = np.minimum(dx, dy), np.maximum(dx, dy)
            table = (DIAGONAL_COST * low + STRAIGHT_COST * (high - low)).ravel().tolist()
            _remember(self._heuristics, goal, table)
        return table

    def _search(self, start: Cell, goal: Cell) -> list[Cell] | None:
        stride = self._stride
        legal = self._legal
        by_mask = self._steps
        hs = self._heuristic(goal)
        src = (start[1] + 1) * stride + start[0] + 1
        dst = (goal[1] + 1) * stride + goal[0] + 1
        best: dict[int, int] = {src: 0}
        parent: dict[int, int] = {src: -1}
        closed = bytearray(len(legal))
        h0 = hs[src]
        heap: list[tuple[int, int, int, int]] = [(h0, h0, 0, src)]
        counter = 0
        push, pop = heapq.heappush, heapq.heappop
        big = 1 << 62
        get = best.get
        while heap:
            u = pop(heap)[3]
            if closed[u]:
                continue
            if u == dst:
                return self._unwind(parent, dst)
            closed[u] = 1
            gu = best[u]
            for off, cost in by_mask[legal[u]]:
                v = u + off
                if closed[v]:
                    continue
                ng = gu + cost
                if ng < get(v, big):
                    best[v] = ng
                    parent[v] = u
                    hv = hs[v]
                    counter += 1
                    push(heap, (ng + hv, hv, counter, v))
        return None

    def _unwind(self, parent: dict[int, int], dst: int) -> list[Cell]:
        path: list[Cell] = []
        node = dst
        stride = self._stride
        while node != -1:
            y, x = divmod(node, stride)
            path.append((x - 1, y - 1))
            node = parent[node]
        path.reverse()
        return path

    def legal_step(self, a: Cell, b: Cell, extra_blocked: frozenset[Cell]) -> bool:
        """Whether a robot may step a -> b: b free, and no corner cut on a diagonal."""

        def ok(c: Cell) -> bool:
            return self.is_free(c) and c not in extra_blocked

        if not ok(b):
            return False
        if a[0] != b[0] and a[1] != b[1]:
            return ok((b[0], a[1])) and ok((a[0], b[1]))
        return True

    def corner_ok(self, a: Cell, corner: Cell, b: Cell, extra_blocked: frozenset[Cell]) -> bool:
        """Whether the zig-zag rule may replace a -> corner -> b by one move a -> b.

        A straight pair (a, corner, b in a line) has no corner to cut; an L corner
        becomes a diagonal only when the diagonal cuts no blocked cell's corner.
        """
        return a[0] == b[0] or a[1] == b[1] or self.legal_step(a, b, extra_blocked)

    def merge_zigzag(
        self, path: Sequence[Cell], extra_blocked: frozenset[Cell] = frozenset()
    ) -> list[Cell]:
        """The study's zig-zag rule (DESIGN §5), never cutting a blocked cell's corner."""
        return zigzag(path, lambda a, c, b: self.corner_ok(a, c, b, extra_blocked))

    def plan_route(
        self,
        start: Cell,
        goal: Cell,
        combine_zigzag: bool,
        extra_blocked: frozenset[Cell] = frozenset(),
        pre_blocked: frozenset[Cell] = frozenset(),
    ) -> list[Cell] | None:
        """A* then, if asked, the zig-zag rule under the same blocked cells.

        `pre_blocked` exists for the study planner's interface (cells blocked before
        its own-neighbourhood step); here it is simply more blocked cells.
        """
        blocked = extra_blocked | pre_blocked if pre_blocked else extra_blocked
        path = self.astar(start, goal, blocked)
        if path is None or not combine_zigzag:
            return path
        return self.merge_zigzag(path, blocked)


def zigzag_skips(
    path: Sequence[Cell], may_skip: Callable[[Cell, Cell, Cell], bool] | None = None
) -> list[bool]:
    """Which points of a path the study's zig-zag rule skips (DESIGN §5).

    Points are p1 = start ... pn = goal; for i = 3 ... n-1 (1-based), p_i is skipped
    when p_(i-1) was not skipped and p_i is 4-adjacent to both p_(i-1) and p_(i+1),
    and `may_skip(p_(i-1), p_i, p_(i+1))` allows it (the A* planner's corner check;
    None = the study, which checks nothing). Indices here are 0-based, so the loop
    runs over 2 .. n-2.
    """
    skipped = [False] * len(path)
    for i in range(2, len(path) - 1):
        if skipped[i - 1]:
            continue
        prev, here, nxt = path[i - 1], path[i], path[i + 1]
        # prev, here and here, nxt each one straight unit move apart, written out (a
        # route tree's build runs this for every point of every detour: 270,000 times
        # for warehouse-10)
        if abs(prev[0] - here[0]) + abs(prev[1] - here[1]) != 1 or \
                abs(here[0] - nxt[0]) + abs(here[1] - nxt[1]) != 1:
            continue
        if may_skip is None or may_skip(prev, here, nxt):
            skipped[i] = True
    return skipped


def zigzag(
    path: Sequence[Cell], may_skip: Callable[[Cell, Cell, Cell], bool] | None = None
) -> list[Cell]:
    """The route the zig-zag rule leaves, as unit moves.

    After the skips the polyline's segments are a unit move, a diagonal (a skipped L
    corner) or two straight moves (a skipped point on a straight run); as unit moves
    the first two are themselves and the last passes the skipped point again, so the
    route is the path without its skipped L corners.
    """
    skipped = zigzag_skips(path, may_skip)
    corners = {i for i, s in enumerate(skipped) if s and _diagonal(path[i - 1], path[i + 1])}
    return [c for i, c in enumerate(path) if i not in corners]


def _diagonal(a: Cell, b: Cell) -> bool:
    return a[0] != b[0] and a[1] != b[1]


# ---------------------------------------------------------------------------
# the study's planner (planner.algorithm: study)

STUDY_SQRT2 = 1.4142
"""The study's constant for the diagonal step and the octile heuristic."""

# The study's neighbour order in image coordinates (d_row, d_col); (+1, -1) is missing
# on purpose: the study never expands it (DESIGN §5, rule 2).
STUDY_NEIGHBOURS: tuple[tuple[int, int], ...] = (
    (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1),
)
# StudyPlanner.search writes the seven steps out with these costs, in this order
assert [bool(dr and dc) for dr, dc in STUDY_NEIGHBOURS] == [False, True] * 3 + [False]


def study_round(x: float) -> int:
    """The study's rounding rho(x) = trunc(x) + sign(x) for x != 0, rho(0) = 0.

    It rounds every non-integer away from zero like ceil does for positives, but an
    exact integer goes one further: rho(0.47) = 1, rho(1.0) = 2.
    """
    if x == 0:
        return 0
    return math.trunc(x) + (1 if x > 0 else -1)


def study_rounds(inflation_m: float, res: float) -> int:
    """Expansion rounds of the obstacle grid: max(1, rho(inflation / res)).

    With `inflation: auto` the inflation is safe_margin + width/2, which is DESIGN's
    formula; an explicit inflation takes its place.
    """
    return max(1, study_round(inflation_m / res))


def study_start_blocks(
    others: Iterable[Cell], width: int, height: int, border_cells: int
) -> frozenset[Cell]:
    """Cells the study blocks for the other robots when it plans an initial route.

    Each other robot's start cell, and for one within `border_cells` cells of a map
    border (0 < cells between it and the border <= border_cells) the cells between it
    and that border in its row or column, so nobody plans through a gap a robot fills.
    """
    out: set[Cell] = set()
    for x, y in others:
        out.add((x, y))
        if 0 < x <= border_cells:
            out.update((i, y) for i in range(x))
        if 0 < width - 1 - x <= border_cells:
            out.update((i, y) for i in range(x + 1, width))
        if 0 < y <= border_cells:
            out.update((x, j) for j in range(y))
        if 0 < height - 1 - y <= border_cells:
            out.update((x, j) for j in range(y + 1, height))
    return frozenset(out)


class StudyPlanner:
    """The study's A* (DESIGN §5 rules 1-3), on one map and one expansion depth.

    Cells are (x, y) at the interface like everywhere in tamodel; the search runs in
    the study's image coordinates (row, col), row = H-1-y, so its neighbour order is
    the study's literally. Everything that decides a route is the study's, including
    what looks like a flaw: one neighbour is never expanded, a reached cell keeps its
    first parent even when a cheaper one shows up later (so routes need not be
    optimal), diagonals need no free corner, and costs are floats with 1.4142.

    The open list is "insertion order, first node with the strictly smallest f"; since
    a node's f never changes once it is inserted, that node is the minimum of
    (f, insertion number), which a heap gives without scanning the list.
    """

    def __init__(self, map_blocked: BoolGrid, rounds: int) -> None:
        grid = np.asarray(map_blocked, dtype=bool)
        if grid.ndim != 2:
            raise ValueError(f"planning grid must be 2-D, got shape {grid.shape}")
        if rounds < 0:
            raise ValueError(f"expansion rounds must be >= 0, got {rounds}")
        self.height, self.width = (int(n) for n in grid.shape)
        self.rounds = rounds
        self._map_free = bytearray((~grid).astype(np.uint8).ravel().tobytes())
        # each 8-neighbour expansion reads only the cells blocked before it: `rounds`
        # of them are the Chebyshev dilation by `rounds` cells
        expanded = inflate(grid, rounds)
        self.blocked = expanded
        self._free = bytearray((~expanded).astype(np.uint8).ravel().tobytes())
        self._blocked = bytearray(expanded.astype(np.uint8).ravel().tobytes())
        # The search runs on the image (row, col) grid with a ring of blocked cells
        # around it, index (row+1)*(W+2) + col+1: a neighbour is always a valid index
        # and the ring is never entered, so the loop needs no bounds test. Copied per
        # search; `reached` marks start at 1 where a cell is blocked.
        self._stride = self.width + 2
        self._offsets = tuple(drow * self._stride + dcol for drow, dcol in STUDY_NEIGHBOURS)
        ring = np.ones((self.height + 2, self.width + 2), dtype=np.uint8)
        ring[1:-1, 1:-1] = expanded[::-1].astype(np.uint8)
        self._ring_blocked = bytearray(ring.tobytes())
        self._heuristics: dict[Cell, list[float]] = {}

    def in_bounds(self, cell: Cell) -> bool:
        return 0 <= cell[0] < self.width and 0 <= cell[1] < self.height

    def is_free(self, cell: Cell) -> bool:
        """Free after the obstacle expansion (rule 1, before any robot's cells)."""
        return self.in_bounds(cell) and bool(self._free[cell[1] * self.width + cell[0]])

    def map_free(self, cell: Cell) -> bool:
        """Free on the map itself (no expansion)."""
        return self.in_bounds(cell) and bool(self._map_free[cell[1] * self.width + cell[0]])

    def relevant(self, cells: Iterable[Cell]) -> frozenset[Cell]:
        """The cells of a set that can change a plan: inside the map and free on it.

        Wider than the expanded grid's free cells because the planning robot's own
        neighbours are unblocked where the map is free (rule 1).
        """
        return frozenset(c for c in cells if self.map_free(c))

    def blocked_cells(self, start: Cell, pre_blocked: frozenset[Cell] = frozenset()) -> bytearray:
        """Rule 1 for a robot at `start`: 1 = blocked, indexed y*W + x.

        The expanded map plus `pre_blocked` (the other robots' cells of an initial
        plan), then the 8 neighbours of `start` unblocked where the map is free.
        """
        w = self.width
        blocked = bytearray(self._blocked)
        for c in pre_blocked:
            if self.in_bounds(c):
                blocked[c[1] * w + c[0]] = 1
        sx, sy = start
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                n = (sx + dx, sy + dy)
                if (dx or dy) and self.map_free(n):
                    blocked[n[1] * w + n[0]] = 0
        return blocked

    def _ring_index(self, cell: Cell) -> int:
        """A cell (x, y) as an index of the ringed image grid."""
        return (self.height - cell[1]) * self._stride + cell[0] + 1

    def _heuristic(self, goal: Cell) -> list[float]:
        """The study's octile h towards `goal` for every ringed index, computed once per goal.

        The same float operations as rule 2 writes them, (1.4142 - 1)*min + max, done
        by numpy (IEEE multiply, then add; no fused operation), so every value is the
        one the study's loop computes.
        """
        table = self._heuristics.get(goal)
        if table is None:
            grow, gcol = self.height - 1 - goal[1], goal[0]
            rows = np.abs(np.arange(-1, self.height + 1, dtype=np.int64) - grow)
            cols = np.abs(np.arange(-1, self.width + 1, dtype=np.int64) - gcol)
            dr = rows[:, None].astype(np.float64)
            dc = cols[None, :].astype(np.float64)
            h = (STUDY_SQRT2 - 1) * np.minimum(dr, dc) + np.maximum(dr, dc)
            table = h.ravel().tolist()
            _remember(self._heuristics, goal, table)
        return table

    def search(
        self,
        start: Cell,
        goal: Cell,
        extra_blocked: frozenset[Cell] = frozenset(),
        pre_blocked: frozenset[Cell] = frozenset(),
    ) -> list[Cell] | None:
        """Rule 2: the study's A* from start to goal, or None when the goal is never reached.

        `extra_blocked` (a replan's lane cells) stays blocked even next to the robot:
        tamodel's lane-blocking rule marks every lane cell occupied.

        Written for speed, rule for rule: `reached` holds "blocked or reached before"
        in one byte per cell (a reached cell's g and parent never change, so both
        tests are one), and a goal that is blocked is never reached, so that search
        ends at once with None instead of exhausting the map (the same answer).
        """
        if not self.in_bounds(start):
            raise ValueError(f"start {start} is outside the {self.width}x{self.height} grid")
        if start == goal:
            return [start]
        if not self.in_bounds(goal):
            return None
        reached = bytearray(self._ring_blocked)
        ri = self._ring_index
        for c in pre_blocked:
            if self.in_bounds(c):
                reached[ri(c)] = 1
        sx, sy = start
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                near = (sx + dx, sy + dy)
                if (dx or dy) and self.map_free(near):
                    reached[ri(near)] = 0
        for c in extra_blocked:
            if self.in_bounds(c):
                reached[ri(c)] = 1
        dst = ri(goal)
        if reached[dst]:
            return None
        src = ri(start)
        reached[src] = 1
        hs = self._heuristic(goal)
        parent: dict[int, int] = {src: -1}
        # heap entries (f, insertion number, cell, g): the minimum is the study's "first
        # node with the strictly smallest f"; g rides along instead of a lookup
        heap: list[tuple[float, int, int, float]] = [(0.0 + hs[src], 0, src, 0.0)]
        push, pop = heapq.heappush, heapq.heappop
        # the seven neighbours in the study's order, (row+1,col) ... (row,col-1), as
        # offsets on the ringed grid, written out (this loop runs a million times in a
        # thesis build; a loop over (offset, cost) pairs costs a fifth more)
        o1, o2, o3, o4, o5, o6, o7 = self._offsets
        d = STUDY_SQRT2
        n = 0
        while heap:
            _, _, u, gu = pop(heap)
            if u == dst:
                return self._unwind(parent, dst)
            v = u + o1
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + 1.0
                push(heap, (gv + hs[v], n, v, gv))
            v = u + o2
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + d
                push(heap, (gv + hs[v], n, v, gv))
            v = u + o3
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + 1.0
                push(heap, (gv + hs[v], n, v, gv))
            v = u + o4
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + d
                push(heap, (gv + hs[v], n, v, gv))
            v = u + o5
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + 1.0
                push(heap, (gv + hs[v], n, v, gv))
            v = u + o6
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + d
                push(heap, (gv + hs[v], n, v, gv))
            v = u + o7
            if not reached[v]:
                reached[v] = 1
                parent[v] = u
                n += 1
                gv = gu + 1.0
                push(heap, (gv + hs[v], n, v, gv))
        return None

    def _unwind(self, parent: dict[int, int], dst: int) -> list[Cell]:
        path: list[Cell] = []
        node = dst
        stride, height = self._stride, self.height
        while node != -1:
            row, col = divmod(node, stride)
            path.append((col - 1, height - row))
            node = parent[node]
        path.reverse()
        return path

    def plan_route(
        self,
        start: Cell,
        goal: Cell,
        combine_zigzag: bool,
        extra_blocked: frozenset[Cell] = frozenset(),
        pre_blocked: frozenset[Cell] = frozenset(),
    ) -> list[Cell] | None:
        """Rules 1-3: the search, then the zig-zag rule with no corner check."""
        path = self.search(start, goal, extra_blocked, pre_blocked)
        if path is None or not combine_zigzag:
            return path
        return zigzag(path)


RoutePlanner = GridPlanner | StudyPlanner


# ---------------------------------------------------------------------------
# one planning grid per distinct inflation, one planner per grid, shared

# per map: ("grid", cells) -> inflated grid, ("map",) -> not-free cells,
# ("astar", cells) / ("study", rounds) -> planner. Weak keys: a map's grids go with it.
_SHARED: weakref.WeakKeyDictionary[OccupancyMap, dict[tuple[object, ...], object]] = (
    weakref.WeakKeyDictionary()
)


def _shared(m: OccupancyMap, key: tuple[object, ...], make: Callable[[], _T]) -> _T:
    per_map = _SHARED.get(m)
    if per_map is None:
        per_map = _SHARED[m] = {}
    hit = per_map.get(key)
    if hit is None:
        hit = per_map[key] = make()
    return cast(_T, hit)


def _read_only(a: BoolGrid) -> BoolGrid:
    a.flags.writeable = False
    return a


def planning_grid(m: OccupancyMap, inflation_m: float) -> BoolGrid:
    """`gridmap.planning_blocked`, built once per map and inflation radius (read-only).

    Robots of one size share it, and so do `tamodel check`, the route trees and the
    pictures: on a 2000 x 2000 map one inflation took seconds, and it ran per robot.
    """
    cells = inflation_cells(m, inflation_m)
    return _shared(m, ("grid", cells), lambda: _read_only(planning_blocked(m, inflation_m)))


def map_blocked(m: OccupancyMap) -> BoolGrid:
    """The map's not-free cells (unknown too), once per map (read-only)."""
    return _shared(m, ("map",), lambda: _read_only(~m.free_mask()))


def shared_planner(sc: Scenario, robot: RobotSpec, algorithm: str | None = None) -> RoutePlanner:
    """The planner of one robot (the scenario's algorithm, or `algorithm`), shared by
    every robot, command and picture that plans on the same grid."""
    m = sc.map
    if (algorithm or sc.planner.algorithm) == "study":
        rounds = study_rounds(sc.inflation_m(robot), m.resolution)
        return _shared(m, ("study", rounds), lambda: StudyPlanner(map_blocked(m), rounds))
    cells = inflation_cells(m, sc.inflation_m(robot))
    return _shared(m, ("astar", cells),
                   lambda: GridPlanner(planning_grid(m, sc.inflation_m(robot))))


@dataclass(frozen=True, eq=False)
class StudySetup:
    """What the study planner needs beyond a robot's start and goal (DESIGN §5 rule 1)."""

    map_blocked: BoolGrid  # [y, x], True = not free on the map (before any expansion)
    rounds: int  # obstacle expansion rounds
    initial_blocked: frozenset[Cell]  # other robots' start cells (+ border gaps), initial plan only


def study_setup(sc: Scenario, robot: RobotSpec) -> StudySetup | None:
    """The study planner's inputs for one robot, or None when the scenario plans with A*."""
    if sc.planner.algorithm != "study":
        return None
    return _study_setup(sc, robot)


def _study_setup(sc: Scenario, robot: RobotSpec) -> StudySetup:
    m = sc.map
    # a gap next to a border is closed when a robot (width + both margins) cannot pass it
    border = study_round((robot.width + 2 * robot.safe_margin) / m.resolution)
    others = [q.start for q in sc.robots if q is not robot]
    return StudySetup(
        map_blocked=map_blocked(m),
        rounds=study_rounds(sc.inflation_m(robot), m.resolution),
        initial_blocked=study_start_blocks(others, m.width, m.height, border),
    )


def make_planner(blocked: BoolGrid, study: StudySetup | None) -> RoutePlanner:
    """The planner one robot uses: A* on its inflated grid, or the study's on the map."""
    if study is None:
        return GridPlanner(blocked)
    return StudyPlanner(study.map_blocked, study.rounds)


def initial_route(
    sc: Scenario, robot: RobotSpec, algorithm: str | None = None
) -> list[Cell] | None:
    """A robot's initial route with the scenario's planner (or `algorithm` instead).

    The same planner call the route tree makes for route 0 (tests hold them equal), so
    `tamodel check` and `tamodel plan` show the route the model drives.
    """
    algorithm = algorithm or sc.planner.algorithm
    planner = shared_planner(sc, robot, algorithm)
    pre = _study_setup(sc, robot).initial_blocked if algorithm == "study" else frozenset()
    return planner.plan_route(robot.start, robot.goal, sc.planner.combine_zigzag,
                              pre_blocked=pre)


def goal_in_obstacle_zone(sc: Scenario, robot: RobotSpec, algorithm: str | None = None) -> bool:
    """Whether a robot's goal is blocked on its planner's grid (inflated or expanded)."""
    gx, gy = robot.goal
    if (algorithm or sc.planner.algorithm) == "study":
        planner = shared_planner(sc, robot, "study")
        assert isinstance(planner, StudyPlanner)
        return bool(planner.blocked[gy, gx])
    return bool(planning_grid(sc.map, sc.inflation_m(robot))[gy, gx])


def astar(
    blocked: BoolGrid, start: Cell, goal: Cell, extra_blocked: frozenset[Cell] = frozenset()
) -> list[Cell] | None:
    """Deterministic A* on a planning grid (see GridPlanner for the tie-break)."""
    return GridPlanner(blocked).astar(start, goal, extra_blocked)


def merge_zigzag(
    path: Sequence[Cell], blocked: BoolGrid, extra_blocked: frozenset[Cell] = frozenset()
) -> list[Cell]:
    """Zig-zag merging of a path on a planning grid (see GridPlanner.merge_zigzag)."""
    return GridPlanner(blocked).merge_zigzag(path, extra_blocked)


def plan_route(
    blocked: BoolGrid,
    start: Cell,
    goal: Cell,
    combine_zigzag: bool,
    extra_blocked: frozenset[Cell] = frozenset(),
) -> list[Cell] | None:
    """A route as DESIGN §5 plans it: A*, optionally with zig-zags merged."""
    return GridPlanner(blocked).plan_route(start, goal, combine_zigzag, extra_blocked)


def route_time_ms(
    path: Sequence[Cell],
    res: float,
    speed: float,
    turn_rate: float,
    start_heading: int | None = None,
) -> int:
    """Undisturbed time of a route: every move's turn plus crossing.

    start_heading None means the robot already faces its first move.
    """
    total = 0
    heading = start_heading
    for h in path_headings(path):
        if heading is not None:
            total += turn_ms(heading, h, turn_rate)
        total += crossing_ms(res, speed, h)
        heading = h
    return total
