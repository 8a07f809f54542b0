"""Scenario loading (DESIGN §2): bundled files resolve as documented, bad input is named.

Expected values are computed by hand from thesis-cases.md (thesis50: 50x50 cells,
0.255 m, origin [-10, -10]) and from the first lines of the MovingAI .scen file.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from tamodel.errors import InputError
from tamodel.gridmap import Cell, planning_blocked
from tamodel.scenario import RobotSpec, Scenario
from tamodel.scenario_loader import load_scenario, occupied_endpoints

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
THESIS_MAP = ROOT / "maps" / "thesis50.yaml"
BUNDLED = sorted(SCENARIOS.glob("*.yaml"))

THESIS_CELLS = {  # pixel (row, col) from the study -> costmap (x, y) = (col, 49 - row)
    "r1": ((5, 34), (45, 1)),
    "r2": ((5, 24), (35, 1)),
    "r3": ((25, 44), (25, 1)),
    "r4": ((35, 44), (15, 1)),
    "r5": ((45, 44), (5, 1)),
}


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _scenario(tmp_path: Path, robots: str, extra: str = "", map_file: Path = THESIS_MAP) -> Path:
    """A minimal scenario on thesis50 (absolute map path, so tmp_path files can use it)."""
    return _write(tmp_path, f"map: {map_file}\n{extra}robots:\n{robots}")


ONE_ROBOT = "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}}\n"


def _error(path: Path) -> InputError:
    with pytest.raises(InputError) as info:
        load_scenario(path)
    return info.value


# ---------------------------------------------------------------------------
# bundled scenarios


def _planning_grid(s: Scenario, robot: RobotSpec) -> npt.NDArray[np.bool_]:
    """Free cells of the planner's grid (DESIGN §3: not-free cells inflated, Chebyshev)."""
    return np.asarray(~planning_blocked(s.map, s.inflation_m(robot)))


def _reachable(free: npt.NDArray[np.bool_], start: Cell, goal: Cell) -> bool:
    """8-connected search without corner cutting, the planner's move set."""
    h, w = free.shape
    seen = {start}
    todo = deque([start])
    while todo:
        x, y = todo.popleft()
        if (x, y) == goal:
            return True
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                nx, ny = x + dx, y + dy
                if (dx, dy) == (0, 0) or not (0 <= nx < w and 0 <= ny < h):
                    continue
                if not free[ny, nx] or not free[y, nx] or not free[ny, x]:
                    continue
                if (nx, ny) not in seen:
                    seen.add((nx, ny))
                    todo.append((nx, ny))
    return False


def test_scenarios_are_bundled() -> None:
    names = {p.stem for p in BUNDLED}
    assert {
        "thesis-working", "thesis-nonworking", "thesis-working-noisy",
        "thesis-nonworking-noisy", "corridor-headon", "merge-2", "follow-2", "cross-3",
        "wait-pass", "warehouse-10", "warehouse-20", "movingai-8",
    } <= names


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.stem)
def test_bundled_scenario_loads_with_free_reachable_endpoints(path: Path) -> None:
    s = load_scenario(path)
    assert s.name == path.stem
    assert "/work/" not in path.read_text(encoding="utf-8")  # no developer-machine paths
    assert occupied_endpoints(s) == []
    assert len({r.start for r in s.robots}) == len(s.robots)
    assert len({r.goal for r in s.robots}) == len(s.robots)
    for r in s.robots:
        free = _planning_grid(s, r)
        assert free[r.start[1], r.start[0]], f"{r.id} starts in the inflated zone"
        assert free[r.goal[1], r.goal[0]], f"{r.id} goal in the inflated zone"
        assert _reachable(free, r.start, r.goal), f"{r.id} cannot reach its goal"


