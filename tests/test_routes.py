"""Route trees: hand-computed blockable positions and detours, limits, and the thesis map."""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pytest

from tamodel.discretization import HEADINGS, all_lane_offsets
from tamodel.errors import InputError
from tamodel.gridmap import Cell, load_map, planning_blocked
from tamodel.routes import (
    RobotGeometry,
    RouteTree,
    build_route_trees,
    lane_cells,
    tree_size,
)

MAPS = Path(__file__).resolve().parent.parent / "maps"

# a lane of just the cell being entered keeps the hand examples readable
NEXT_CELL = tuple((step,) for step in HEADINGS)


def grid(width: int, height: int, blocked: tuple[Cell, ...]) -> np.ndarray:
    g = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        g[y, x] = True
    return g


# 7 x 3 grid; row y=2 blocked, (5,1) blocked:
#   y=2  # # # # # # #
#   y=1  . . . . . # .
#   y=0  A . . . . . G      A: (0,0) -> (6,0);  B: (3,1) -> (3,0)
ROW_GRID = grid(7, 3, tuple((x, 2) for x in range(7)) + ((5, 1),))
A = RobotGeometry("a", (0, 0), (6, 0), ROW_GRID, NEXT_CELL, combine_zigzag=True)
B = RobotGeometry("b", (3, 1), (3, 0), ROW_GRID, NEXT_CELL, combine_zigzag=True)
# C has its own grid with (4,2) open: C: (4,2) -> (4,1); its lane (4,1) is only on A's detours
C_GRID = ROW_GRID.copy()
C_GRID[2, 4] = False
C = RobotGeometry("c", (4, 2), (4, 1), C_GRID, NEXT_CELL, combine_zigzag=True)

A_MAIN = tuple((x, 0) for x in range(7))
# blocked at p=2 ((2,0) -> (3,0), lane {(3,0)}): the only way round is the top row
A_FROM_2 = ((2, 0), (2, 1), (3, 1), (4, 1), (4, 0), (5, 0), (6, 0))  # back off 0
A_FROM_1 = ((1, 0), (2, 1), (3, 1), (4, 1), (4, 0), (5, 0), (6, 0))  # back off 1


def cells_of(tree: RouteTree) -> list[tuple[Cell, ...]]:
    return [r.cells for r in tree.routes]


def test_one_replan_by_hand() -> None:
    trees = build_route_trees([A, B], backoff_steps=[1], max_replans=1, limit=100)
    a, b = trees["a"], trees["b"]
    assert cells_of(a) == [A_MAIN, A_FROM_2, A_FROM_1]
    assert [r.depth for r in a.routes] == [0, 1, 1]
    assert [r.id for r in a.routes] == [0, 1, 2]
    # A's main route: only the move into (3,0) has B's cells in its lane
    # detours: (1,1) -> (2,1)->(3,1), lane (3,1) = B's start: blockable, but depth 1 is the limit
    assert dict(a.blockable) == {0: {2}, 1: {1}, 2: {1}}
    assert dict(a.detours) == {(0, 2, 0): 1, (0, 2, 1): 2}
    # B's only move enters (3,0) on A's route; b' <= p = 0; the goal itself is its lane: STUCK
    assert cells_of(b) == [((3, 1), (3, 0))]
    assert dict(b.blockable) == {0: {0}}
    assert dict(b.detours) == {(0, 0, 0): None}
    assert b.detour(0, 0, 0) is None
    assert tree_size(trees) == {"a": (3, 7 + 7 + 7), "b": (1, 2)}


def test_detours_avoid_the_blocked_lane() -> None:
    trees = build_route_trees([A, B], backoff_steps=[1, 2, 3], max_replans=2, limit=100)
    for robot in (A, B):
        tree = trees[robot.id]
        for (r, p, back), target in tree.detours.items():
            route = tree.routes[r].cells
            if target is None:
                continue
            detour = tree.routes[target].cells
            assert detour[0] == route[p - back] and detour[-1] == robot.goal
            assert not set(lane_cells(route, p, robot.lanes)) & set(detour)


