"""The model's semantics on small scenarios, against outcomes computed by hand (DESIGN §4-7).

Every scenario here is a file in scenarios/ whose header comment states what happens;
each test first derives the expected times and cells from DESIGN's rules (half-up
rounding, 0.255 m cells, 510 ms per cell at 0.5 m/s, 250 ms per 90 deg turn at
360 deg/s, scans every 140 ms from the phase, arrival > scan > decision) and then
checks the interpreter's run, step by step where it matters. Tests marked
`xfail(strict=True)` pin a place where the model contradicts DESIGN (a model bug the
lead fixes; the marker comes off with the fix).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from tamodel import discretization as disc
from tamodel.scenario import Scenario, Timing
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, ListChooser, RandomChooser, Run, verdicts
from tamodel.system import build_system
from tamodel.trace import Choice, Step

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
RES = 0.255
EDGE = 510  # round(1000 * 0.255 / 0.5)
DIAG = 721  # round(510 * sqrt 2)
RATE = 140
COLLISION_CELLS = 0.2 / RES  # collision distance (width 0.2 m, margin 0) in cells


# -- helpers ---------------------------------------------------------------------
@cache
def scenario(name: str) -> Scenario:
    return load_scenario(SCENARIOS / f"{name}.yaml")


@cache
def interpreter(name: str) -> Interpreter:
    return Interpreter(build_system(scenario(name)).model)


def interpreter_for(sc: Scenario) -> Interpreter:
    return Interpreter(build_system(sc).model)


class PickByLabel:
    """Chooses by (process, edge label) whatever the time: robust to a shifted instant."""

    def __init__(self, picks: dict[tuple[str, str], int]) -> None:
        self.picks = picks

    def choose(self, time: int, process: str, label: str, names: Sequence[str],
               options: Sequence[tuple[int, ...]]) -> int:
        return self.picks.get((process, label), 0)


def run_of(name: str, seed: int = 0, **kw: Any) -> Run:
    return interpreter(name).run(RandomChooser(seed), **kw)


def events(run: Run, robot: str | None = None, label: str | None = None) -> list[tuple[int, str]]:
    """(time, label) of the events of one robot (and label), in order."""
    return [(st.time, e.label) for st in run.trace.steps for e in st.events
            if (robot is None or e.robot == robot) and (label is None or e.label == label)]


def times(run: Run, robot: str, label: str) -> list[int]:
    return [t for t, _ in events(run, robot, label)]


def step_at(run: Run, t: int) -> Step:
    (step,) = [st for st in run.trace.steps if st.time == t]
    return step


def state(step: Step, robot: str) -> dict[str, Any]:
    (r,) = [r for r in step.robots if r["id"] == robot]
    return r


def record(step: Step, robot: str, of: int) -> list[int]:
    """robot's recorded cell of robot number `of` after this step ([-1, -1] = unseen)."""
    return list(state(step, robot)["record"][of])


def scanned(step: Step, robot: str) -> bool:
    return any(e.robot == robot and e.label == "scan" for e in step.events)


def violation(run: Run, prop: str) -> Any:
    (v,) = [v for v in run.violations if v.property == prop]
    return v


def has(run: Run, prop: str) -> bool:
    return any(v.property == prop for v in run.violations)


def in_lane(offset: tuple[int, int], heading: int, sc: Scenario, k: int = 0) -> bool:
    r = sc.robots[k]
    lane = disc.lane_offsets(heading, RES, r.length, r.width, r.safe_margin, r.stop_zone)
    return offset in lane


def min_distance(run: Run, a: str, b: str) -> tuple[float, float]:
    """(metres, time) of the closest approach of a and b, from the trace's pos fields.

    Between consecutive steps every robot moves on a straight line at constant speed
    (DESIGN §4 Motion), so the relative motion is one segment per pair of steps and
    its closest point to the origin is exact (up to the 4-decimal pos rounding).
    """
    best = (math.inf, 0.0)
    steps = run.trace.steps
    for s0, s1 in zip(steps, steps[1:], strict=False):
        pa0, pb0 = state(s0, a)["pos"], state(s0, b)["pos"]
        pa1, pb1 = state(s1, a)["pos"], state(s1, b)["pos"]
        r0 = (pa0[0] - pb0[0], pa0[1] - pb0[1])
        r1 = (pa1[0] - pb1[0], pa1[1] - pb1[1])
        w = (r1[0] - r0[0], r1[1] - r0[1])
        ww = w[0] ** 2 + w[1] ** 2
        u = 0.0 if ww == 0 else min(1.0, max(0.0, -(r0[0] * w[0] + r0[1] * w[1]) / ww))
        d = math.hypot(r0[0] + u * w[0], r0[1] + u * w[1])
        if d < best[0]:
            best = (d, s0.time + u * (s1.time - s0.time))
    return best[0] * RES, best[1]