def test_bundled_scenarios_load_from_any_cwd(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.chdir(tmp_path)
    assert load_scenario(SCENARIOS / "thesis-working.yaml").map.width == 50


@pytest.mark.parametrize(
    ("stem", "speeds", "stop_zone"),
    [
        ("thesis-working", (1.5, 0.7, 0.7, 0.8, 1.2), 0.4),
        ("thesis-nonworking", (1.6,) * 5, 0.2),
        ("thesis-working-noisy", (1.5, 0.7, 0.7, 0.8, 1.2), 0.4),
        ("thesis-nonworking-noisy", (1.6,) * 5, 0.2),
    ],
)
def test_thesis_cases_as_published(stem: str, speeds: tuple[float, ...], stop_zone: float) -> None:
    s = load_scenario(SCENARIOS / f"{stem}.yaml")
    assert [r.id for r in s.robots] == ["r1", "r2", "r3", "r4", "r5"]
    assert tuple(r.speed for r in s.robots) == speeds
    for r in s.robots:
        assert (r.start, r.goal) == THESIS_CELLS[r.id]
        assert r.stop_zone == stop_zone
        assert (r.length, r.width, r.safe_margin, r.collision_margin) == (0.2, 0.2, 0.02, 0.0)
        assert (r.turn_rate, r.max_waiting_time, r.scan_first, r.tolerance) == (
            360.0, 1500, False, 2.0,
        )
    assert (s.map.width, s.map.height, s.map.resolution) == (50, 50, 0.255)
    laser = s.laser
    assert (laser.rate, laser.fov, laser.angle_increment, laser.max_range) == (140, 180, 2, 10)
    noisy = stem.endswith("noisy")
    assert laser.phase == (None if noisy else 0)
    assert laser.phase_step == 1
    assert s.timing.jitter == (50 if noisy else 0)
    assert s.planner.inflation is None and s.planner.combine_zigzag
    assert s.inflation_m(s.robots[0]) == pytest.approx(0.12)
    assert (s.recovery.backoff_steps, s.recovery.max_replans) == ((1, 2, 3), 2)
    assert s.check.properties == ("no_collision", "in_free_space", "all_reach", "no_stuck")
    assert s.check.horizon is None


def test_movingai_scenario_takes_the_first_scen_pairs() -> None:
    s = load_scenario(SCENARIOS / "movingai-8.yaml")
    assert (s.map.width, s.map.height, s.map.resolution) == (32, 32, 0.255)
    assert [r.id for r in s.robots] == [f"r{i}" for i in range(1, 9)]
    # .scen lines 1 and 2: "11 6 7 18" and "29 9 1 16" (x, row); y = 31 - row
    assert (s.robots[0].start, s.robots[0].goal) == ((11, 25), (7, 13))
    assert (s.robots[1].start, s.robots[1].goal) == ((29, 22), (1, 15))
    assert all(r.speed == 0.5 and r.width == 0.2 and r.length == 0.2 for r in s.robots)


def test_from_scen_first_skips_pairs(tmp_path: Path) -> None:
    scen = ROOT / "maps" / "random-32-32-10-random-1.scen"
    path = _write(tmp_path, (
        f"map: {{file: {ROOT / 'maps' / 'random-32-32-10.map'}, resolution: 0.5}}\n"
        f"robots: {{from_scen: {scen}, count: 1, first: 1}}\n"
    ))
    s = load_scenario(path)
    assert s.map.resolution == 0.5
    assert [(r.id, r.start, r.goal) for r in s.robots] == [("r1", (29, 22), (1, 15))]


# ---------------------------------------------------------------------------
# resolution rules


def test_defaults_apply_unless_a_robot_overrides(tmp_path: Path) -> None:
    robots = (
        "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}}\n"
        "  - {id: b, start: {pixel: [25, 5]}, goal: {pixel: [48, 35]}, speed: 1, stop_zone: 0}\n"
    )
    s = load_scenario(_scenario(tmp_path, robots, "defaults: {speed: 0.5, tolerance: 1}\n"))
    a, b = s.robots
    assert (a.speed, a.stop_zone, a.tolerance) == (0.5, 0.4, 1.0)  # 0.4: RobotSpec default
    assert (b.speed, b.stop_zone, b.tolerance) == (1.0, 0.0, 1.0)
    assert isinstance(b.speed, float)
    assert s.name == "s"  # file stem
    assert s.laser.phase == 0 and s.timing.jitter == 0  # section defaults


@pytest.mark.parametrize(
    ("start", "goal"),
    [
        ("{pixel: [15, 5]}", "{pixel: [48, 45]}"),
        ("{cell: [5, 34]}", "{cell: [45, 1]}"),
        # cell centres: -10 + 5.5*0.255, -10 + 34.5*0.255; -10 + 45.5*0.255, -10 + 1.5*0.255
        ("{world: [-8.5975, -1.2025]}", "{world: [1.6025, -9.6175]}"),
        ("{world: [-8.7, -1.3]}", "{world: [1.5, -9.6]}"),  # inside the same cells
    ],
)
def test_three_coordinate_forms_name_the_same_cell(tmp_path: Path, start: str, goal: str) -> None:
    s = load_scenario(_scenario(tmp_path, f"  - {{id: a, start: {start}, goal: {goal}}}\n"))
    assert (s.robots[0].start, s.robots[0].goal) == ((5, 34), (45, 1))


def test_world_coordinates_floor_into_cells(tmp_path: Path) -> None:
    # world (-8.72, -1.30): (1.28/0.255, 8.70/0.255) = (5.02, 34.12) -> (5, 34)
    # world (-8.73, -1.34): (1.27/0.255, 8.66/0.255) = (4.98, 33.96) -> (4, 33)
    robots = (
        "  - {id: a, start: {world: [-8.72, -1.30]}, goal: {pixel: [48, 45]}}\n"
        "  - {id: b, start: {world: [-8.73, -1.34]}, goal: {pixel: [48, 45]}}\n"
    )
    s = load_scenario(_scenario(tmp_path, robots))
    assert [r.start for r in s.robots] == [(5, 34), (4, 33)]


def test_phase_any_means_every_phase(tmp_path: Path) -> None:
    s = load_scenario(_scenario(tmp_path, ONE_ROBOT, "laser: {phase: any, phase_step: 7}\n"))
    assert (s.laser.phase, s.laser.phase_step, s.laser.rate) == (None, 7, 140)


def test_sections_resolve(tmp_path: Path) -> None:
    extra = (
        "planner: {inflation: 0.3, combine_zigzag: false}\n"
        "recovery: {backoff_steps: [2], max_replans: 0, route_tree_limit: 5}\n"
        "check: {properties: [no_livelock], horizon: 9000}\n"
        "timing: {jitter: 10}\n"
    )
    s = load_scenario(_scenario(tmp_path, ONE_ROBOT, extra))
    assert (s.planner.inflation, s.planner.combine_zigzag) == (0.3, False)
    assert (s.recovery.backoff_steps, s.recovery.max_replans) == ((2,), 0)
    assert s.recovery.route_tree_limit == 5
    assert (s.check.properties, s.check.horizon, s.timing.jitter) == (("no_livelock",), 9000, 10)
    assert s.inflation_m(s.robots[0]) == 0.3


# ---------------------------------------------------------------------------
# bad input: each names the file and the key


def test_missing_file(tmp_path: Path) -> None:
    err = _error(tmp_path / "nope.yaml")
    assert err.file == str(tmp_path / "nope.yaml") and "not found" in err.problem


def test_unreadable_inputs(tmp_path: Path) -> None:
    assert "directory" in _error(tmp_path).problem
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"name: caf\xe9\n")
    assert "UTF-8" in _error(bad).problem