def test_two_replans_by_hand_and_memoization() -> None:
    trees = build_route_trees([A, B], backoff_steps=[1], max_replans=2, limit=100)
    a = trees["a"]
    # routes 1 and 2 are blocked entering (3,1); replanning with (3,1) occupied
    # goes back down to row 0. Both back off 0 from (2,1): the same key, one route (3).
    assert cells_of(a) == [
        A_MAIN,
        A_FROM_2,
        A_FROM_1,
        ((2, 1), (2, 0), (3, 0), (4, 0), (5, 0), (6, 0)),  # route 1 / route 2, back off 0
        ((2, 0), (3, 0), (4, 0), (5, 0), (6, 0)),  # route 1, back off 1
        ((1, 0), (2, 0), (3, 0), (4, 0), (5, 0), (6, 0)),  # route 2, back off 1
    ]
    assert [r.depth for r in a.routes] == [0, 1, 1, 2, 2, 2]
    assert a.detours[(1, 1, 0)] == a.detours[(2, 1, 0)] == 3
    assert a.detours[(1, 1, 1)] == 4 and a.detours[(2, 1, 1)] == 5
    # depth 2 = max_replans: their blockable moves into (3,0) get no detours
    assert dict(a.blockable) == {0: {2}, 1: {1}, 2: {1}, 3: {1}, 4: {0}, 5: {1}}
    assert len(a.detours) == 2 + 4


def test_fixpoint_grows_through_detours() -> None:
    # C's lane (4,1) is on no main route, only on A's detours: blockable only at the fixpoint;
    # and A's detours become blockable at (3,1) -> (4,1) because C can stand on (4,1)
    trees = build_route_trees([A, B, C], backoff_steps=[1], max_replans=1, limit=100)
    assert dict(trees["c"].blockable) == {0: {0}}
    assert dict(trees["c"].detours) == {(0, 0, 0): None}
    assert dict(trees["a"].blockable) == {0: {2}, 1: {1, 2}, 2: {1, 2}}
    assert cells_of(trees["a"]) == [A_MAIN, A_FROM_2, A_FROM_1]
    alone = build_route_trees([C], backoff_steps=[1], max_replans=1, limit=100)
    assert dict(alone["c"].blockable) == {0: frozenset()}


def test_no_replans_means_no_detours() -> None:
    trees = build_route_trees([A, B], backoff_steps=[1, 2, 3], max_replans=0, limit=100)
    assert cells_of(trees["a"]) == [A_MAIN]
    assert dict(trees["a"].detours) == {}
    assert dict(trees["a"].blockable) == {0: {2}}  # still reported: there the robot gets STUCK


def test_backoff_lengths_up_to_max_and_position() -> None:
    trees = build_route_trees([A, B], backoff_steps=[3], max_replans=1, limit=100)
    # p = 2: b' in 0..min(3, 2)
    assert sorted(k for k in trees["a"].detours if k[0] == 0) == [(0, 2, 0), (0, 2, 1), (0, 2, 2)]
    far = trees["a"].detours[(0, 2, 2)]
    assert far is not None and trees["a"].routes[far].cells[0] == (0, 0)


def test_route_tree_limit() -> None:
    with pytest.raises(InputError) as err:
        build_route_trees([A, B], backoff_steps=[1], max_replans=1, limit=3)
    assert err.value.key == "recovery.route_tree_limit"
    assert "3" in str(err.value) and err.value.found == 4
    build_route_trees([A, B], backoff_steps=[1], max_replans=1, limit=4)


def test_no_main_route_is_an_input_error() -> None:
    walled = RobotGeometry("w", (0, 0), (5, 1), ROW_GRID, NEXT_CELL, combine_zigzag=True)
    with pytest.raises(InputError) as err:
        build_route_trees([walled], backoff_steps=[1], max_replans=1, limit=10)
    assert err.value.key == "robots.w"


# ---------------------------------------------------------------------------------------
# The thesis working case

BLOCKS = [  # (rows, cols) inclusive, image rows from the top (thesis-cases.md)
    ((8, 25), (18, 22)), ((26, 26), (19, 21)), ((30, 34), (33, 41)), ((33, 33), (4, 10)),
    ((34, 38), (4, 11)), ((37, 37), (23, 24)), ((38, 38), (22, 25)), ((39, 41), (21, 26)),
    ((42, 42), (22, 25)),
]
THESIS_ROBOTS = [((15, 5), (48, 45)), ((25, 5), (48, 35)), ((5, 25), (48, 25)),
                 ((5, 35), (48, 15)), ((5, 45), (48, 5))]


