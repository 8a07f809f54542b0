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


def test_zigzag_skips_a_corner_only_when_no_blocked_corner_is_cut() -> None:
    # E, E, N: p3 = (2,0) is an L corner -> the diagonal (1,0) -> (2,1)
    g = grid(3, 3)
    assert merge_zigzag([(0, 0), (1, 0), (2, 0), (2, 1)], g) == [(0, 0), (1, 0), (2, 1)]
    # the diagonal would cut the blocked corner (1,1): the corner stays
    g = grid(3, 3, blocked=((1, 1),))
    assert merge_zigzag([(0, 0), (1, 0), (2, 0), (2, 1)], g) == [(0, 0), (1, 0), (2, 0), (2, 1)]
    # ... and an extra blocked cell counts like a wall
    g = grid(3, 3)
    assert merge_zigzag([(0, 0), (1, 0), (2, 0), (2, 1)], g, frozenset({(1, 1)})) == [
        (0, 0), (1, 0), (2, 0), (2, 1)]
    # p2 is never skipped (the rule starts at p3)
    assert merge_zigzag([(0, 0), (1, 0), (1, 1)], g) == [(0, 0), (1, 0), (1, 1)]


def test_zigzag_never_two_in_a_row() -> None:
    # staircase E, N, E, N, E: p3 and p5 are skipped, p4 not (p3 was)
    g = grid(4, 3)
    stairs = [(0, 0), (1, 0), (1, 1), (2, 1), (2, 2), (3, 2)]
    assert merge_zigzag(stairs, g) == [(0, 0), (1, 0), (2, 1), (3, 2)]
    # a straight run uses up a skip: E, E, E, N keeps its square corner at (3,0)
    assert merge_zigzag([(0, 0), (1, 0), (2, 0), (3, 0), (3, 1)], g) == [
        (0, 0), (1, 0), (2, 0), (3, 0), (3, 1)]


def test_zigzag_refused_corner_frees_the_next() -> None:
    # E, N, E, N with (2,0) blocked: p3 = (1,1) is not skipped (the diagonal
    # (1,0) -> (2,1) would cut the corner of (2,0)), so p4 = (2,1) may be: (1,1) -> (2,2)
    g = grid(3, 3, blocked=((2, 0),))
    path = [(0, 0), (1, 0), (1, 1), (2, 1), (2, 2)]
    assert merge_zigzag(path, g) == [(0, 0), (1, 0), (1, 1), (2, 2)]
    assert_legal(merge_zigzag(path, g), g)


def test_plan_route_combines_only_when_asked() -> None:
    # on A*'s own output the zig-zag rule changes nothing: an L corner whose diagonal
    # cuts no blocked corner would make the path longer than the diagonal, so an
    # optimal path has none; the merged route must stay legal and optimal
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
        assert merged == raw


def test_route_time() -> None:
    path = [(0, 0), (1, 0), (2, 1)]  # E then NE
    assert route_time_ms(path, 0.255, 1.5, 360) == 170 + 125 + 240
    assert route_time_ms(path, 0.255, 1.5, 360, start_heading=4) == 500 + 170 + 125 + 240
    assert route_time_ms(path, 0.255, 1.5, 0, start_heading=4) == 410
    assert route_time_ms([(3, 3)], 0.255, 1.5, 360) == 0
    back = [(0, 0), (1, 0), (0, 0)]  # a reversal is a 180-degree turn
    assert route_time_ms(back, 0.255, 0.7, 360) == 364 + 500 + 364