def test_empty_sections_mean_defaults_and_other_types_are_errors(tmp_path: Path) -> None:
    s = load_scenario(_scenario(tmp_path, ONE_ROBOT, "defaults:\nlaser:\ncheck:\n"))
    assert s.robots[0] == RobotSpec("a", (5, 34), (45, 1))
    err = _error(_scenario(tmp_path, ONE_ROBOT, "laser: 140\n"))
    assert (err.key, err.expected, err.found) == ("laser", "a mapping", 140)
    err = _error(_scenario(tmp_path, ONE_ROBOT, "speed: 1\n"))
    assert err.key == "speed" and "defaults" in str(err.hint)
    err = _error(_scenario(tmp_path, ONE_ROBOT, "check: {properties: [all_reached]}\n"))
    assert err.hint == "did you mean 'all_reach'?"


def test_malformed_yaml_reports_line_and_column(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "name: x\nrobots: [a, b\nmap: m.yaml\n"))
    assert "malformed YAML at line" in err.problem and "column" in err.problem
    err = _error(_write(tmp_path, "name: x\n  bad: 1\n"))
    assert "line 2, column 6" in err.problem


def test_top_level_must_be_a_mapping(tmp_path: Path) -> None:
    assert "mapping" in str(_error(_write(tmp_path, "- a\n- b\n")))
    assert "empty" in _error(_write(tmp_path, "# nothing\n")).problem


