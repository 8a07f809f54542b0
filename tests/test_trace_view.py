"""The typed per-robot trace view and the motion read from it, checked against what the run
itself recorded: every robot's position and heading at every step, the events that start
and end each crossing, the interpreter's own counts of moves and back-offs, the LANE
table of the network, and the collision the property checker found."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from tamodel import discretization as disc
from tamodel.errors import InputError
from tamodel.motion import Motion, contact
from tamodel.run_report import collision_text, outcome_text
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, RandomChooser, Run
from tamodel.system import RobotSystem, build_system
from tamodel.trace import Step, load_trace
from tamodel.trace_view import Cross, Stand, TraceView, Turn, Wait

ROOT = Path(__file__).resolve().parent.parent
# waits, backs off and ends STUCK; turns; collides; waits for a passer; backs off to let pass
NAMES = ("corridor-headon", "small-stale", "merge-2", "wait-pass", "small-corridor-yield")
Case = tuple[RobotSystem, Run, TraceView]


def _case(name: str, seed: int = 0) -> Case:
    system = build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))
    run = Interpreter(system.model).run(RandomChooser(seed))
    return system, run, TraceView.of(run.trace, system.scenario.robots)


@pytest.fixture(scope="module", params=NAMES)
def case(request: pytest.FixtureRequest) -> Case:
    return _case(request.param)


@pytest.fixture(scope="module")
def noisy() -> Case:
    return _case("thesis-nonworking-noisy")


def test_segments_tile_the_run(case: Case) -> None:
    _, _, view = case
    for track in view.tracks:
        segs = track.segments
        assert segs[0].t0 == 0 and segs[-1].t1 >= view.end_ms
        for a, b in zip(segs, segs[1:], strict=False):
            assert a.t1 == b.t0 and a.t0 < b.t0, (track.id, a, b)
        for s in segs:
            if isinstance(s, Cross):
                dx, dy = s.end[0] - s.start[0], s.end[1] - s.start[1]
                assert max(abs(dx), abs(dy)) == 1 and s.t1 > s.t0
                if not s.backing:
                    assert disc.heading_of(dx, dy) == s.heading and s.lane
            if isinstance(s, Turn):
                assert s.heading_from != s.heading_to and s.t1 > s.t0


def test_motion_is_exact_at_every_recorded_step(case: Case) -> None:
    _, run, view = case
    motion = Motion(view)
    for step in run.trace.steps:
        for k, r in enumerate(step.robots):
            x, y = motion.position(k, step.time)
            # the trace rounds positions to 4 decimals; motion is exact
            assert (x, y) == pytest.approx(tuple(r["pos"]), abs=5e-5 + 1e-9), (step.time, r["id"])
            if not isinstance(view.tracks[k].segment_at(step.time), Turn):
                # in a turn the model switches `head` at its end; motion rotates through it
                assert motion.heading(k, step.time) == 45.0 * r["heading"]


def test_crossings_start_and_end_at_their_events(case: Case) -> None:
    _, run, view = case
    for k, track in enumerate(view.tracks):
        starts = [s.time for s in run.trace.steps
                  for e in s.events if e.robot == track.id and e.label == "turned"]
        ends = [s.time for s in run.trace.steps
                for e in s.events if e.robot == track.id and e.label == "arrive"]
        crossings = [s for s in track.segments if isinstance(s, Cross)]
        assert [c.t0 for c in crossings] == starts
        assert [c.t1 for c in crossings if c.t1 <= view.end_ms] == ends
        summary = run.robots[k]
        assert sum(not c.backing for c in crossings) == summary.moves  # decide-move count
        spells = [s for a, s in zip(track.segments, track.segments[1:], strict=False)
                  if s.mode == "BACKING" and a.mode != "BACKING"]
        assert len(spells) == summary.backoffs  # each `recover` starts one back-off
        assert track.final_mode == summary.final_mode
        done = [s.t0 for s in track.segments if s.mode == "DONE"]
        assert done[:1] == ([] if summary.arrival_ms is None else [summary.arrival_ms])


def test_half_crossing_and_the_perception_switch(case: Case) -> None:
    _, run, view = case
    motion = Motion(view)
    for k, track in enumerate(view.tracks):
        for c in (s for s in track.segments if isinstance(s, Cross)):
            mid = motion.position(k, (c.t0 + c.t1) / 2)
            assert mid == pytest.approx(((c.start[0] + c.end[0]) / 2,
                                         (c.start[1] + c.end[1]) / 2), abs=1e-12)
            # the perceived cell switches at ceil(C/2) ms into the crossing (DESIGN §6)
            half = c.t0 + (c.t1 - c.t0 + 1) // 2
            step = next((s for s in run.trace.steps if s.time == half), None)
            if half < view.end_ms:
                assert step is not None and step.robots[k]["perceived"] == list(c.end)


def test_a_turn_rotates_in_place_at_constant_rate() -> None:
    _, _, view = _case("corridor-headon")
    motion = Motion(view)
    k, turn = next((k, s) for k, t in enumerate(view.tracks) for s in t.segments
                   if isinstance(s, Turn))
    for f in (0.0, 0.25, 0.5, 1.0):
        t = turn.t0 + f * (turn.t1 - turn.t0)
        assert motion.position(k, t) == (float(turn.cell[0]), float(turn.cell[1]))
        expected = (45.0 * turn.heading_from + f * 45.0 * turn.steps) % 360.0
        assert motion.heading(k, t) == pytest.approx(expected)
    after = view.tracks[k].segment_at(turn.t1)
    assert isinstance(after, Cross) and after.heading == turn.heading_to
    assert after.start == turn.cell and after.lane == turn.lane


def test_lanes_are_the_network_lane_table() -> None:
    """An independent decoder: every waiting robot's lane is exactly the offsets the LANE
    table marks for the heading of the move it waits for (in merge-2, `col` waits facing
    south for a south-west move: the lane is the move's, not the heading's)."""
    system, run, view = _case("merge-2")
    lane = system.network.table("LANE").values
    n = system.n
    size = math.isqrt(len(lane) // (n * 8))
    reach = size // 2
    waits = [(k, s) for k, t in enumerate(view.tracks) for s in t.segments if isinstance(s, Wait)]
    turning = 0
    for k, w in waits:
        r = next(s.robots[k] for s in run.trace.steps if s.time == w.t0)
        route = system.trees[view.ids[k]].routes[r["route"]].cells
        nxt = route[r["index"] + 1]
        d = disc.heading_of(nxt[0] - w.cell[0], nxt[1] - w.cell[1])
        turning += d != w.heading
        marked = {(dx, dy) for dx in range(-reach, reach + 1) for dy in range(-reach, reach + 1)
                  if lane[((k * 8 + d) * size + dx + reach) * size + dy + reach]}
        assert {(x - w.cell[0], y - w.cell[1]) for x, y in w.lane} == marked
    assert turning


def test_the_contact_is_the_recorded_collision(noisy: Case) -> None:
    system, run, view = noisy
    motion = Motion(view)
    v = view.collision
    assert v is not None and view.collision_pair == (0, 2)
    hit = contact(motion, [r.width for r in system.scenario.robots])
    assert hit is not None and hit.time == v.time_ms == 4562.891
    a, b = hit.pair
    # the cells the checker names are those the pair are leaving at the contact
    moving = [view.tracks[k].segment_at(hit.time) for k in hit.pair]
    assert all(isinstance(s, Cross) for s in moving)
    assert [s.start for s in moving if isinstance(s, Cross)] == list(v.cells)
    # exactly the collision distance apart (0.2 m) at the contact, the touch point between
    res = system.scenario.map.resolution
    gap = math.dist(hit.positions[a], hit.positions[b]) * res
    assert gap == pytest.approx(0.2, abs=1e-5)
    assert math.dist(hit.point, hit.positions[a]) == pytest.approx(
        math.dist(hit.point, hit.positions[b]), abs=1e-12)  # equal widths: the midpoint
    # and the run's end, after the last step, is carried on by the crossings' own times
    assert view.end_ms > view.times[-1]
    assert outcome_text(view).startswith("no_collision violated at 4562.9 ms: r1 & r3")
    assert collision_text(v) == ("collision (crossing/merge (same target cell)): r1 & r3 moving "
                                 "from (24,15) and (25,15), contact at 4562.891 ms")


def test_records_and_modes_at_any_instant(noisy: Case) -> None:
    _, run, view = noisy
    for step in run.trace.steps[::7]:
        for k, r in enumerate(step.robots):
            track = view.tracks[k]
            assert track.segment_at(step.time).mode == r["mode"]
            seen = [None if c[0] < 0 else (c[0], c[1]) for c in r["record"]]
            assert list(track.record_at(step.time)) == seen
            assert list(track.record_at(step.time + 0.5)) == seen or step is run.trace.steps[-1]


def test_a_trace_that_contradicts_itself_is_refused(noisy: Case) -> None:
    system, run, _ = noisy
    trace = run.trace
    k, n = next((k, n) for n, s in enumerate(trace.steps) for k, r in enumerate(s.robots)
                if r["mover"] == "Crossing")
    changed = [dict(r) for r in trace.steps[n].robots]
    changed[k]["cross_ms"] += 1  # the crossing would end 1 ms after the trace's arrival
    steps = [*trace.steps[:n], Step(trace.steps[n].time, trace.steps[n].events, tuple(changed)),
             *trace.steps[n + 1:]]
    with pytest.raises(InputError, match="crossing from .* ends at .* but the trace ends it"):
        TraceView.of(replace(trace, steps=steps), system.scenario.robots)


def test_older_or_incomplete_trace_files_are_refused(noisy: Case, tmp_path: Path) -> None:
    _, run, _ = noisy
    path = tmp_path / "t.json"
    run.trace.write(path)
    raw = json.loads(path.read_text())
    del raw["steps"][3]["robots"][1]["lane"]
    path.write_text(json.dumps(raw))
    with pytest.raises(InputError, match=r"steps\[3\]\.robots\[1\]: robot record incomplete"):
        load_trace(path)
    raw["version"] = 1
    path.write_text(json.dumps(raw))
    with pytest.raises(InputError, match="unsupported trace version"):
        load_trace(path)


def test_a_trace_without_steps_stands_everyone_at_the_start() -> None:
    system, run, _ = _case("wait-pass")
    view = TraceView.of(replace(run.trace, steps=[]), system.scenario.robots)
    motion = Motion(view)
    for k, r in enumerate(system.scenario.robots):
        assert isinstance(view.tracks[k].segments[0], Stand)
        assert motion.position(k, 123.0) == (float(r.start[0]), float(r.start[1]))