def check_perception(run: Run, sc: Scenario) -> tuple[int, int]:
    """Every record a scan writes is the other robot's perceived cell, or -1 if unseen;
    a crossing robot is perceived in the cell it left while elapsed*2 < crossing and in
    the cell it enters after that. Returns (records checked, of robots crossing)."""
    ids = [r.id for r in sc.robots]
    crossing_since: dict[str, int] = {}
    seen = crossing = 0
    for step in run.trace.steps:
        for e in step.events:
            if e.label == "turned":  # the crossing starts when the turn ends
                crossing_since[e.robot] = step.time
        for i, rid in enumerate(ids):
            if not scanned(step, rid):
                continue
            for j, other in enumerate(ids):
                rec = record(step, rid, j)
                if j == i or rec == [-1, -1]:
                    continue
                o = state(step, other)
                assert rec == o["perceived"], (step.time, rid, other)
                seen += 1
                if o["mover"] in ("Crossing", "Crossing2"):
                    dx, dy = o["to"][0] - o["cell"][0], o["to"][1] - o["cell"][1]
                    ms = disc.crossing_ms(RES, sc.robots[j].speed, disc.heading_of(dx, dy))
                    elapsed = step.time - crossing_since[other]
                    expected = o["cell"] if 2 * elapsed < ms else o["to"]
                    assert rec == expected, (step.time, rid, other, elapsed)
                    crossing += 1
    return seen, crossing


# -- 1. head-on in the one-lane corridor -----------------------------------------------
def test_corridor_headon_waits_backs_off_and_ends_stuck() -> None:
    """west (2,4)->(11,2) and east (11,4)->(2,2) meet in the one-lane corridor.

    west: S to (2,3) 510 ms, turn S->E 250 ms, then 510 ms per cell: (3,3) 1270,
    (4,3) 1780, (5,3) 2290 ms; east mirrors it to (8,3). At 2290 each records the
    other 3 cells ahead, inside the lane (step 0.255 + 0.1 + 0.4 + 0.1 = 0.855 m =
    3.35 cells): both WAIT. Recovery needs waits*140 >= 1500, i.e. 11 blocked scans;
    the back-off does not turn (heading stays), then the replan marks the lane of
    (5,3) -> E, cells (6..8,3), occupied: the corridor is the only way, no detour, so
    the robot is STUCK where its back-off ended.
    """
    sc = scenario("corridor-headon")
    run = run_of("corridor-headon")
    assert times(run, "west", "arrive")[:4] == [510, 1270, 1780, 2290]
    assert times(run, "west", "decide-wait") == times(run, "east", "decide-wait") == [2290]
    at = step_at(run, 2290)
    assert state(at, "west")["cell"] == [5, 3] and state(at, "east")["cell"] == [8, 3]
    assert record(at, "west", 1) == [8, 3] and record(at, "east", 0) == [5, 3]
    assert in_lane((3, 0), 0, sc) and not in_lane((4, 0), 0, sc)

    maxwait = math.ceil(1500 / RATE)
    assert maxwait == 11
    for rid, sign in (("west", -1), ("east", 1)):
        (t_rec,) = times(run, rid, "recover")
        rec_step = step_at(run, t_rec)
        assert scanned(rec_step, rid)  # recovery is decided at a scan
        assert state(rec_step, rid)["waits"] == maxwait
        assert maxwait * RATE >= 1500 > (maxwait - 1) * RATE
        # the wait counter grows by one per blocked scan until then
        waits = [state(st, rid)["waits"] for st in run.trace.steps
                 if 2290 <= st.time <= t_rec and scanned(st, rid)]
        assert waits == sorted(waits) and len(set(waits)) == len(waits)
        (choice,) = [c for c in run.trace.choices if c.process == f"Controller_{rid}"]
        assert (choice.time, choice.label) == (t_rec, "recover")
        back = sc.recovery.backoff_steps[choice.values["b"]]
        steps = times(run, rid, "back-step")
        assert steps == [t_rec + EDGE * n for n in range(back)]
        heading = state(rec_step, rid)["heading"]
        for st in run.trace.steps:
            if st.time >= t_rec:
                assert state(st, rid)["heading"] == heading  # backing does not turn
        (t_stuck,) = times(run, rid, "stuck")
        assert t_stuck == t_rec + EDGE * back
        x0 = 5 if rid == "west" else 8
        assert state(step_at(run, t_stuck), rid)["cell"] == [x0 + sign * back, 3]
        assert times(run, rid, "replan") == []
    assert {r.final_mode for r in run.robots} == {"STUCK"}
    assert not has(run, "no_collision") and has(run, "no_stuck")