def thesis_grid_from_table() -> np.ndarray:
    occupied = np.zeros((50, 50), dtype=bool)
    for (r0, r1), (c0, c1) in BLOCKS:
        occupied[49 - r1 : 50 - r0, c0 : c1 + 1] = True
    assert occupied.sum() == 213
    blocked = occupied.copy()  # 1-cell Chebyshev inflation: ceil(0.12 / 0.255) = 1
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            shifted = np.zeros_like(occupied)
            shifted[max(dy, 0) : 50 + min(dy, 0), max(dx, 0) : 50 + min(dx, 0)] = occupied[
                max(-dy, 0) : 50 + min(-dy, 0), max(-dx, 0) : 50 + min(-dx, 0)
            ]
            blocked |= shifted
    return blocked


def thesis_robots(stop_zone: float) -> list[RobotGeometry]:
    m = load_map(MAPS / "thesis50.yaml")
    blocked = planning_blocked(m, 0.1 + 0.02)
    assert np.array_equal(blocked, thesis_grid_from_table())
    lanes = all_lane_offsets(m.resolution, 0.2, 0.2, 0.02, stop_zone)
    return [
        RobotGeometry(f"r{k + 1}", m.pixel_to_cell(*s), m.pixel_to_cell(*g), blocked, lanes, True)
        for k, (s, g) in enumerate(THESIS_ROBOTS)
    ]


def check_invariants(robots: list[RobotGeometry], trees: dict[str, RouteTree],
                     max_replans: int, max_back: int) -> None:
    """The fixpoint, detour and depth properties DESIGN §5 asks for, recomputed naively."""
    reach = {r.id: {c for route in trees[r.id].routes for c in route.cells} for r in robots}
    for robot in robots:
        tree = trees[robot.id]
        others = set().union(*(reach[o.id] for o in robots if o.id != robot.id))
        assert len({r.cells for r in tree.routes}) == len(tree.routes)
        for route in tree.routes:
            assert route.cells[-1] == robot.goal
            assert all(not robot.blocked[y, x] for x, y in route.cells[1:])
            expect = {p for p in range(len(route.cells) - 1)
                      if set(lane_cells(route.cells, p, robot.lanes)) & others}
            assert tree.blockable[route.id] == expect
            for p in expect if route.depth < max_replans else ():
                for back in range(min(max_back, p) + 1):
                    assert (route.id, p, back) in tree.detours
        # depth = fewest replans over detour edges from the main route
        edges: dict[int, list[int]] = {}
        for (src, _, _), dst in tree.detours.items():
            if dst is not None:
                edges.setdefault(src, []).append(dst)
        depth = {0: 0}
        todo = deque([0])
        while todo:
            r = todo.popleft()
            for dst in edges.get(r, []):
                if dst not in depth:
                    depth[dst] = depth[r] + 1
                    todo.append(dst)
        assert depth == {route.id: route.depth for route in tree.routes}
        assert max(depth.values()) <= max_replans


def test_thesis_main_routes() -> None:
    robots = thesis_robots(0.4)
    trees = build_route_trees(robots, [1, 2, 3], max_replans=0, limit=100)
    lengths = {k: len(t.routes[0].cells) for k, t in trees.items()}
    assert lengths == {"r1": 42, "r2": 35, "r3": 44, "r4": 44, "r5": 44}
    # A*'s own route: the zig-zag rule leaves an optimal path alone (DESIGN §5)
    assert trees["r1"].routes[0].cells[:3] == ((5, 34), (6, 33), (7, 32))


@pytest.mark.parametrize("max_replans", [1, 2])
def test_thesis_route_tree(max_replans: int) -> None:
    robots = thesis_robots(0.4)
    trees = build_route_trees(robots, [1, 2, 3], max_replans=max_replans, limit=20000)
    check_invariants(robots, trees, max_replans, 3)
    sizes = tree_size(trees)
    total = sum(n for n, _ in sizes.values())
    # loose bounds around the probe in thesis-cases.md (52-82 / 358-558 routes per robot)
    assert (150 <= total <= 600) if max_replans == 1 else (1000 <= total <= 4000)
