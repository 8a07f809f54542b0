"""Route planning on the inflated grid: deterministic A* and zig-zag merging (DESIGN §5).

The model explores every detour a robot may take, so the planner must give one fixed
answer for one question: costs are exact integers (straight 1000, diagonal 1414) so
no floating-point ties exist, and ties between equal costs are broken by a fixed
rule (see `GridPlanner.astar`). Routes are lists of cells (x, y); the planning grid is
a bool array `blocked[y, x]` (True = not traversable); outside the grid is blocked.

`GridPlanner` precomputes the neighbour lists of a grid once; the route tree calls
A* thousands of times on one grid, the module-level functions are conveniences.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt

from tamodel.discretization import (
    HEADINGS,
    crossing_ms,
    heading_of,
    is_diagonal,
    turn_ms,
    turn_steps,
)
from tamodel.gridmap import Cell

STRAIGHT_COST = 1000
DIAGONAL_COST = 1414

BoolGrid = npt.NDArray[np.bool_]

# One precomputed neighbour: (neighbour index, cost, orthogonal index 1, orthogonal index 2);
# the orthogonals are -1 for a straight step.
_Neighbour = tuple[int, int, int, int]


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
        self._neighbours = [self._cell_neighbours(i) for i in range(self.width * self.height)]

    def _cell_neighbours(self, index: int) -> tuple[_Neighbour, ...]:
        y, x = divmod(index, self.width)
        result: list[_Neighbour] = []
        for dx, dy in HEADINGS:
            if not (self.is_free((x + dx, y + dy))):
                continue
            if dx != 0 and dy != 0:
                if not (self.is_free((x + dx, y)) and self.is_free((x, y + dy))):
                    continue
                o1 = y * self.width + x + dx
                o2 = (y + dy) * self.width + x
                result.append(((y + dy) * self.width + x + dx, DIAGONAL_COST, o1, o2))
            else:
                result.append(((y + dy) * self.width + x + dx, STRAIGHT_COST, -1, -1))
        return tuple(result)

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
        """Cheapest 8-connected path start..goal, or None; see the class for the tie-break."""
        if not self.in_bounds(start):
            raise ValueError(f"start {start} is outside the {self.width}x{self.height} grid")
        if not self.is_free(goal) or goal in extra_blocked:
            return None
        if start == goal:
            return [start]
        width = self.width
        extra = {c[1] * width + c[0] for c in extra_blocked if self.in_bounds(c)}
        src = start[1] * width + start[0]
        dst = goal[1] * width + goal[0]
        gx, gy = goal
        best = [1 << 62] * (width * self.height)
        parent = [-1] * (width * self.height)
        closed = bytearray(width * self.height)
        best[src] = 0
        h0 = octile(start, goal)
        heap: list[tuple[int, int, int, int]] = [(h0, h0, 0, src)]
        counter = 0
        neighbours = self._neighbours
        while heap:
            _, _, _, u = heapq.heappop(heap)
            if closed[u]:
                continue
            if u == dst:
                return self._unwind(parent, dst)
            closed[u] = 1
            gu = best[u]
            for v, cost, o1, o2 in neighbours[u]:
                if closed[v]:
                    continue
                if extra and (v in extra or o1 in extra or o2 in extra):
                    continue
                ng = gu + cost
                if ng < best[v]:
                    best[v] = ng
                    parent[v] = u
                    vy, vx = divmod(v, width)
                    dx = vx - gx if vx > gx else gx - vx
                    dy = vy - gy if vy > gy else gy - vy
                    if dx < dy:
                        hv = DIAGONAL_COST * dx + STRAIGHT_COST * (dy - dx)
                    else:
                        hv = DIAGONAL_COST * dy + STRAIGHT_COST * (dx - dy)
                    counter += 1
                    heapq.heappush(heap, (ng + hv, hv, counter, v))
        return None

    def _unwind(self, parent: list[int], dst: int) -> list[Cell]:
        path: list[Cell] = []
        node = dst
        while node != -1:
            y, x = divmod(node, self.width)
            path.append((x, y))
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

    def merge_zigzag(
        self, path: Sequence[Cell], extra_blocked: frozenset[Cell] = frozenset()
    ) -> list[Cell]:
        """Fewer heading changes, never a longer path, never a non-free cell.

        (a) Two orthogonal steps at 90 degrees become their diagonal when it is legal
        (strictly shorter). (b) A staircase alternating between two adjacent headings
        (runs a, b, a, ...) is reordered into one run of each; the order that starts
        with the staircase's own first heading is tried first, so the robot keeps the
        heading it enters with. Staircases that cannot be reordered whole (a wall in the
        way) are tried on their longest sub-staircases, leftmost first. Repeats until
        nothing changes; every rewrite removes cells or runs, so it terminates.
        """
        cells = list(path)
        while self._merge_corner(cells, extra_blocked) or self._merge_staircase(
            cells, extra_blocked
        ):
            pass
        return cells

    def _merge_corner(self, cells: list[Cell], extra: frozenset[Cell]) -> bool:
        changed = False
        i = 0
        while i + 2 < len(cells):
            a, b, c = cells[i], cells[i + 1], cells[i + 2]
            h1 = heading_of(b[0] - a[0], b[1] - a[1])
            h2 = heading_of(c[0] - b[0], c[1] - b[1])
            square = not is_diagonal(h1) and not is_diagonal(h2) and turn_steps(h1, h2) == 2
            if square and self.legal_step(a, c, extra):
                del cells[i + 1]
                changed = True
            else:
                i += 1
        return changed

    def _merge_staircase(self, cells: list[Cell], extra: frozenset[Cell]) -> bool:
        runs = _runs(path_headings(cells))
        first = 0
        while first < len(runs):
            last = _stair_end(runs, first)
            if last - first >= 2 and self._reorder_stretch(cells, runs, first, last, extra):
                return True
            first = max(last, first + 1)
        return False

    def _reorder_stretch(
        self,
        cells: list[Cell],
        runs: list[tuple[int, int, int]],
        first: int,
        last: int,
        extra: frozenset[Cell],
    ) -> bool:
        """Try windows of runs first..last, longest first; splice the first legal one."""
        for size in range(last - first + 1, 2, -1):
            for lo in range(first, last - size + 2):
                hi = lo + size - 1
                start_move, end_move = runs[lo][0], runs[hi][0] + runs[hi][2]
                lead = runs[lo][1]
                other = runs[lo + 1][1]
                n_lead = sum(r[2] for r in runs[lo : hi + 1] if r[1] == lead)
                n_other = sum(r[2] for r in runs[lo : hi + 1] if r[1] == other)
                for order in ((lead, n_lead, other, n_other), (other, n_other, lead, n_lead)):
                    steps = [order[0]] * order[1] + [order[2]] * order[3]
                    new = self._walk(cells[start_move], steps, extra)
                    if new is not None:
                        cells[start_move + 1 : end_move + 1] = new
                        return True
        return False

    def _walk(self, origin: Cell, steps: list[int], extra: frozenset[Cell]) -> list[Cell] | None:
        out: list[Cell] = []
        here = origin
        for h in steps:
            dx, dy = HEADINGS[h]
            nxt = (here[0] + dx, here[1] + dy)
            if not self.legal_step(here, nxt, extra):
                return None
            out.append(nxt)
            here = nxt
        return out

    def plan_route(
        self,
        start: Cell,
        goal: Cell,
        combine_zigzag: bool,
        extra_blocked: frozenset[Cell] = frozenset(),
    ) -> list[Cell] | None:
        """A* then, if asked, zig-zag merging under the same blocked cells."""
        path = self.astar(start, goal, extra_blocked)
        if path is None or not combine_zigzag:
            return path
        return self.merge_zigzag(path, extra_blocked)


def _runs(headings: Sequence[int]) -> list[tuple[int, int, int]]:
    """Runs of equal headings as (index of first move, heading, length)."""
    runs: list[tuple[int, int, int]] = []
    for i, h in enumerate(headings):
        if runs and runs[-1][1] == h:
            runs[-1] = (runs[-1][0], h, runs[-1][2] + 1)
        else:
            runs.append((i, h, 1))
    return runs


def _stair_end(runs: list[tuple[int, int, int]], first: int) -> int:
    """Last run of the stretch from `first` that alternates between two adjacent headings."""
    if first + 1 >= len(runs) or turn_steps(runs[first][1], runs[first + 1][1]) != 1:
        return first
    pair = {runs[first][1], runs[first + 1][1]}
    last = first + 1
    while last + 1 < len(runs) and runs[last + 1][1] in pair:
        last += 1
    return last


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