def test_unknown_key_suggests_the_close_one(tmp_path: Path) -> None:
    robots = "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}, sped: 1}\n"
    err = _error(_scenario(tmp_path, robots))
    assert err.key == "robots[0].sped" and err.problem == "unknown key"
    assert err.hint == "did you mean 'speed'?"
    assert "robots[0].sped: unknown key" in str(err) and "did you mean 'speed'?" in str(err)
    err = _error(_scenario(tmp_path, ONE_ROBOT, "lazer: {rate: 100}\n"))
    assert (err.key, err.hint) == ("lazer", "did you mean 'laser'?")
    err = _error(_scenario(tmp_path, ONE_ROBOT, "laser: {phse: 3}\n"))
    assert (err.key, err.hint) == ("laser.phse", "did you mean 'phase'?")


def test_duplicate_yaml_key_is_an_error(tmp_path: Path) -> None:
    err = _error(_scenario(tmp_path, ONE_ROBOT, "defaults:\n  speed: 1\n  speed: 2\n"))
    assert "duplicate key 'speed'" in err.problem and "line 4" in err.problem


def test_negative_speed(tmp_path: Path) -> None:
    robots = (
        "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}}\n"
        "  - {id: b, start: {pixel: [25, 5]}, goal: {pixel: [48, 35]}, speed: -0.5}\n"
    )
    err = _error(_scenario(tmp_path, robots))
    assert (err.key, err.problem, err.found) == ("robots[1].speed", "out of range", -0.5)
    assert err.expected == "a number > 0 (m/s)"
    err = _error(_scenario(tmp_path, ONE_ROBOT, "defaults: {speed: 0}\n"))
    assert err.key == "defaults.speed"


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("defaults: {width: 0}\n", "defaults.width"),
        ("defaults: {safe_margin: -0.01}\n", "defaults.safe_margin"),
        ("defaults: {turn_rate: -1}\n", "defaults.turn_rate"),
        ("defaults: {tolerance: -1}\n", "defaults.tolerance"),
        ("defaults: {max_waiting_time: 0}\n", "defaults.max_waiting_time"),
        ("defaults: {max_waiting_time: 1500.0}\n", "defaults.max_waiting_time"),
        ("defaults: {start_heading: 8}\n", "defaults.start_heading"),
        ("defaults: {speed: 1e3}\n", "defaults.speed"),
        ("defaults: {speed: .nan}\n", "defaults.speed"),
        ("timing: {jitter: -1}\n", "timing.jitter"),
        ("laser: {phase_step: 0}\n", "laser.phase_step"),
        ("laser: {phase: -1}\n", "laser.phase"),
        ("laser: {phase: sometimes}\n", "laser.phase"),
        ("laser: {fov: 361}\n", "laser.fov"),
        ("planner: {inflation: -0.1}\n", "planner.inflation"),
        ("planner: {inflation: automatic}\n", "planner.inflation"),
        ("recovery: {backoff_steps: []}\n", "recovery.backoff_steps"),
        ("recovery: {backoff_steps: [1, 0]}\n", "recovery.backoff_steps[1]"),
        ("recovery: {max_replans: -1}\n", "recovery.max_replans"),
        ("recovery: {route_tree_limit: 0}\n", "recovery.route_tree_limit"),
        ("check: {properties: [no_colision]}\n", "check.properties[0]"),
        ("check: {horizon: 0}\n", "check.horizon"),
        ("name: 3\n", "name"),
    ],
)
def test_out_of_range_values_are_named(tmp_path: Path, extra: str, key: str) -> None:
    assert _error(_scenario(tmp_path, ONE_ROBOT, extra)).key == key