def test_corridor_headon_every_backoff_choice_ends_stuck() -> None:
    """All 3 x 3 back-off choices: never a detour through a one-lane corridor."""
    it = interpreter("corridor-headon")
    for bw in range(3):
        for be in range(3):
            run = it.run(PickByLabel({("Controller_west", "recover"): bw,
                                      ("Controller_east", "recover"): be}),
                         stop_at_violation=False)
            final = {r.id: r.final_mode for r in run.robots}
            assert final == {"west": "STUCK", "east": "STUCK"}, (bw, be)
            cells = {r["id"]: r["cell"] for r in run.trace.steps[-1].robots}
            assert cells == {"west": [4 - bw, 3], "east": [9 + be, 3]}
            assert not has(run, "no_collision")


def test_corridor_headon_recovers_at_the_eleventh_blocked_scan() -> None:
    """WAITING from 2290 ms; blocked scans at 2380, 2520, ...; the 11th is 3780 ms."""
    run = run_of("corridor-headon")
    assert times(run, "west", "recover") == [2380 + 10 * RATE]


def test_corridor_yield_backoff_choice_decides_who_passes() -> None:
    """Patient east (3000 ms) lets west recover first; west's back-off length decides.

    Back 1 cell: west is STUCK in (4,3), in the corridor, and east, blocked for good,
    recovers after ceil(3000/140) = 22 blocked scans and is STUCK too. Back 4 cells:
    west returns to its start pocket (2,4), off the lane, and is STUCK there (no
    detour); east follows it out and reaches (2,2): one passes, one is STUCK.
    """
    it = interpreter("small-corridor-yield")
    short = it.run(PickByLabel({("Controller_west", "recover"): 0}), stop_at_violation=False)
    assert {r.id: r.final_mode for r in short.robots} == {"west": "STUCK", "east": "STUCK"}
    assert state(short.trace.steps[-1], "west")["cell"] == [4, 3]
    (t_east,) = times(short, "east", "recover")
    assert state(step_at(short, t_east), "east")["waits"] == math.ceil(3000 / RATE) == 22

    long = it.run(PickByLabel({("Controller_west", "recover"): 1}), stop_at_violation=False)
    final = {r.id: (r.final_mode, r.arrival_ms) for r in long.robots}
    assert final["west"] == ("STUCK", None)
    assert final["east"][0] == "DONE"
    last = long.trace.steps[-1]
    assert state(last, "west")["cell"] == [2, 4] and state(last, "east")["cell"] == [2, 2]
    assert len(times(long, "west", "back-step")) == 4
    assert times(long, "east", "recover") == []
    assert not has(long, "no_collision")
    # east's last two moves: W into (2,3), then a 90 deg turn and N into (2,2)
    (t_done,) = times(long, "east", "decide-done")
    assert t_done == final["east"][1]
    assert times(long, "east", "arrive")[-1] == t_done
    assert times(long, "east", "turned")[-1] == t_done - EDGE


