"""Issue 15's front end: map.cell_size, shared grids, the planners' fast loops, the
route-tree cache, tables sized by reach, the build's memory budget.

Facts about the real maps are computed here by an independent decoder (Pillow and
nav2's thresholds, blocks reduced by numpy the plain way); the fast planners are held
equal to the plain versions they replaced (copied below) on random grids.
"""

from __future__ import annotations

import heapq
import math
import random
from pathlib import Path

import numpy as np
import pytest
from inprocess import one_error, run
from PIL import Image

from tamodel import limits, routes, system
from tamodel.errors import InputError
from tamodel.gridmap import FREE, OCCUPIED, UNKNOWN, inflate, load_map, planning_blocked
from tamodel.gridmap.coarsen import cell_factor, coarsen
from tamodel.limits import BudgetExceeded, BuildMemory
from tamodel.planning import (
    HEADINGS,
    STUDY_NEIGHBOURS,
    STUDY_SQRT2,
    GridPlanner,
    StudyPlanner,
    planning_grid,
)
from tamodel.scenario_loader import load_scenario

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "maps"
SCENARIOS = ROOT / "scenarios"
ROS = ROOT / "tests" / "data" / "ros"


def write_ros(tmp: Path, pixels: np.ndarray, res: str = "0.05", origin: str = "[1.0, 2.0, 0]",
              name: str = "m") -> Path:
    """A map_server YAML + P5 image (rows top first) in tmp."""
    h, w = pixels.shape
    (tmp / f"{name}.pgm").write_bytes(f"P5\n{w} {h}\n255\n".encode()
                                      + pixels.astype(np.uint8).tobytes())
    yml = tmp / f"{name}.yaml"
    yml.write_text(f"image: {name}.pgm\nresolution: {res}\norigin: {origin}\nnegate: 0\n"
                   "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return yml


def oracle(pgm: Path, free_thresh: float) -> np.ndarray:
    """Pillow + nav2's trinary thresholds; rows top first."""
    occ = 1.0 - np.asarray(Image.open(pgm)).astype(float) / 255.0
    out = np.full(occ.shape, UNKNOWN)
    out[occ > 0.65] = OCCUPIED
    out[occ < free_thresh] = FREE
    return out


def coarse_oracle(img: np.ndarray, k: int) -> np.ndarray:
    """Cell (x, y) free iff each of its k x k pixels is, blocks from the bottom-left
    pixel, cells past the image padded blocked; returned [y, x], y up. Loops, on purpose."""
    h, w = img.shape
    cw, ch = -(-w // k), -(-h // k)
    free = np.zeros((ch, cw), dtype=bool)
    for y in range(ch):
        for x in range(cw):
            ok = True
            for py in range(y * k, y * k + k):
                for px in range(x * k, x * k + k):
                    row = h - 1 - py
                    if not (0 <= row < h and px < w) or img[row, px] != FREE:
                        ok = False
            free[y, x] = ok
    return free


# ---- map.cell_size -------------------------------------------------------------------


def test_coarsening_a_small_map_cell_by_cell(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    pixels = rng.choice([254, 0, 205], size=(7, 9), p=[0.8, 0.1, 0.1])  # free/occ/unknown
    m = load_map(write_ros(tmp_path, pixels))
    c = coarsen(m, 2, 0.1)
    assert (c.width, c.height, c.resolution, c.origin) == (5, 4, 0.1, (1.0, 2.0, 0.0))
    img = oracle(tmp_path / "m.pgm", 0.196)
    assert np.array_equal(c.data == FREE, coarse_oracle(img, 2))
    # a blocked cell says occupied when any of its pixels is, else unknown
    for y in range(c.height):
        for x in range(c.width):
            block = [img[6 - py, px] for py in range(2 * y, 2 * y + 2)
                     for px in range(2 * x, 2 * x + 2) if 6 - py >= 0 and px < 9]
            if int(c.data[y, x]) != FREE:
                want = OCCUPIED if OCCUPIED in block else UNKNOWN
                assert int(c.data[y, x]) == want, (x, y, block)
    # pixels keep addressing the image: (row, col) lies in cell (col // 2, (6 - row) // 2)
    for row in range(7):
        for col in range(9):
            assert c.pixel_to_cell(row, col) == (col // 2, (6 - row) // 2)
    assert c.image_size == (9, 7) and not c.pixel_in_image(7, 0)
    # world coordinates keep their meaning: origin + (i + 0.5) * cell_size is cell i's centre
    assert c.world_to_cell(1.0 + 0.35, 2.0 + 0.05) == (3, 0)
    assert c.cell_to_world((3, 0)) == pytest.approx((1.35, 2.05))


@pytest.mark.parametrize(("name", "thresh", "size"), [
    ("nav2_depot", 0.25, (121, 62)), ("turtlebot3_world", 0.196, (77, 77))])
def test_real_maps_at_a_quarter_metre(name: str, thresh: float, size: tuple[int, int]) -> None:
    r = run("map", ROS / f"{name}.yaml", "--cell-size", "0.25", "--json")
    assert r.code == 0, r.stderr
    import json

    data = json.loads(r.stdout)
    free = coarse_oracle(oracle(ROS / f"{name}.pgm", thresh), 5)
    assert (data["width"], data["height"]) == size == (free.shape[1], free.shape[0])
    assert data["free"] == int(free.sum())
    assert data["resolution"] == 0.25 and data["pixels_per_cell"] == 5
    assert data["source"]["width"] * data["source"]["height"] == 5 * 5 * size[0] * size[1] - (
        size[0] * 5 - data["source"]["width"]) * size[1] * 5 - (
        size[1] * 5 - data["source"]["height"]) * data["source"]["width"]


def test_cell_size_must_be_a_whole_multiple(tmp_path: Path) -> None:
    assert cell_factor(0.05, 0.25, None, "k") == 5
    assert cell_factor(0.255, 0.255, None, "k") == 1
    with pytest.raises(InputError) as e:
        cell_factor(0.05, 0.23, "f.yaml", "map.cell_size")
    assert "nearest: 0.2 or 0.25" in e.value.message()
    with pytest.raises(InputError):
        cell_factor(0.05, 0.01, None, "k")  # finer than the map
    line = one_error(run("map", ROS / "nav2_depot.yaml", "--cell-size", "0.23"))
    assert "--cell-size" in line and "whole multiple" in line


def scenario_on(tmp: Path, yml: Path, map_extra: str, robots: str) -> Path:
    sc = tmp / "s.yaml"
    sc.write_text(f"name: t\nmap: {{file: {yml.name}{map_extra}}}\n"
                  "defaults: {tolerance: 0}\nplanner: {inflation: 0}\n"
                  f"robots:\n{robots}")
    return sc


def test_large_grid_without_cell_size_is_refused_with_a_suggestion(tmp_path: Path) -> None:
    side = 600  # 360,000 cells > 512 x 512
    pixels = np.full((side, side), 254)
    yml = write_ros(tmp_path, pixels)
    robots = "  - {id: a, start: {pixel: [10, 10]}, goal: {pixel: [500, 500]}}\n"
    line = one_error(run("check", scenario_on(tmp_path, yml, "", robots)))
    assert "map.cell_size" in line and "cell_size: 0.25" in line  # 0.2 + 2 x 0.02 -> 0.25
    assert "120 x 120 cells" in line
    # an explicit cell size passes, the pixel still names the image's pixel
    sc = load_scenario(scenario_on(tmp_path, yml, ", cell_size: 0.25", robots))
    assert (sc.map.width, sc.map.height) == (120, 120)
    assert sc.robots[0].start == (10 // 5, (side - 1 - 10) // 5)
    assert sc.robots[0].goal == (500 // 5, (side - 1 - 500) // 5)
    # the resolution itself says "every pixel, on purpose"
    fine = load_scenario(scenario_on(tmp_path, yml, ", cell_size: 0.05", robots))
    assert (fine.map.width, fine.map.height) == (side, side)


def test_pixel_outside_the_image_of_a_coarse_map(tmp_path: Path) -> None:
    yml = write_ros(tmp_path, np.full((9, 9), 254))  # 9 px -> 5 cells of 2, last padded
    robots = "  - {id: a, start: {pixel: [0, 9]}, goal: {pixel: [8, 0]}}\n"
    line = one_error(run("check", scenario_on(tmp_path, yml, ", cell_size: 0.1", robots)))
    assert "pixel (0,9) is outside the image" in line


@pytest.mark.parametrize("name", ["nav2-depot-10", "turtlebot3-world-6"])
def test_bundled_coarse_scenarios_route_through_wholly_free_cells(name: str) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    assert sc.map.resolution == 0.25 and sc.map.factor == 5 and 6 <= len(sc.robots) <= 10
    built = system.build_system(sc)
    src = load_map(sc.map.path)
    img = src.data  # [y, x], y up, the source pixels
    for tree in built.trees.values():
        for route in tree.routes:
            for a, b in zip(route.cells, route.cells[1:], strict=False):
                assert max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1
            for x, y in route.cells:
                block = img[y * 5:y * 5 + 5, x * 5:x * 5 + 5]
                assert block.shape == (5, 5) and (block == FREE).all(), (name, x, y)


# ---- the planners: fast loops equal the plain ones ----------------------------------


def plain_study_search(planner: StudyPlanner, start: tuple[int, int], goal: tuple[int, int],
                       extra: frozenset[tuple[int, int]]) -> list[tuple[int, int]] | None:
    """DESIGN §5 rule 2 as the plain loop (the code before issue 15's rewrite)."""
    if start == goal:
        return [start]
    w, h = planner.width, planner.height
    blocked = planner.blocked_cells(start)
    for c in extra:
        if 0 <= c[0] < w and 0 <= c[1] < h:
            blocked[c[1] * w + c[0]] = 1
    grow, gcol = h - 1 - goal[1], goal[0]

    def hh(row: int, col: int) -> float:
        dr, dc = abs(row - grow), abs(col - gcol)
        return (STUDY_SQRT2 - 1) * min(dr, dc) + max(dr, dc)

    srow, scol = h - 1 - start[1], start[0]
    src, dst = srow * w + scol, grow * w + gcol
    g = {src: 0.0}
    parent = {src: -1}
    heap = [(hh(srow, scol), 0, src)]
    n = 0
    while heap:
        u = heapq.heappop(heap)[2]
        if u == dst:
            path = []
            while u != -1:
                row, col = divmod(u, w)
                path.append((col, h - 1 - row))
                u = parent[u]
            return path[::-1]
        row, col = divmod(u, w)
        for drow, dcol in STUDY_NEIGHBOURS:
            nr, nc = row + drow, col + dcol
            if not (0 <= nr < h and 0 <= nc < w):
                continue
            v = nr * w + nc
            if v in g or blocked[(h - 1 - nr) * w + nc]:
                continue
            g[v] = g[u] + (STUDY_SQRT2 if drow and dcol else 1.0)
            parent[v] = u
            n += 1
            heapq.heappush(heap, (g[v] + hh(nr, nc), n, v))
    return None


def plain_astar(grid: np.ndarray, start: tuple[int, int], goal: tuple[int, int],
                extra: frozenset[tuple[int, int]]) -> list[tuple[int, int]] | None:
    """GridPlanner.astar's contract written plainly: heap (f, h, counter), headings
    E..SE, strictly cheaper parents only, no corner cutting, start may be blocked."""
    h, w = grid.shape

    def free(c: tuple[int, int]) -> bool:
        return 0 <= c[0] < w and 0 <= c[1] < h and not grid[c[1], c[0]] and c not in extra

    if not free(goal):
        return None
    if start == goal:
        return [start]

    def octile(c: tuple[int, int]) -> int:
        dx, dy = abs(c[0] - goal[0]), abs(c[1] - goal[1])
        return 1414 * min(dx, dy) + 1000 * abs(dx - dy)

    best = {start: 0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    closed: set[tuple[int, int]] = set()
    heap = [(octile(start), octile(start), 0, start)]
    n = 0
    while heap:
        u = heapq.heappop(heap)[3]
        if u in closed:
            continue
        if u == goal:
            path: list[tuple[int, int]] = []
            node: tuple[int, int] | None = u
            while node is not None:
                path.append(node)
                node = parent[node]
            return path[::-1]
        closed.add(u)
        for dx, dy in HEADINGS:
            v = (u[0] + dx, u[1] + dy)
            if v in closed or not free(v):
                continue
            if dx and dy and not (free((u[0] + dx, u[1])) and free((u[0], u[1] + dy))):
                continue
            ng = best[u] + (1414 if dx and dy else 1000)
            if ng < best.get(v, 1 << 62):
                best[v], parent[v] = ng, u
                n += 1
                heapq.heappush(heap, (ng + octile(v), octile(v), n, v))
    return None


@pytest.mark.parametrize("seed", range(6))
def test_fast_planners_equal_the_plain_ones(seed: int) -> None:
    rng = random.Random(seed)
    w, h = rng.randint(5, 24), rng.randint(5, 24)
    grid = np.array([[rng.random() < 0.2 for _ in range(w)] for _ in range(h)])
    study = StudyPlanner(grid, rng.choice([0, 1]))
    astar = GridPlanner(grid)
    cells = [(x, y) for x in range(w) for y in range(h)]
    found = 0
    for _ in range(60):
        start, goal = rng.choice(cells), rng.choice(cells)
        extra = frozenset(rng.sample(cells, rng.randint(0, 8)) + [(-1, 0), (w, h)])
        want = plain_study_search(study, start, goal, extra)
        assert study.search(start, goal, extra) == want, (seed, start, goal, sorted(extra))
        got = astar.astar(start, goal, extra)
        assert got == plain_astar(grid, start, goal, extra), (seed, start, goal, sorted(extra))
        found += want is not None
        # the grid is restored after a search with extra cells
        assert astar.astar(start, goal) == plain_astar(grid, start, goal, frozenset())
    assert found > 0


# ---- shared grids, cached trees, tables by reach ------------------------------------


def test_one_planning_grid_per_inflation_shared() -> None:
    sc = load_scenario(SCENARIOS / "warehouse-10.yaml")
    a = planning_grid(sc.map, 0.12)
    assert planning_grid(sc.map, 0.12) is a and planning_grid(sc.map, 0.11) is a  # 1 cell
    assert not a.flags.writeable
    assert np.array_equal(a, planning_blocked(sc.map, 0.12))
    assert np.array_equal(planning_grid(sc.map, 0.3), inflate(~sc.map.free_mask(), 2))


@pytest.mark.xdist_group("thesis-working-noisy")  # the worker that builds it
def test_a_case_and_its_noisy_variant_share_their_route_trees() -> None:
    plain = system.build_system(load_scenario(SCENARIOS / "thesis-working.yaml"))
    noisy = system.build_system(load_scenario(SCENARIOS / "thesis-working-noisy.yaml"))
    assert plain.model is not noisy.model
    for rid, tree in plain.trees.items():
        assert noisy.trees[rid] is tree  # one build, by the trees' inputs
    assert sum(len(t.routes) for t in plain.trees.values()) == 2769


@pytest.mark.xdist_group("nav2-depot-10")  # the worker that builds it
def test_goal_and_free_tables_are_sized_by_reach() -> None:
    sc = load_scenario(SCENARIOS / "nav2-depot-10.yaml")
    built = system.build_system(sc)
    tables = {t.name: t for t in built.network.tables}
    tol2 = math.floor(2.0**2 + 1e-9)
    size = 2 * 2 + 1
    assert len(tables["GOAL"].values) == len(sc.robots) * size * size  # not 10 x 121 x 62
    for k in range(len(sc.robots)):
        for dx in range(-2, 3):
            for dy in range(-2, 3):
                want = int(dx * dx + dy * dy <= tol2)
                assert tables["GOAL"].values[(k * size + dx + 2) * size + dy + 2] == want
    cells = {c for t in built.trees.values() for r in t.routes for c in r.cells}
    x0, y0 = min(c[0] for c in cells), min(c[1] for c in cells)
    bw = max(c[0] for c in cells) - x0 + 1
    bh = max(c[1] for c in cells) - y0 + 1
    assert len(tables["FREE"].values) == bw * bh < sc.map.width * sc.map.height
    for x, y in cells:
        assert tables["FREE"].values[(y - y0) * bw + x - x0] == 1


# ---- progress and the memory budget -------------------------------------------------


def fresh_scenario(tmp: Path, robots: int = 4) -> Path:
    """A scenario no earlier test built (the build caches are per content)."""
    pixels = np.full((30, 30), 254)
    pixels[10:20, 14] = 0
    yml = write_ros(tmp, pixels, res="0.255", name=f"fresh{robots}")
    lines = "".join(f"  - {{id: r{i}, start: {{cell: [2, {3 + 5 * i}]}}, "
                    f"goal: {{cell: [27, {26 - 5 * i}]}}}}\n" for i in range(robots))
    sc = tmp / f"scenario{robots}.yaml"
    sc.write_text(f"name: fresh\nmap: {yml.name}\ndefaults: {{tolerance: 0}}\n"
                  f"robots:\n{lines}")
    return sc


def test_progress_lines_while_the_trees_build(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(routes, "PROGRESS_EVERY_S", 0.0)
    lines: list[str] = []
    system.build_system(load_scenario(fresh_scenario(tmp_path, 3)), lines.append)
    assert lines and all(ln.startswith("route trees: ") and " routes, " in ln for ln in lines)


def test_the_build_stops_at_its_memory_budget(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    sc = load_scenario(fresh_scenario(tmp_path, 4))
    budget = BuildMemory(0.0)
    budget.base -= 1024 * 1024  # as if a mebibyte had been spent already
    with pytest.raises(BudgetExceeded) as e:
        budget.check("the test")
    assert "more than 0 MiB" in e.value.message() and "TAMODEL_BUILD_MEMORY_MB" in e.value.message()
    monkeypatch.setenv(limits.BUILD_MEMORY_ENV, "0")
    assert BuildMemory().megabytes == 0.0
    monkeypatch.setattr(limits, "_resident_bytes", iter(range(0, 1 << 40, 1 << 20)).__next__)
    r = run("check", sc.path)
    assert r.code == 3 and r.traceback is None, (r.code, r.stderr)
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("tamodel: error: ")]
    assert len(errors) == 1 and str(sc.path) in errors[0] and "build memory" in errors[0]


@pytest.mark.parametrize("value", ["lots", "-5", "inf"])
def test_a_bad_build_memory_budget_is_one_clear_error(tmp_path: Path, value: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    sc = load_scenario(fresh_scenario(tmp_path, 2))
    monkeypatch.setenv(limits.BUILD_MEMORY_ENV, value)
    r = run("check", sc.path)
    assert r.code == 2 and r.traceback is None, (r.code, r.stderr)
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("tamodel: error: ")]
    assert len(errors) == 1 and "TAMODEL_BUILD_MEMORY_MB" in errors[0] and value in errors[0]