def test_phase_must_be_below_the_scan_period(tmp_path: Path) -> None:
    err = _error(_scenario(tmp_path, ONE_ROBOT, "laser: {rate: 100, phase: 100}\n"))
    assert (err.key, err.found) == ("laser.phase", 100)
    assert err.expected == 'an integer 0..99 (ms) or "any"'
    assert load_scenario(_scenario(tmp_path, ONE_ROBOT, "laser: {rate: 100, phase: 99}\n"))


def test_duplicate_robot_id_names_both_indices(tmp_path: Path) -> None:
    robots = (
        "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}}\n"
        "  - {id: b, start: {pixel: [25, 5]}, goal: {pixel: [48, 35]}}\n"
        "  - {id: a, start: {pixel: [5, 25]}, goal: {pixel: [48, 25]}}\n"
    )
    err = _error(_scenario(tmp_path, robots))
    assert err.key == "robots[2].id" and "robots[0]" in err.problem and "'a'" in err.problem


def test_bool_is_not_a_number(tmp_path: Path) -> None:
    err = _error(_scenario(tmp_path, ONE_ROBOT, "defaults: {speed: true}\n"))
    assert (err.key, err.problem, err.found) == ("defaults.speed", "wrong type", True)
    err = _error(_scenario(tmp_path, ONE_ROBOT, "laser: {rate: yes}\n"))
    assert err.key == "laser.rate"
    err = _error(_scenario(tmp_path, ONE_ROBOT, "defaults: {scan_first: 1}\n"))
    assert (err.key, err.expected) == ("defaults.scan_first", "true or false")


def test_two_coordinate_forms(tmp_path: Path) -> None:
    robots = "  - {id: a, start: {pixel: [15, 5], cell: [5, 34]}, goal: {pixel: [48, 45]}}\n"
    err = _error(_scenario(tmp_path, robots))
    assert err.key == "robots[0].start" and err.problem == "give exactly one coordinate form"
    assert err.found == ["cell", "pixel"]


@pytest.mark.parametrize(
    ("coord", "key"),
    [
        ("{pixel: [50, 5]}", "robots[0].start.pixel"),
        ("{cell: [-1, 3]}", "robots[0].start.cell"),
        ("{world: [2.0, 2.8]}", "robots[0].start.world"),  # y: 12.8/0.255 = 50.2 -> 50
        ("{pixel: [1.5, 3]}", "robots[0].start.pixel"),
        ("{cell: [1, 2, 3]}", "robots[0].start.cell"),
        ("{grid: [1, 2]}", "robots[0].start.grid"),
    ],
)
def test_bad_start(tmp_path: Path, coord: str, key: str) -> None:
    robots = f"  - {{id: a, start: {coord}, goal: {{pixel: [48, 45]}}}}\n"
    err = _error(_scenario(tmp_path, robots))
    assert err.key == key


def test_start_outside_the_map_shows_the_cell(tmp_path: Path) -> None:
    robots = "  - {id: a, start: {cell: [50, 3]}, goal: {pixel: [48, 45]}}\n"
    err = _error(_scenario(tmp_path, robots))
    assert (err.key, err.problem, err.found) == (
        "robots[0].start.cell", "cell (50,3) is outside the map", [50, 3],
    )
    assert err.expected == "0 <= x < 50 and 0 <= y < 50"
    robots = "  - {id: a, start: {pixel: [0, 50]}, goal: {cell: [1, 1]}}\n"
    err = _error(_scenario(tmp_path, robots))
    assert err.problem == "cell (50,49) is outside the map"


def test_missing_and_ill_typed_robot_entries(tmp_path: Path) -> None:
    assert _error(_scenario(tmp_path, "  - {id: a, start: {pixel: [1, 1]}}\n")).key == (
        "robots[0].goal"
    )
    err = _error(_scenario(tmp_path, "  - {id: 7, start: {pixel: [1, 1]}, goal: {cell: [1, 1]}}\n"))
    assert err.key == "robots[0].id" and err.hint is not None
    assert _error(_write(tmp_path, f"map: {THESIS_MAP}\nrobots: []\n")).key == "robots"
    assert _error(_write(tmp_path, "robots: []\n")).key == "map"


