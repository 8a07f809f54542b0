"""A*, zig-zag merging and route times on hand-built grids (blocked[y, x], True = blocked)."""

from __future__ import annotations

import random

import networkx as nx
import numpy as np
import pytest

from tamodel.gridmap import Cell
from tamodel.planning import (
    GridPlanner,
    astar,
    merge_zigzag,
    octile,
    path_cost,
    path_headings,
    plan_route,
    route_time_ms,
)


def grid(width: int, height: int, blocked: tuple[Cell, ...] = ()) -> np.ndarray:
    g = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        g[y, x] = True
    return g


def assert_legal(path: list[Cell], g: np.ndarray, extra: frozenset[Cell] = frozenset()) -> None:
    """Every step is an 8-neighbour step into a free cell, with no corner cut."""
    def free(c: Cell) -> bool:
        return 0 <= c[0] < g.shape[1] and 0 <= c[1] < g.shape[0] and not g[c[1], c[0]] and (
            c not in extra
        )

    for a, b in zip(path, path[1:], strict=False):
        assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1
        assert free(b)
        if a[0] != b[0] and a[1] != b[1]:
            assert free((b[0], a[1])) and free((a[0], b[1]))


def turns(path: list[Cell]) -> int:
    headings = path_headings(path)
    return sum(a != b for a, b in zip(headings, headings[1:], strict=False))


def test_octile() -> None:
    assert octile((0, 0), (3, 1)) == 1414 + 2000
    assert octile((5, 5), (2, 9)) == 3 * 1414 + 1000
    assert path_cost([(0, 0), (1, 1), (2, 1)]) == 2414