# -- 2. merge into one cell: a collision between events ---------------------------------
def test_merge_collision_time_is_exact_and_between_events() -> None:
    """east (2,3)->E and north (3,2)->N both enter (3,3) from t = 0 (no turn, 510 ms).

    Neither is in the other's lane (one cell aside: 0.255 m > 0.22 m). The centres are
    sqrt(2)*(1 - t/510) cells apart; below 0.2 m once 1 - t/510 < 0.2/(0.255 sqrt 2),
    i.e. t > 510 - 200*sqrt(2) = 227.157 ms. Events: scans at 0 and 140, the next one
    would be the half-way switch at 255 ms.
    """
    sc = scenario("small-merge")
    assert not in_lane((1, -1), 0, sc) and not in_lane((-1, 1), 2, sc)
    run = run_of("small-merge")
    v = violation(run, "no_collision")
    expected = 510 - 200 * math.sqrt(2)
    assert v.exact_time_ms == pytest.approx(expected, abs=1e-3)
    assert v.time_ms == 227
    assert v.kind.startswith("crossing/merge")
    assert set(v.robots) == {"east", "north"}
    assert v.cells == ((2, 3), (3, 2))
    assert v.distance_m < 0.2
    instants = [st.time for st in run.trace.steps]
    assert instants == [0, 140]
    assert 140 < v.exact_time_ms < 255  # strictly between two events
    # the hand formula gives exactly the collision distance at that instant
    s = v.exact_time_ms / EDGE
    assert math.sqrt(2) * (1 - s) * RES == pytest.approx(0.2, abs=1e-6)


# -- 3. following at one cell --------------------------------------------------------
def test_follow_keeps_one_cell_and_never_collides() -> None:
    """follower one cell behind leader on y = 3, both E at 0.5 m/s, stop_zone 0.

    The lane is just the next cell (0.255 + 0.1 + 0 + 0.1 = 0.455 m < 2 cells), so the
    follower moves at the first scan that shows the leader 2 cells ahead. By hand
    (leader: moves 0, 510, ..., half-way switches at 255, 765, 1275, 1785, 2295, 2805):
    follower moves at 280 (first scan after 255), arrives (3,3) 790 on a 700 scan
    showing (4,3): waits, moves at the 840 scan; arrives (4,3) 1350 (1260 scan: (5,3)),
    moves at 1400; arrives (5,3) 1910, 1820 scan shows (7,3): moves at once; (6,3) 2420
    likewise; (7,3) 2930 on the 2800 scan (8,3): waits, moves at 2940; DONE at 3450.
    Leader: 6 cells, DONE at 3060. The closest approach is the start and the end,
    exactly one cell (0.255 m); never below the 0.2 m collision distance.
    """
    run = run_of("follow-2")
    assert times(run, "follower", "decide-move") == [280, 840, 1400, 1910, 2420, 2940]
    assert {r.id: r.arrival_ms for r in run.robots} == {"leader": 3060, "follower": 3450}
    for st in run.trace.steps:
        for e in st.events:
            if e.robot == "follower" and e.label in ("decide-move", "decide-wait", "wait"):
                gap = record(st, "follower", 0)[0] - state(st, "follower")["cell"][0]
                assert gap >= 2 if e.label == "decide-move" else gap == 1, (st.time, e.label)
    dist, when = min_distance(run, "leader", "follower")
    assert dist == pytest.approx(0.255, abs=1e-3) and when == 0
    last = run.trace.steps[-1]
    assert state(last, "leader")["pos"][0] - state(last, "follower")["pos"][0] == 1.0
    assert not run.violations


# -- 4. a stale scan --------------------------------------------------------------------
def test_stale_scan_lets_runner_drive_into_cutter() -> None:
    """runner (2,3)->E; cutter (4,2) facing E turns N (250 ms) and enters (4,3), its goal.

    Cutter crosses 250..760 ms, perceived in (4,3) from 250 + 255 = 505 ms. The runner
    arrives in (3,3) at 510 and decides on its 420 ms scan: cutter in (4,2), offset
    (1,-1), outside the lane; a scan at 510 would have shown (4,3), offset (1,0), in
    the lane. Collision: with tau = t - 510, (510 - tau)^2 + (250 - tau)^2 < 400^2
    gives tau = (760 - sqrt(252400))/2, t = 638.803 ms.
    """
    sc = scenario("small-stale")
    run = run_of("small-stale")
    assert times(run, "cutter", "turned") == [250] and times(run, "cutter", "half") == [505]
    assert times(run, "runner", "decide-move") == [0, 510]
    at = step_at(run, 510)
    assert not scanned(at, "runner")
    assert [st.time for st in run.trace.steps if scanned(st, "runner") and st.time < 510][-1] == 420
    assert record(at, "runner", 1) == [4, 2]
    assert state(at, "cutter")["perceived"] == [4, 3]
    assert not in_lane((1, -1), 0, sc) and in_lane((1, 0), 0, sc)
    v = violation(run, "no_collision")
    assert v.exact_time_ms == pytest.approx(510 + (760 - math.sqrt(252400)) / 2, abs=1e-3)
    assert v.time_ms == 638
    assert v.kind == "crossing/merge (same target cell)"