def test_two_robots_on_one_start_cell(tmp_path: Path) -> None:
    robots = (
        "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}}\n"
        "  - {id: b, start: {cell: [5, 34]}, goal: {pixel: [48, 35]}}\n"
    )
    err = _error(_scenario(tmp_path, robots))
    assert err.key == "robots[1].start" and "robots[0]" in err.problem


def test_missing_map_file_is_named_at_the_map_key(tmp_path: Path) -> None:
    err = _error(_write(tmp_path, "map: nowhere.yaml\nrobots:\n" + ONE_ROBOT))
    assert (err.key, err.problem) == ("map", "map file not found")
    err = _error(_write(tmp_path, "map: {file: nowhere.map, resolution: 0.5}\nrobots:\n"))
    assert err.key == "map.file"
    err = _error(_write(tmp_path, f"map: {{file: {THESIS_MAP}, resolution: 1}}\nrobots:\n"))
    assert (err.key, err.file) == ("map.resolution", str(tmp_path / "s.yaml"))
    err = _error(_write(tmp_path, f"map: {{file: {THESIS_MAP}, res: 1}}\nrobots:\n"))
    assert (err.key, err.hint) == ("map.res", "did you mean 'resolution'?")


def test_map_errors_come_through_from_the_map_loader(tmp_path: Path) -> None:
    bad_map = _write(tmp_path, "image: missing.pgm\nresolution: 0.1\norigin: [0, 0, 0]\n", "m.yaml")
    err = _error(_write(tmp_path, "map: m.yaml\nrobots:\n" + ONE_ROBOT))
    assert err.file is not None and err.file.endswith("m.yaml") and err.file == str(bad_map)


def test_from_scen_count_beyond_the_file(tmp_path: Path) -> None:
    path = _write(tmp_path, (
        f"map: {{file: {ROOT / 'maps' / 'random-32-32-10.map'}, resolution: 0.5}}\n"
        f"robots: {{from_scen: {ROOT / 'maps' / 'random-32-32-10-random-1.scen'}, "
        "first: 300, count: 162}\n"
    ))
    err = _error(path)
    assert err.key == "robots.count" and "461" in err.problem


# ---------------------------------------------------------------------------
# occupied endpoints and digest


def test_occupied_endpoints_flags_a_start_in_an_obstacle(tmp_path: Path) -> None:
    # block A covers rows 8-25, cols 18-22: pixel (10, 20) = cell (20, 39)
    robots = (
        "  - {id: a, start: {pixel: [15, 5]}, goal: {pixel: [48, 45]}}\n"
        "  - {id: b, start: {pixel: [10, 20]}, goal: {pixel: [48, 35]}}\n"
    )
    s = load_scenario(_scenario(tmp_path, robots))
    errors = occupied_endpoints(s)
    assert [e.key for e in errors] == ["robots[1].start"]
    assert "(20,39)" in errors[0].problem and "row 10, col 20" in errors[0].problem
    assert "occupied" in errors[0].problem and errors[0].file == str(s.path)


def test_digest_is_stable_and_tracks_every_value(tmp_path: Path) -> None:
    base = load_scenario(SCENARIOS / "thesis-working.yaml")
    assert len(base.digest) == 64
    assert load_scenario(SCENARIOS / "thesis-working.yaml").digest == base.digest
    text = (SCENARIOS / "thesis-working.yaml").read_text(encoding="utf-8")
    text = text.replace(f"map: ../maps/{THESIS_MAP.name}", f"map: {THESIS_MAP}")
    moved = _write(tmp_path, text, "thesis-working.yaml")
    assert load_scenario(moved).digest == base.digest  # the path does not matter
    faster = _write(tmp_path, text.replace("speed: 0.8}", "speed: 0.81}"), "thesis-working.yaml")
    assert load_scenario(faster).digest != base.digest
    jitter = _write(tmp_path, text.replace("jitter: 0", "jitter: 1"), "thesis-working.yaml")
    assert load_scenario(jitter).digest != base.digest
    other = load_scenario(SCENARIOS / "thesis-nonworking.yaml")
    assert other.digest != base.digest
