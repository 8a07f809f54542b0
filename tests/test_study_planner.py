"""The study's planner (`planner.algorithm: study`, DESIGN §5), rule by rule, and the thesis routes.

Grids here are blocked[y, x] like everywhere in tamodel; the study's rules speak of image
(row, col), row = H-1-y, so each small case gives both. Each rule test below was checked
to fail under a one-line change of its rule (see the report of issue 10).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tamodel.cli import main
from tamodel.discretization import all_lane_offsets
from tamodel.errors import InputError
from tamodel.gridmap import Cell
from tamodel.planning import (
    STUDY_SQRT2,
    StudyPlanner,
    initial_route,
    path_cost,
    study_round,
    study_rounds,
    study_setup,
    study_start_blocks,
    zigzag,
    zigzag_skips,
)
from tamodel.routes import lane_cells
from tamodel.scenario_loader import load_scenario
from tamodel.system import build_system

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
THESIS = ("thesis-working", "thesis-nonworking", "thesis-working-noisy", "thesis-nonworking-noisy")


def grid(width: int, height: int, blocked: tuple[Cell, ...] = ()) -> np.ndarray:
    g = np.zeros((height, width), dtype=bool)
    for x, y in blocked:
        g[y, x] = True
    return g


def unit_moves(route: list[Cell]) -> bool:
    steps = zip(route, route[1:], strict=False)
    return all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1 for a, b in steps)


# -- rule 1: blocked cells ---------------------------------------------------------


def test_study_rounding() -> None:
    assert study_round(0.47) == 1 and study_round(1.0) == 2 and study_round(2.3) == 3
    assert study_round(0) == 0 and study_round(-0.5) == -1
    # thesis robots: (0.02 + 0.1) / 0.255 = 0.47 -> one round; exactly one cell -> two
    assert study_rounds(0.12, 0.255) == 1
    assert study_rounds(0.255, 0.255) == 2
    assert study_rounds(0.0, 0.255) == 1  # at least one round


def test_expansion_rounds_read_only_earlier_cells() -> None:
    # one obstacle in a 7x7 map: 1 round blocks the 3x3 around it, 2 rounds the 5x5
    g = grid(7, 7, ((3, 3),))
    assert int(StudyPlanner(g, 1).blocked.sum()) == 9
    assert int(StudyPlanner(g, 2).blocked.sum()) == 25


def test_other_robots_cells_and_the_border_rule() -> None:
    # (5,5) is far from any border: only its cell; (1,4) has 1 cell to the west border:
    # that cell is closed as well; (0,2) is on the border: nothing between
    assert study_start_blocks([(5, 5)], 10, 10, 1) == {(5, 5)}
    assert study_start_blocks([(1, 4)], 10, 10, 1) == {(1, 4), (0, 4)}
    assert study_start_blocks([(0, 2)], 10, 10, 1) == {(0, 2)}
    assert study_start_blocks([(8, 7)], 10, 10, 1) == {(8, 7), (9, 7)}
    assert study_start_blocks([(4, 7)], 10, 10, 2) == {(4, 7), (4, 8), (4, 9)}


def test_own_neighbours_are_unblocked_where_the_map_is_free() -> None:
    # obstacle at (2,1); one expansion round blocks x 1..3, y 0..2. A robot at (0,1)
    # may step into (1,0), (1,1), (1,2) (map-free) but not into the obstacle itself.
    g = grid(5, 3, ((2, 1),))
    planner = StudyPlanner(g, 1)
    assert not planner.is_free((1, 1))
    route = planner.search((0, 1), (4, 1))
    assert route is None  # column x=1 is open only next to the robot; x=2, 3 stay blocked
    blocked = planner.blocked_cells((0, 1))
    assert [blocked[y * 5 + 1] for y in range(3)] == [0, 0, 0]
    assert blocked[1 * 5 + 2] == 1
    # a cell blocked for another robot is unblocked too when it is a free neighbour
    blocked = planner.blocked_cells((4, 0), frozenset({(4, 1), (0, 0)}))
    assert blocked[1 * 5 + 4] == 0 and blocked[0] == 1


def test_replan_lane_cells_stay_blocked_next_to_the_robot() -> None:
    # tamodel's lane-blocking rule: a lane cell is occupied even where rule 1 would
    # unblock the robot's own neighbours
    g = grid(3, 1)
    planner = StudyPlanner(g, 0)
    assert planner.plan_route((0, 0), (2, 0), True) == [(0, 0), (1, 0), (2, 0)]
    assert planner.plan_route((0, 0), (2, 0), True, extra_blocked=frozenset({(1, 0)})) is None
    assert planner.plan_route((0, 0), (2, 0), True, pre_blocked=frozenset({(1, 0)})) == [
        (0, 0), (1, 0), (2, 0)]


# -- rule 2: the search ------------------------------------------------------------


def test_tie_break_first_inserted_wins() -> None:
    """3x3 map, (row, col): start (1,0), goal (1,2), (1,1) blocked.

    The start puts (2,1) (row+1,col+1, 2nd in the order) and (0,1) (row-1,col+1, 4th)
    on the open list, both f = 1.4142 + 1.4142 = 2.8284 exactly equal in floating
    point. The first inserted, (2,1), is expanded first and reaches the goal; (0,1)
    comes next (it was inserted before the goal, same f) and finds the goal already
    reached. So the route passes south: (row 2, col 1) = cell (1,0).
    """
    g = grid(3, 3, ((1, 1),))
    assert StudyPlanner(g, 0).search((0, 1), (2, 1)) == [(0, 1), (1, 0), (2, 1)]


def test_first_reached_parent_is_kept() -> None:
    """4x4 map in image (row, col), # blocked, start S (3,3), goal G (1,0):

        row 0   . . . .
        row 1   G # # .
        row 2   . # . .
        row 3   . # # S

    The start inserts (2,3) (its N: g 1, f 1 + 3.4142) and (2,2) (its NW: g 1.4142,
    f 1.4142 + 2.4142); (2,2) has the smaller f, is expanded first and reaches (1,3)
    diagonally (NE) with g 2.8284. Then (2,3) is expanded: (1,3) is its N at g 2,
    cheaper, but a reached cell's g and parent never change, so the route keeps the
    two diagonals (3,3) -> (2,2) -> (1,3) and costs 0.83 more than it must. (No tie
    is involved: the two f differ by 0.59.)
    """
    g = grid(4, 4, ((1, 0), (2, 0), (1, 1), (1, 2), (2, 2)))
    route = StudyPlanner(g, 0).search((3, 0), (0, 2))
    assert route == [(3, 0), (2, 1), (3, 2), (2, 3), (1, 3), (0, 3), (0, 2)]
    cheaper = [(3, 0), (3, 1), (3, 2), (2, 3), (1, 3), (0, 3), (0, 2)]
    assert path_cost(route) > path_cost(cheaper)  # the study's route is not optimal


def test_the_eighth_neighbour_is_never_expanded() -> None:
    """Open 3x3 map, image start (0,2), goal (2,0): straight down-left, (row+1, col-1).

    That one neighbour is never expanded, so the search goes S, W, S, W (a staircase):
    from the start (1,2) S and (0,1) W tie at f 3.4142, (1,2) was inserted first and
    reaches (1,1) by W; (0,1) finds it reached; (1,1) reaches (2,1) by S; the goal is
    reached from (2,1) by W. The zig-zag rule skips the L corner (1,1) (its i = 3).
    """
    g = grid(3, 3)
    planner = StudyPlanner(g, 0)
    assert planner.search((2, 2), (0, 0)) == [(2, 2), (2, 1), (1, 1), (1, 0), (0, 0)]
    assert planner.plan_route((2, 2), (0, 0), True) == [(2, 2), (2, 1), (1, 0), (0, 0)]
    # the opposite direction, up-right, is the 4th neighbour: one diagonal
    assert planner.search((0, 0), (2, 2)) == [(0, 0), (1, 1), (2, 2)]


def test_no_corner_check() -> None:
    # a diagonal between two blocked cells is taken (the study checks no corner)
    g = grid(2, 2, ((1, 0), (0, 1)))
    assert StudyPlanner(g, 0).search((0, 0), (1, 1)) == [(0, 0), (1, 1)]


def test_float_costs_use_the_study_constant() -> None:
    # g along a diagonal is the float sum of 1.4142, not a multiple of sqrt(2)
    assert 3 * STUDY_SQRT2 != 3 * 2**0.5
    g = grid(4, 4)
    assert StudyPlanner(g, 0).search((0, 0), (3, 3)) == [(0, 0), (1, 1), (2, 2), (3, 3)]


# -- rule 3: the zig-zag rule ------------------------------------------------------


def test_zigzag_not_two_in_a_row() -> None:
    # E, E, E, N: p3 = (2,0) lies on a straight run and is skipped (no visible change);
    # so p4 = (3,0), the L corner, may not be skipped: the route keeps its square corner
    path = [(0, 0), (1, 0), (2, 0), (3, 0), (3, 1)]
    assert zigzag_skips(path) == [False, False, True, False, False]
    assert zigzag(path) == path
    # one point fewer: p3 = (2,0) is the corner itself, skipped -> a diagonal
    assert zigzag([(0, 0), (1, 0), (2, 0), (2, 1)]) == [(0, 0), (1, 0), (2, 1)]


def test_zigzag_staircase_alternates() -> None:
    # E, N, E, N, E: corners p3 and p5 are skipped, p4 not (p3 was): all diagonals
    stairs = [(0, 0), (1, 0), (1, 1), (2, 1), (2, 2), (3, 2)]
    assert zigzag(stairs) == [(0, 0), (1, 0), (2, 1), (3, 2)]
    # p2 is never skipped (i starts at 3), and the goal never
    assert zigzag([(0, 0), (1, 0), (1, 1)]) == [(0, 0), (1, 0), (1, 1)]


# -- the thesis routes -------------------------------------------------------------

R3_ROUTE = (
    [(row, 25) for row in range(5, 36)]
    + [(36, 26), (37, 27)]
    + [(row, 28) for row in range(38, 47)]
    + [(47, 27), (48, 26), (48, 25)]
)

THESIS_ROUTES: dict[str, list[tuple[int, int]]] = {
    "r1": [(15 + k, 5 + k) for k in range(25)]
    + [(39, c) for c in range(30, 37)]
    + [(40 + k, 37 + k) for k in range(9)],
    "r2": [(25 + k, 5 + k) for k in range(15)]
    + [(40, 19), (41, 19), (42, 19)]
    + [(43 + k, 20 + k) for k in range(5)]
    + [(47, 25)]
    + [(48, c) for c in range(26, 36)],
    "r3": R3_ROUTE,
    "r4": [(row, 35) for row in range(5, 29)]
    + [(28, 34), (28, 33), (28, 32), (28, 31)]
    + [(row, 31) for row in range(29, 33)]
    + [(33, 30), (34, 29)]
    + [(35, c) for c in range(28, 21, -1)]
    + [(36, 21), (37, 20), (38, 19)]
    + [(row, 19) for row in range(39, 45)]
    + [(45, 18), (46, 17), (47, 16), (48, 15)],
    "r5": [(5, 45), (6, 45), (7, 45)] + [(8 + k, 45 - k) for k in range(41)],
}


def test_r3_by_hand() -> None:
    """r3, (5,25) -> (48,25) in image (row, col), derived from DESIGN §5's rules.

    Rule 1: one expansion round (rho(0.12/0.255) = rho(0.47) = 1). Block D (rows
    37-42) grows to: row 36 cols 22-25, row 37 cols 21-26, rows 38-42 cols 20-27,
    row 43 cols 21-26. Block A grows to rows 7-26 cols 17-23 (and its tip). The other
    robots' starts (15,5) (25,5) (5,35) (5,45) are far from r3's way, none near a border.

    Rule 2 (h = 0.4142*min + max of |drow|, |dcol| to (48,25)):
    - Column 25, rows 5..35: (k,25) has g = k-5, h = 48-k, f = 43 exactly; every
      other open node has f >= 43.8284, so the search runs straight down, each cell
      reached first from the one above (its 1st neighbour, row+1).
    - (36,25) is blocked. (35,25)'s 2nd neighbour (36,26) is free: g 31.4142.
    - The f = 43 nodes are used up; next come the column-26 nodes (k,26), each reached
      diagonally from (k-1,25) with f = 43.8284 (the same float for every k), expanded
      in insertion order, row by row; (36,26) is the last of them. Its 1st neighbour
      (37,26) is blocked, its 2nd (37,27) is new: g 32.8284.
    - Column 24 (f 44.4142) expands westward and does not touch the cells below.
    - Column 27 (f 44.6568...): (36,27), reached from (35,26), is expanded before
      (37,27) and inserts (37,28); then (37,27) reaches (38,28) (its 2nd neighbour;
      its 1st, (38,27), is blocked) with g 34.2426.
    - Column 28, rows 38..45: f = 45.4852 for each (k,28), reached from (k-1,28);
      at (45,28) the goal is 3 rows and 3 columns away, straight (row+1,col-1) --
      the neighbour the study never expands. The search goes on with S and W steps:
      (46,28) is reached from (45,28) by S, and it is expanded before (45,27) (both
      f 46.0710..., (46,28) inserted first), so (46,27) gets (46,28) as its parent
      (W); then (47,27) by S from (46,27); (47,26) by W from (47,27) (it is expanded
      before (46,26), equal f, inserted first); (48,26) by S; the goal (48,25) by W.
    Raw path: col 25 rows 5-35, (36,26), (37,27), col 28 rows 38-46, then (46,27),
    (47,27), (47,26), (48,26), (48,25): 47 points.

    Rule 3 (zig-zag), 1-based p_i: p1..p31 = (5,25)..(35,25); on that straight run
    p3, p5, ..., p31 are skipped (no visible change; never two in a row). p32 (36,26),
    p33 (37,27), p34 (38,28) are not 4-adjacent to their predecessor. p35 (39,28) is
    skipped, p37, p39, p41 (45,28) too; p42 (46,28) is not (p41 was); p43 (46,27) is
    an L corner with p42 unskipped: skipped -> diagonal (46,28)->(47,27); p44 (47,27)
    not; p45 (47,26) skipped -> diagonal (47,27)->(48,26); p46 (48,26) not (p45 was).
    Route: col 25 rows 5-35, (36,26), (37,27), col 28 rows 38-46, (47,27), (48,26),
    (48,25): 44 unit moves.
    """
    sc = load_scenario(SCENARIOS / "thesis-working.yaml")
    r3 = sc.robot("r3")
    setup = study_setup(sc, r3)
    assert setup is not None and setup.rounds == 1
    raw = StudyPlanner(setup.map_blocked, setup.rounds).search(
        r3.start, r3.goal, pre_blocked=setup.initial_blocked)
    assert raw is not None
    assert [sc.map.cell_to_pixel(c) for c in raw] == (
        [(row, 25) for row in range(5, 36)] + [(36, 26), (37, 27)]
        + [(row, 28) for row in range(38, 47)]
        + [(46, 27), (47, 27), (47, 26), (48, 26), (48, 25)])
    route = initial_route(sc, r3)
    assert route is not None
    assert [sc.map.cell_to_pixel(c) for c in route] == R3_ROUTE
    assert len(route) - 1 == 44


@pytest.mark.parametrize("name", ["thesis-working", "thesis-nonworking"])
def test_all_five_thesis_routes_cell_by_cell(name: str) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    assert sc.planner.algorithm == "study"
    for r in sc.robots:
        route = initial_route(sc, r)
        assert route is not None and unit_moves(route)
        assert [sc.map.cell_to_pixel(c) for c in route] == THESIS_ROUTES[r.id], r.id


@pytest.mark.xdist_group("thesis-nonworking")  # its worker builds it
def test_the_model_drives_the_checked_route() -> None:
    """check --json `route` and the route tree's route 0 are one and the same."""
    sc = load_scenario(SCENARIOS / "thesis-nonworking.yaml")
    system = build_system(sc)
    for r in sc.robots:
        assert list(system.trees[r.id].routes[0].cells) == initial_route(sc, r)


