"""Discretization rules against the worked examples of thesis-cases.md and hand values."""

from __future__ import annotations

import math

import pytest

from tamodel.discretization import (
    HEADINGS,
    all_lane_offsets,
    collision_distance,
    crossing_ms,
    diagonal_ms,
    edge_ms,
    heading_of,
    lane_offsets,
    nyquist_max_speed,
    perceived_switch_ms,
    round_half_up,
    turn_ms,
    turn_steps,
    violates_nyquist,
    visibility_offsets,
    visible,
)

RES = 0.255
ROBOT = {"length": 0.2, "width": 0.2, "safe_margin": 0.02}


def rot90(offset: tuple[int, int]) -> tuple[int, int]:
    return (-offset[1], offset[0])


def test_headings_are_ccw_from_east() -> None:
    assert HEADINGS[0] == (1, 0) and HEADINGS[1] == (1, 1) and HEADINGS[2] == (0, 1)
    assert HEADINGS[4] == (-1, 0) and HEADINGS[6] == (0, -1) and HEADINGS[7] == (1, -1)
    for h, (dx, dy) in enumerate(HEADINGS):
        assert heading_of(dx, dy) == h
        assert math.isclose(math.atan2(dy, dx) % (2 * math.pi), h * math.pi / 4)
    with pytest.raises(ValueError):
        heading_of(2, 0)
    with pytest.raises(ValueError):
        heading_of(0, 0)


def test_round_half_up() -> None:
    assert round_half_up(2.5) == 3
    assert round_half_up(3.5) == 4  # not banker's rounding
    assert round_half_up(-2.5) == -2
    assert round_half_up(0.4999) == 0
    assert round_half_up(2.4999999999999) == 3  # float noise just below .5 counts as .5
    assert round_half_up(1000 * 0.255 / 1.5) == 170


@pytest.mark.parametrize(
    ("speed", "edge", "diag"),
    [(1.5, 170, 240), (0.7, 364, 515), (0.8, 319, 451), (1.2, 213, 301), (1.6, 159, 225)],
)
def test_crossing_times_of_the_study(speed: float, edge: int, diag: int) -> None:
    assert edge_ms(RES, speed) == edge
    assert diagonal_ms(RES, speed) == diag
    for h in range(8):
        assert crossing_ms(RES, speed, h) == (diag if h % 2 else edge)


def test_diagonal_rounds_from_rounded_edge() -> None:
    # 1000*0.255/0.7 = 364.29 -> 364; 364*sqrt2 = 514.77 -> 515 (unrounded: 515.18 -> 515)
    # 0.8: 318.75 -> 319; 319*sqrt2 = 451.13 -> 451 (unrounded 450.78 -> 451) - and for 1.2:
    # 212.5 -> 213 (half up); 213*sqrt2 = 301.23 -> 301 (unrounded 300.52 -> 301)
    assert diagonal_ms(RES, 1.2) == round_half_up(213 * math.sqrt(2))
    with pytest.raises(ValueError):
        edge_ms(RES, 0.0)


def test_turns() -> None:
    assert turn_steps(0, 0) == 0
    assert turn_steps(0, 1) == 1 and turn_steps(1, 0) == 1
    assert turn_steps(7, 1) == 2 and turn_steps(1, 7) == 2
    assert turn_steps(0, 4) == 4 and turn_steps(2, 6) == 4
    assert turn_steps(0, 5) == 3
    assert turn_ms(0, 1, 360) == 125
    assert turn_ms(0, 4, 360) == 500
    assert turn_ms(3, 3, 360) == 0
    assert turn_ms(0, 4, 0) == 0  # turn_rate 0: turning takes no time
    assert turn_ms(0, 1, 90) == 500
    assert turn_ms(0, 1, 100) == 450