def test_straight_and_diagonal() -> None:
    g = grid(5, 5)
    assert astar(g, (0, 0), (4, 0)) == [(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]
    assert astar(g, (0, 0), (3, 3)) == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert astar(g, (2, 2), (2, 2)) == [(2, 2)]


def test_tie_break_prefers_smaller_h_then_heading_order() -> None:
    # (0,0) -> (3,1): NE,E,E and E,NE,E and E,E,NE all cost 3414. After the first pop,
    # E (h 2414) and NE (h 2000) tie on f; the smaller h (NE) is expanded first.
    g = grid(5, 3)
    assert astar(g, (0, 0), (3, 1)) == [(0, 0), (1, 1), (2, 1), (3, 1)]
    # equal f and equal h: the node pushed first wins. (1,0) -> (1,4) round a wall at (1,2):
    # the east side (2,1) is pushed as NE (2nd), the west side (0,1) as NW (4th).
    g = grid(3, 5, blocked=((1, 2),))
    assert astar(g, (1, 0), (1, 4)) == [(1, 0), (2, 1), (2, 2), (2, 3), (1, 4)]


def test_no_corner_cutting() -> None:
    # a diagonal needs both orthogonal neighbours free
    g = grid(2, 2, blocked=((1, 0),))
    assert astar(g, (0, 0), (1, 1)) == [(0, 0), (0, 1), (1, 1)]
    g = grid(2, 2, blocked=((1, 0), (0, 1)))
    assert astar(g, (0, 0), (1, 1)) is None


def test_start_may_be_blocked_goal_may_not() -> None:
    g = grid(4, 1, blocked=((0, 0), (3, 0)))
    assert astar(g, (0, 0), (2, 0)) == [(0, 0), (1, 0), (2, 0)]
    assert astar(g, (1, 0), (3, 0)) is None
    assert astar(g, (1, 0), (7, 0)) is None  # outside the grid
    with pytest.raises(ValueError):
        astar(g, (5, 0), (1, 0))


def test_extra_blocked_cells() -> None:
    g = grid(3, 3)
    # (1,1) blocked: NE to (1,2) would cut the corner (1,1), so go round on straight steps;
    # north (0,2) is pushed before south (0,0), so the top way wins the tie
    path = astar(g, (0, 1), (2, 1), frozenset({(1, 1)}))
    assert path == [(0, 1), (0, 2), (1, 2), (2, 2), (2, 1)]
    assert astar(g, (0, 1), (2, 1), frozenset({(2, 1)})) is None  # goal occupied
    wall = frozenset({(1, 0), (1, 1), (1, 2)})
    assert astar(g, (0, 1), (2, 1), wall) is None
    assert astar(g, (0, 1), (2, 1), frozenset({(9, 9)})) == [(0, 1), (1, 1), (2, 1)]


def test_astar_is_optimal_and_deterministic_on_random_grids() -> None:
    rng = random.Random(7)
    for _ in range(40):
        w, h = rng.randint(4, 12), rng.randint(4, 12)
        g = np.array([[rng.random() < 0.25 for _ in range(w)] for _ in range(h)])
        free = [(x, y) for y in range(h) for x in range(w) if not g[y, x]]
        if len(free) < 2:
            continue
        start, goal = rng.sample(free, 2)
        graph = nx.Graph()
        planner = GridPlanner(g)
        for x, y in free:
            graph.add_node((x, y))
            for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
                if planner.legal_step((x, y), (x + dx, y + dy), frozenset()):
                    graph.add_edge((x, y), (x + dx, y + dy), weight=1414 if dx and dy else 1000)
        path = planner.astar(start, goal)
        if not nx.has_path(graph, start, goal):
            assert path is None
            continue
        assert path is not None and path[0] == start and path[-1] == goal
        assert_legal(path, g)
        assert path_cost(path) == nx.shortest_path_length(graph, start, goal, weight="weight")
        assert GridPlanner(g).astar(start, goal) == path


def test_merge_square_corner() -> None:
    g = grid(3, 3)
    assert merge_zigzag([(0, 0), (1, 0), (1, 1)], g) == [(0, 0), (1, 1)]
    assert merge_zigzag([(0, 0), (0, 1), (1, 1), (1, 2), (2, 2)], g) == [(0, 0), (1, 1), (2, 2)]
    # the diagonal would cut the blocked corner (0,1): keep the square corner
    g = grid(3, 3, blocked=((0, 1),))
    assert merge_zigzag([(0, 0), (1, 0), (1, 1)], g) == [(0, 0), (1, 0), (1, 1)]
    # a straight-through pair is not a corner
    assert merge_zigzag([(0, 0), (1, 0), (2, 0)], g) == [(0, 0), (1, 0), (2, 0)]


def test_merge_staircase_keeps_first_heading() -> None:
    g = grid(5, 3)
    stairs = [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]  # E, NE, E, NE
    merged = merge_zigzag(stairs, g)
    assert merged == [(0, 0), (1, 0), (2, 0), (3, 1), (4, 2)]  # E, E, NE, NE
    assert path_cost(merged) == path_cost(stairs)


def test_merge_staircase_other_order_when_first_is_blocked() -> None:
    g = grid(5, 3, blocked=((2, 0),))
    stairs = [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]
    assert merge_zigzag(stairs, g) == [(0, 0), (1, 1), (2, 2), (3, 2), (4, 2)]  # NE, NE, E, E


def test_merge_staircase_partial_when_whole_is_blocked() -> None:
    # neither whole reorder fits; the leftmost 3-run window E,NE,E becomes NE,E,E
    g = grid(5, 3, blocked=((2, 0), (2, 2)))
    stairs = [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]
    merged = merge_zigzag(stairs, g)
    assert merged == [(0, 0), (1, 1), (2, 1), (3, 1), (4, 2)]  # NE, E, E, NE
    assert_legal(merged, g)


def test_merge_leaves_a_tight_staircase_alone() -> None:
    # free: the staircase E,NE,E,NE and exactly the corner cells its diagonals need
    cells = [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]
    g = np.ones((3, 5), dtype=bool)
    for x, y in cells + [(2, 0), (1, 1), (4, 1), (3, 2)]:
        g[y, x] = False
    # E,E,NE,NE: (2,0)->(3,1) cuts (3,0); NE,NE,E,E: (2,2) blocked; every 3-run window
    # also needs (3,0), (0,1) or (2,2): nothing fits
    assert merge_zigzag(cells, g) == cells


def test_merge_respects_extra_blocked() -> None:
    g = grid(5, 3)
    stairs = [(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]
    assert merge_zigzag(stairs, g, frozenset({(2, 0)})) == [
        (0, 0), (1, 1), (2, 2), (3, 2), (4, 2),
    ]


def test_merge_three_headings() -> None:
    # N, NE, N, NE, E, NE, E: the N/NE staircase first, then the NE/E one
    g = grid(8, 8)
    path = [(0, 0)]
    for dx, dy in ((0, 1), (1, 1), (0, 1), (1, 1), (1, 0), (1, 1), (1, 0)):
        path.append((path[-1][0] + dx, path[-1][1] + dy))
    merged = merge_zigzag(path, g)
    assert path_cost(merged) == path_cost(path) and merged[-1] == path[-1]
    assert path_headings(merged) == [2, 2, 1, 1, 1, 0, 0]
    assert_legal(merged, g)


def test_plan_route_combines_only_when_asked() -> None:
    # obstacle forcing a staircase-shaped A* answer is not needed: merging A*'s own output
    # must keep it legal and optimal on random grids
    rng = random.Random(3)
    for _ in range(40):
        g = np.array([[rng.random() < 0.2 for _ in range(12)] for _ in range(12)])
        free = [(x, y) for y in range(12) for x in range(12) if not g[y, x]]
        start, goal = rng.sample(free, 2)
        raw = plan_route(g, start, goal, combine_zigzag=False)
        merged = plan_route(g, start, goal, combine_zigzag=True)
        assert raw == astar(g, start, goal)
        if raw is None:
            assert merged is None
            continue
        assert merged is not None and merged[0] == start and merged[-1] == goal
        assert_legal(merged, g)
        assert path_cost(merged) == path_cost(raw)
        assert turns(merged) <= turns(raw)


def test_route_time() -> None:
    path = [(0, 0), (1, 0), (2, 1)]  # E then NE
    assert route_time_ms(path, 0.255, 1.5, 360) == 170 + 125 + 240
    assert route_time_ms(path, 0.255, 1.5, 360, start_heading=4) == 500 + 170 + 125 + 240
    assert route_time_ms(path, 0.255, 1.5, 0, start_heading=4) == 410
    assert route_time_ms([(3, 3)], 0.255, 1.5, 360) == 0
    back = [(0, 0), (1, 0), (0, 0)]  # a reversal is a 180-degree turn
    assert route_time_ms(back, 0.255, 0.7, 360) == 364 + 500 + 364