def test_fresh_scan_stops_the_runner() -> None:
    """The same scenario with scan_first: the runner waits for the 560 ms scan, sees
    the cutter in (4,3) and waits instead of driving: no collision."""
    sc = scenario("small-stale")
    fresh = dataclasses.replace(
        sc, robots=tuple(dataclasses.replace(r, scan_first=True) for r in sc.robots))
    run = interpreter_for(fresh).run(RandomChooser(0), stop_at_violation=False)
    assert times(run, "runner", "decide-move") == [0]
    assert times(run, "runner", "decide-wait") == [560]
    assert record(step_at(run, 560), "runner", 1) == [4, 3]
    assert not has(run, "no_collision")
    assert {r.id: r.final_mode for r in run.robots}["cutter"] == "DONE"


# -- 5. perception switches at half the crossing -----------------------------------------
@pytest.mark.parametrize(("phase", "cell"), [(80, [2, 2]), (81, [3, 3])])
def test_perceived_cell_switches_at_half_crossing(phase: int, cell: list[int]) -> None:
    """mover crosses NE (2,2)->(3,3) from 0 ms in 721 ms: perceived (2,2) while
    elapsed*2 < 721 (up to 360 ms), (3,3) from 361 ms on. The watcher's scans fall at
    phase + 140k: 360 ms (phase 80) or 361 ms (phase 81, same instant as the switch,
    which fires first: arrival/motion events before scans)."""
    choices = [Choice(0, "Scanner_mover", "phase", {"ph": 0}),
               Choice(0, "Scanner_watcher", "phase", {"ph": phase})]
    run = interpreter("small-perceive").run(ListChooser(choices), horizon=1000)
    assert run.trace.choices == choices
    assert times(run, "mover", "half") == [(DIAG + 1) // 2] == [361]
    t = 280 + phase  # the watcher's third scan
    at = step_at(run, t)
    assert scanned(at, "watcher")
    assert record(at, "watcher", 0) == cell
    assert state(at, "mover")["perceived"] == cell
    assert state(at, "mover")["cell"] == [2, 2] and state(at, "mover")["to"] == [3, 3]
    if phase == 81:
        labels = [(e.robot, e.label) for e in at.events]
        assert labels.index(("mover", "half")) < labels.index(("watcher", "scan"))
    assert check_perception(run, scenario("small-perceive"))[1] >= 5


@pytest.mark.parametrize("name", ["follow-2", "wait-pass", "cross-3", "merge-2"])
def test_every_record_is_the_perceived_cell(name: str) -> None:
    """On whole runs: records equal perceived cells, and the half-way rule holds."""
    run = run_of(name, stop_at_violation=False)
    seen, crossing = check_perception(run, scenario(name))
    assert seen > 10 and crossing > 5


# -- 6. waiting for a robot to pass ------------------------------------------------------
def test_waiter_waits_for_passer_then_both_done() -> None:
    """passer (2,4)->(9,4) E; waiter (3,2)->(3,9) N; both start at 0, no turns.

    At 510 the waiter is in (3,3) and the passer in (3,4) (perceived there since 255,
    recorded by the 420 scan): offset (0,1), in the N lane: WAITING. The passer's next
    move (510..1020) switches to (4,4) at 765; offset (1,1) is outside the lane, so the
    first scan after that, 840 ms, lets the waiter go: 6 more cells, DONE at
    840 + 6*510 = 3900. The passer never stops: 7 cells, DONE at 3570. No recovery.
    """
    sc = scenario("wait-pass")
    run = run_of("wait-pass")
    assert times(run, "waiter", "decide-wait") == [510]
    assert record(step_at(run, 510), "waiter", 0) == [3, 4]
    assert in_lane((0, 1), 2, sc, 1) and not in_lane((1, 1), 2, sc, 1)
    assert times(run, "waiter", "decide-move") == [0, 840] + [840 + EDGE * n for n in range(1, 6)]
    assert record(step_at(run, 840), "waiter", 0) == [4, 4]
    blocked_scans = [st.time for st in run.trace.steps
                     if 510 < st.time < 840 and scanned(st, "waiter")]
    assert blocked_scans == [560, 700]
    assert all(state(step_at(run, t), "waiter")["mode"] == "WAITING" for t in blocked_scans)
    assert {r.id: (r.final_mode, r.arrival_ms) for r in run.robots} == {
        "passer": ("DONE", 7 * EDGE), "waiter": ("DONE", 840 + 6 * EDGE)}
    assert times(run, "waiter", "recover") == []
    assert not run.violations


def test_waits_are_counted_only_at_scans() -> None:
    """WAITING re-decides at each scan (DESIGN §5): 'wait' events only at scans, and
    the waiter blocked at the 560 and 700 scans has waits == 2."""
    run = run_of("wait-pass")
    for st in run.trace.steps:
        if any(e.robot == "waiter" and e.label == "wait" for e in st.events):
            assert scanned(st, "waiter"), st.time
    assert state(step_at(run, 700), "waiter")["waits"] == 2


# -- 7. field of view while turning ------------------------------------------------------
def test_robot_behind_is_unseen_until_the_turn_ends() -> None:
    """turner (6,3) faces E, must go W; parked (4,3) is 2 cells behind it (180 deg).

    fov 180: offset (-2,0) is outside +-90 deg of E, inside of W. At 0 the turner sees
    nothing, its lane looks free: it turns 180 deg (4 x 45 deg at 360 deg/s = 500 ms).
    Scans at 140, 280, 420 still face E (heading changes when the turn ends): no
    record. The 560 scan faces W: parked recorded in (4,3). It arrives in (5,3) at
    500 + 510 = 1010 and waits (parked is in its lane).
    """
    assert not disc.visible(-2, 0, 0, RES, 180, 10.0) and disc.visible(-2, 0, 4, RES, 180, 10.0)
    run = run_of("small-fov")
    assert times(run, "turner", "decide-move")[0] == 0
    assert times(run, "turner", "turned")[0] == disc.turn_ms(0, 4, 360) == 500
    for t in (0, 140, 280, 420):
        at = step_at(run, t)
        assert scanned(at, "turner") and state(at, "turner")["heading"] == 0
        assert record(at, "turner", 1) == [-1, -1]
    assert state(step_at(run, 500), "turner")["heading"] == 4
    assert record(step_at(run, 560), "turner", 1) == [4, 3]
    assert times(run, "turner", "decide-wait") == [1010]
    assert not has(run, "no_collision")


def test_facing_the_parked_robot_it_waits_at_once() -> None:
    """Contrast: start facing W, the first scan records parked and the turner waits."""
    sc = scenario("small-fov")
    facing = dataclasses.replace(sc, robots=(
        dataclasses.replace(sc.robots[0], start_heading=4), sc.robots[1]))
    run = interpreter_for(facing).run(RandomChooser(0), horizon=1000)
    assert record(step_at(run, 0), "turner", 1) == [4, 3]
    assert times(run, "turner", "decide-wait") == [0]
    assert times(run, "turner", "decide-move") == []


# -- 8. phases and jitter change the outcome -----------------------------------------------
def test_free_timing_turns_a_safe_merge_into_a_collision() -> None:
    """merge-2 (phase 0, no jitter): col waits at (9,4), row passes, nobody collides.
    small-merge-any is the same scenario with phase any and jitter 50; seeds 25 and 26
    (found by trying seeds 0..40; 11 of 41 collide) let col decide on a scan that still
    shows row in (6,3) and both enter (8,3); seed 1 is safe."""
    fixed, free = scenario("merge-2"), scenario("small-merge-any")
    assert free.robots == fixed.robots and free.recovery == fixed.recovery
    assert free.laser == dataclasses.replace(fixed.laser, phase=None)
    assert (fixed.timing, free.timing) == (Timing(0), Timing(50))
    safe = run_of("merge-2")
    assert not has(safe, "no_collision")
    assert times(safe, "col", "decide-wait") == [2550]  # both 5 cells in: col at (9,4)
    assert record(step_at(safe, 2550), "col", 0) == [7, 3]  # row, in col's SW lane
    assert in_lane((-2, -1), 5, fixed, 1)
    assert not has(run_of("small-merge-any", seed=1), "no_collision")
    for seed in (25, 26):
        run = run_of("small-merge-any", seed=seed)
        v = violation(run, "no_collision")
        assert v.kind == "crossing/merge (same target cell)" and v.cells == ((7, 3), (9, 4))
        (t_move,) = [st.time for st in run.trace.steps for e in st.events
                     if e.robot == "col" and e.label == "decide-move"
                     and state(st, "col")["to"] == [8, 3]]
        assert record(step_at(run, t_move), "col", 0) == [6, 3]  # a stale record of row


@pytest.mark.parametrize(("phase", "collides"), [(0, True), (84, True), (85, False)])
def test_scan_phase_decides_the_stale_scan(phase: int, collides: bool) -> None:
    """small-stale with the runner's phase free (cutter phase 0, half-way at 505 ms).

    The runner decides at its phase p, arrives in (3,3) at p + 510 and decides on its
    scan at p + 420: stale iff p + 420 < 505, i.e. p <= 84. At p = 85 the scan and
    the cutter's switch share 505 ms and the switch fires first: runner waits. For
    p = 84, tau = t - 594: (510 - tau)^2 + (166 - tau)^2 < 400^2 gives
    tau = (676 - sqrt(201664))/2, t = 707.465 ms.
    """
    sc = scenario("small-stale")
    free = dataclasses.replace(sc, laser=dataclasses.replace(sc.laser, phase=None))
    chooser = PickByLabel({("Scanner_runner", "phase"): phase})
    run = interpreter_for(free).run(chooser, stop_at_violation=False)
    assert has(run, "no_collision") is collides
    if collides:
        v = violation(run, "no_collision")
        assert v.exact_time_ms == pytest.approx(stale_collision_ms(phase + EDGE), abs=1e-3)
        if phase == 84:
            assert v.exact_time_ms == pytest.approx(594 + (676 - math.sqrt(201664)) / 2,
                                                    abs=1e-3)
    else:
        assert times(run, "runner", "decide-wait") == [phase + EDGE]


def stale_collision_ms(t0: int) -> float:
    """First contact when the runner leaves (3,3) at t0 towards (4,3) and the cutter
    crosses (4,2)->(4,3) during 250..760 ms: with tau = t - t0 and c = 760 - t0 the
    gap in ms-of-motion units is (510 - tau, c - tau); contact at |gap| = 400
    (0.2 m = 400/510 cells), the smaller root of 2 tau^2 - 2(510+c) tau
    + 510^2 + c^2 - 400^2."""
    c = 760 - t0
    b = 510 + c
    return t0 + (b - math.sqrt(b * b - 2 * (510**2 + c * c - 400**2))) / 2


# -- model bugs found elsewhere in the semantics ------------------------------------------
def test_scan_first_decides_only_at_scans() -> None:
    """scan_first: every decision of `a` is at one of its scans."""
    run = run_of("small-scanfirst")
    for st in run.trace.steps:
        if any(e.robot == "a" and e.label.startswith("decide") for e in st.events):
            assert scanned(st, "a"), st.time
    assert not run.violations


def test_scan_first_uses_the_scan_at_the_arrival_instant() -> None:
    """Arrivals at 510, 1020, 1530 fall on scans (85 ms period): decide there, DONE 1530."""
    run = run_of("small-scanfirst")
    assert times(run, "a", "decide-move") == [0, 510, 1020]
    assert {r.id: r.arrival_ms for r in run.robots}["a"] == 1530


def test_all_reach_is_not_holds_when_robots_are_stuck() -> None:
    run = run_of("corridor-headon")
    assert {r.final_mode for r in run.robots} == {"STUCK"}
    assert verdicts(run, ["all_reach"])["all_reach"]["verdict"] != "holds"