def test_check_json_gives_the_routes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(SCENARIOS / "thesis-working.yaml"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    sc = load_scenario(SCENARIOS / "thesis-working.yaml")
    for robot in data["robots"]:
        route = [tuple(c) for c in robot["route"]]
        assert unit_moves(route)
        assert [sc.map.cell_to_pixel(c) for c in route] == THESIS_ROUTES[robot["id"]]
        assert robot["route_length"] == len(route) - 1


def test_plan_compare_draws_two_panels(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from PIL import Image

    one, two = tmp_path / "one.png", tmp_path / "two.png"
    scenario = str(SCENARIOS / "thesis-working.yaml")
    assert main(["plan", scenario, "--png", str(one)]) == 0
    capsys.readouterr()
    assert main(["plan", scenario, "--png", str(two), "--compare", "astar", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["compare"]["algorithm"] == "astar"
    study = {r["id"]: r["route"] for r in data["robots"]}
    astar = {r["id"]: r["route"] for r in data["compare"]["robots"]}
    assert study["r3"] != astar["r3"]
    with Image.open(one) as a, Image.open(two) as b:
        assert b.width > 2 * a.width - 1 and b.height == a.height


def test_algorithm_key_is_validated(tmp_path: Path) -> None:
    text = (SCENARIOS / "thesis-working.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("algorithm: study", "algorithm: stduy").replace(
        "../maps/", str(ROOT / "maps") + "/"))
    with pytest.raises(InputError) as e:
        load_scenario(bad)
    msg = e.value.message()
    assert "planner.algorithm" in msg and "did you mean 'study'?" in msg
    bad.write_text(text.replace("algorithm: study", "algorithm: 3").replace(
        "../maps/", str(ROOT / "maps") + "/"))
    with pytest.raises(InputError, match="one of astar, study"):
        load_scenario(bad)


def test_detours_use_the_study_search_with_the_lane_blocked() -> None:
    """Every detour of the working case's trees is the study's replan, recomputed here."""
    sc = load_scenario(SCENARIOS / "thesis-working.yaml")
    system = build_system(sc)
    res = sc.map.resolution
    checked = 0
    for r in sc.robots:
        setup = study_setup(sc, r)
        assert setup is not None and not setup.initial_blocked & {r.start}
        planner = StudyPlanner(setup.map_blocked, setup.rounds)
        lanes = all_lane_offsets(res, r.length, r.width, r.safe_margin, r.stop_zone)
        tree = system.trees[r.id]
        for route in tree.routes:
            assert route.cells[-1] == r.goal and unit_moves(list(route.cells))
            assert all(sc.map.is_free(c) for c in route.cells)
        for (rid, p, back), dst in list(tree.detours.items())[:40]:
            cells = tree.routes[rid].cells
            lane = planner.relevant(lane_cells(cells, p, lanes))
            expect = planner.plan_route(cells[p - back], r.goal, True, extra_blocked=lane)
            got = None if dst is None else list(tree.routes[dst].cells)
            assert got == expect
            if expect is not None:
                assert not set(expect) & lane  # the lane stays blocked, next to the robot too
            checked += 1
    assert checked > 50