def test_lanes_working_case() -> None:
    lanes = all_lane_offsets(RES, stop_zone=0.4, **ROBOT)
    assert lanes[0] == ((1, 0), (2, 0), (3, 0))
    assert lanes[1] == ((0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (2, 2), (2, 3), (3, 2))


def test_lanes_non_working_case() -> None:
    assert lane_offsets(0, RES, stop_zone=0.2, **ROBOT) == ((1, 0), (2, 0))
    assert lane_offsets(1, RES, stop_zone=0.2, **ROBOT) == (
        (0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (2, 2),
    )


@pytest.mark.parametrize("stop_zone", [0.0, 0.2, 0.4, 0.75, 1.3])
def test_lanes_of_all_headings_are_rotations(stop_zone: float) -> None:
    lanes = all_lane_offsets(RES, stop_zone=stop_zone, **ROBOT)
    for h in range(8):
        assert lanes[(h + 2) % 8] == tuple(sorted(rot90(o) for o in lanes[h]))
        # symmetric about the heading axis: mirror E lane over x, NE lane over the diagonal
        mirror = (lambda o: (o[0], -o[1])) if h == 0 else (lambda o: (o[1], o[0]))
        if h in (0, 1):
            assert set(map(mirror, lanes[h])) == set(lanes[h])
        assert (0, 0) not in lanes[h]
        assert HEADINGS[h] in lanes[h]  # the cell being entered always blocks


def test_lane_bounds_are_inclusive() -> None:
    # res 1, robot 1 x 0 with no margin: ahead = 1 + 0.5 + 1 + 0.5 = 3 exactly, side 0
    assert lane_offsets(0, 1.0, length=1.0, width=0.0, safe_margin=0.0, stop_zone=1.0) == (
        (1, 0), (2, 0), (3, 0),
    )
    # side exactly one cell: width/2 + margin + width/2 = 1 -> rows -1..1
    wide = lane_offsets(0, 1.0, length=0.0, width=0.5, safe_margin=0.5, stop_zone=0.0)
    assert wide == ((1, -1), (1, 0), (1, 1))


def test_collision_distance() -> None:
    assert collision_distance(0.2, 0.0, 0.2, 0.0) == pytest.approx(0.2)
    assert collision_distance(0.2, 0.05, 0.2, 0.05) == pytest.approx(0.25)
    assert collision_distance(0.2, 0.05, 0.4, 0.1) == pytest.approx(0.4)
    assert collision_distance(0.2, 0.0, 0.2, 0.0) < RES  # robots in different cells never touch


def test_nyquist() -> None:
    assert nyquist_max_speed(RES, 140) == pytest.approx(0.9107, abs=1e-4)
    # rule: period < edge_ms / 2, i.e. 280 < edge_ms
    assert not violates_nyquist(RES, 0.7, 140)  # 364
    assert not violates_nyquist(RES, 0.8, 140)  # 319
    assert violates_nyquist(RES, 1.2, 140)  # 213
    assert violates_nyquist(RES, 1.5, 140)  # 170
    assert violates_nyquist(RES, 1.6, 140)  # 159
    # at the printed limit 0.9107 m/s the edge time is exactly 280 ms: still a violation
    assert edge_ms(RES, nyquist_max_speed(RES, 140)) == 280
    assert violates_nyquist(RES, nyquist_max_speed(RES, 140), 140)
    assert not violates_nyquist(RES, 0.9, 140)  # 283 ms


def test_nyquist_boundary_is_strict() -> None:
    # edge exactly 280 ms (res 0.28, speed 1.0): 140 < 140 is false -> violates
    assert edge_ms(0.28, 1.0) == 280
    assert violates_nyquist(0.28, 1.0, 140)
    assert not violates_nyquist(0.281, 1.0, 140)


def test_perceived_switch() -> None:
    assert perceived_switch_ms(170) == 85
    assert perceived_switch_ms(171) == 86
    for crossing in (1, 2, 159, 225, 240, 515):
        switch = perceived_switch_ms(crossing)
        assert (switch - 1) * 2 < crossing <= switch * 2


def test_visible_field_of_view() -> None:
    assert visible(0, 0, 0, RES, 10, 0.0)
    assert visible(0, 1, 0, RES, 180, 10)  # exactly 90 degrees: inclusive
    assert visible(0, -1, 0, RES, 180, 10)
    assert not visible(-1, 1, 0, RES, 180, 10)
    assert not visible(-1, 0, 0, RES, 180, 10)
    assert visible(1, 0, 1, RES, 90, 10)  # 45 degrees off NE
    assert not visible(1, -1, 1, RES, 90, 10)
    assert visible(-1, 0, 0, RES, 360, 10)
    assert visible(3, -5, 6, RES, 120, 10)  # S heading, about 31 degrees off


def test_visible_range() -> None:
    assert visible(2, 0, 0, 0.5, 180, 1.0)  # exactly 1.0 m: inclusive
    assert not visible(2, 1, 0, 0.5, 180, 1.0)
    assert visible(3, 2, 0, RES, 180, 1.0)  # 0.919 m
    assert not visible(4, 0, 0, RES, 180, 1.0)  # 1.02 m


def test_visibility_offsets() -> None:
    everywhere = visibility_offsets(0, 0.5, 360, 1.0)
    assert len(everywhere) == 13  # dx^2 + dy^2 <= 4
    front = visibility_offsets(0, 0.5, 180, 1.0)
    assert front == {(0, 0), (0, 1), (0, -1), (0, 2), (0, -2), (1, 0), (1, 1), (1, -1), (2, 0)}
    north = visibility_offsets(2, 0.5, 180, 1.0)
    assert north == {rot90(o) for o in front}
    for h in range(8):
        table = visibility_offsets(h, RES, 180, 10.0)
        assert all(visible(dx, dy, h, RES, 180, 10.0) for dx, dy in table)
