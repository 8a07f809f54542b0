"""Pictures of real runs: the thesis working case (seed 0, every robot DONE) and the noisy
non-working case (seed 0, r1 and r3 collide at 4562.891 ms), drawn from their traces."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from PIL import Image, ImageSequence

from tamodel.errors import InputError
from tamodel.gridmap import OCCUPIED
from tamodel.motion import Motion
from tamodel.pictures import CONTACT_RGB, OCCUPIED_RGB, ROBOT_COLOURS, auto_scale, cell_centre_px
from tamodel.run_report import outcome_text
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, RandomChooser
from tamodel.system import RobotSystem, build_system
from tamodel.trace import Step, Trace, load_trace
from tamodel.trace_pictures import frame_times, run_gif, run_png
from tamodel.trace_view import TraceView, Wait

ROOT = Path(__file__).resolve().parent.parent
Case = tuple[RobotSystem, Trace]
# the module's cases are thesis-working's run and thesis-nonworking-noisy's: on the worker
# that builds thesis-working anyway (tests/conftest.py), not a second build elsewhere
pytestmark = pytest.mark.xdist_group("thesis-working")


def _case(name: str) -> Case:
    system = build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))
    return system, Interpreter(system.model).run(RandomChooser(0)).trace


@pytest.fixture(scope="module")
def working() -> Case:
    return _case("thesis-working")


@pytest.fixture(scope="module")
def colliding() -> Case:
    return _case("thesis-nonworking-noisy")


def _map_area(img: Image.Image, system: RobotSystem) -> Image.Image:
    """The map part of a picture: the bottom map-height rows (the caption strip is on top)."""
    m = system.scenario.map
    s = auto_scale(m)
    assert img.width == m.width * s
    return img.crop((0, img.height - m.height * s, img.width, img.height))


def _frame_count(anim: Image.Image) -> int:
    return sum(1 for _ in ImageSequence.Iterator(anim))


def _an_obstacle_cell(system: RobotSystem) -> tuple[int, int]:
    # the top row of the tallest block, where no route, label or callout is drawn
    ys, xs = np.nonzero(system.scenario.map.data == OCCUPIED)
    return int(xs[-1]), int(ys[-1])


def _view(case: Case) -> TraceView:
    return TraceView.of(case[1], case[0].scenario.robots)


def _pixels_of(img: Image.Image, colour: tuple[int, int, int]) -> npt.NDArray[np.bool_]:
    hits: npt.NDArray[np.bool_] = np.all(np.asarray(img.convert("RGB")) == colour, axis=2)
    return hits


def test_cases_are_the_documented_runs(working: Case, colliding: Case) -> None:
    assert working[1].end == "finished" and working[1].violations == []
    v = colliding[1].violations[0]
    assert (v["property"], v["robots"], v["time_ms"]) == ("no_collision", ["r1", "r3"], 4562)
    assert _view(working).end_ms == 19945 and _view(colliding).end_ms == 4562.891


def test_positions_interpolate_and_extrapolate_exactly(colliding: Case) -> None:
    system, trace = colliding
    motion = Motion(_view(colliding))
    # r3 at 4544 ms is at (25, 15.0151) and at 4546 ms at (25, 15.005) (as recorded, to
    # 4 decimals): halfway at 4545, on the line between, within the records' rounding
    assert [s.time for s in trace.steps[-4:-2]] == [4544, 4546]
    x, y = motion.position(2, 4545)
    assert (x, y) == pytest.approx((25.0, 15.01005), abs=1e-4)
    # the run stops at the contact, after its last step: carried on at the crossing's
    # own rate the pair is exactly the collision distance (0.2 m) apart
    v = trace.violations[0]
    p = motion.positions(v["exact_time_ms"])
    gap = math.dist(p[0], p[2]) * system.scenario.map.resolution
    assert gap == pytest.approx(0.2, abs=1e-5)
    assert v["distance_m"] < gap  # the closest approach lies later, inside the same delay


def test_frame_times() -> None:
    assert frame_times(1000, fps=10, speedup=4) == [0, 400, 800, 1000]
    assert frame_times(1000, fps=10, speedup=4, max_frames=3) == [0, 500, 1000]
    assert frame_times(800, fps=10, speedup=4) == [0, 400, 800]
    assert frame_times(0) == [0]
    for limit in (2, 10, 42, 43, 600):
        times = frame_times(16667, max_frames=limit)
        assert len(times) == min(limit, 43) and times[-1] == 16667
        assert all(a < b for a, b in zip(times, times[1:], strict=False))
    with pytest.raises(ValueError):
        frame_times(1000, fps=0)


def test_outcome_text(working: Case, colliding: Case) -> None:
    assert outcome_text(_view(working)) == "no violation"
    assert outcome_text(_view(colliding)) == (
        "no_collision violated at 4562.9 ms: r1 & r3 crossing/merge (same target cell) "
        "(0.193 m apart)")


def test_png_of_the_working_run(working: Case, tmp_path: Path) -> None:
    system, trace = working
    out = tmp_path / "run.png"
    run_png(system, trace, out)
    img = Image.open(out).convert("RGB")
    area = _map_area(img, system)
    assert area.size == (800, 800)
    cx, cy = cell_centre_px(system.scenario.map, _an_obstacle_cell(system), 16)
    assert area.getpixel((round(cx), round(cy))) == OCCUPIED_RGB  # the map lines up
    for k in range(system.n):
        assert _pixels_of(area, ROBOT_COLOURS[k]).sum() > 200, f"robot {k} not drawn"
    assert not _pixels_of(img, CONTACT_RGB).any()  # no collision, no contact ring
    assert list(tmp_path.iterdir()) == [out]


def test_png_marks_the_contact(colliding: Case, tmp_path: Path) -> None:
    system, trace = colliding
    out = tmp_path / "run.png"
    run_png(system, trace, out)
    img = Image.open(out).convert("RGB")
    area = _map_area(img, system)
    cells = trace.violations[0]["cells"]  # [[24, 15], [25, 15]]: the two robots' cells
    centres = [cell_centre_px(system.scenario.map, (c[0], c[1]), 16) for c in cells]
    px, py = np.mean(centres, axis=0)
    red = _pixels_of(area, CONTACT_RGB)
    ys, xs = np.nonzero(red)
    near = np.hypot(xs - px, ys - py) < 2 * 16
    assert near.sum() > 30  # the ring, within two cells of the contact
    assert (~near).sum() > 30  # and again, magnified, in the inset


def test_gif_of_the_working_run(working: Case, tmp_path: Path) -> None:
    system, trace = working
    png, gif = tmp_path / "run.png", tmp_path / "run.gif"
    run_png(system, trace, png)
    run_gif(system, trace, gif)
    assert gif.stat().st_size < 5_000_000
    anim = Image.open(gif)
    assert anim.format == "GIF" and _frame_count(anim) == len(frame_times(19945)) == 51
    assert anim.info["loop"] == 0
    durations = [frame.info["duration"] for frame in ImageSequence.Iterator(anim)]
    assert durations[0] == 100 and durations[-1] == 2000
    first = Image.open(gif).convert("RGB")
    area = _map_area(first, system)
    assert area.size == _map_area(Image.open(png), system).size == (800, 800)
    cx, cy = cell_centre_px(system.scenario.map, _an_obstacle_cell(system), 16)
    assert area.getpixel((round(cx), round(cy))) == OCCUPIED_RGB
    ys, xs = np.mgrid[0:800, 0:800]
    for k in range(system.n):  # at t = 0 each robot stands on its start, a disc in its colour
        sx, sy = cell_centre_px(system.scenario.map, system.scenario.robots[k].start, 16)
        disc = np.hypot(xs - sx, ys - sy) <= 6
        # > 10, not more: at t = 0 the other robots' scan records of a robot are drawn
        # as squares over its start (on the study's routes 19 of r4's pixels stay visible;
        # the start mark, 7 px from the centre, lies outside the disc)
        assert (_pixels_of(area, ROBOT_COLOURS[k]) & disc).sum() > 10
    assert set(tmp_path.iterdir()) == {gif, png}


def test_gif_ends_on_the_contact(colliding: Case, tmp_path: Path) -> None:
    system, trace = colliding
    out = tmp_path / "run.gif"
    run_gif(system, trace, out, fps=10, speedup=4.0)
    anim = Image.open(out)
    assert _frame_count(anim) == len(frame_times(4562.891)) == 13
    anim.seek(_frame_count(anim) - 1)
    assert _pixels_of(_map_area(anim, system), CONTACT_RGB).sum() > 60
    anim.seek(0)  # the caption names the outcome from the start, the map shows it at the end
    assert not _pixels_of(_map_area(anim, system), CONTACT_RGB).any()


def test_pictures_from_a_trace_file(colliding: Case, tmp_path: Path) -> None:
    system, trace = colliding
    trace.write(tmp_path / "t.json")
    run_png(system, trace, tmp_path / "a.png")
    run_png(system, load_trace(tmp_path / "t.json"), tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_writes_are_atomic(working: Case, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    system, trace = working
    short = replace(trace, steps=trace.steps[:40])
    out = tmp_path / "run.gif"
    run_gif(system, short, out)
    before = out.read_bytes()

    def broken(*_: object, **__: object) -> None:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(Image.Image, "save", broken)
    with pytest.raises(RuntimeError):
        run_gif(system, short, out)
    with pytest.raises(RuntimeError):
        run_png(system, short, tmp_path / "run.png")
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == [out] and out.read_bytes() == before
    with pytest.raises(InputError):
        run_gif(system, short, tmp_path / "no-such-dir" / "run.gif")


def test_a_trace_of_other_robots_is_refused(working: Case, tmp_path: Path) -> None:
    system, trace = working
    first = trace.steps[0]
    renamed = tuple({**r, "id": "x" + str(r["id"])} for r in first.robots)
    other = replace(trace, steps=[Step(first.time, first.events, renamed), *trace.steps[1:]])
    with pytest.raises(InputError, match="robots"):
        run_png(system, other, tmp_path / "run.png")
    assert list(tmp_path.iterdir()) == []


def test_gif_lane_of_a_waiting_robot_is_the_lane_of_the_move_it_waits_for() -> None:
    from tamodel import discretization as disc

    system = build_system(load_scenario(ROOT / "scenarios" / "wait-pass.yaml"))
    run = Interpreter(system.model).run(RandomChooser(0))
    k = [r.id for r in system.scenario.robots].index("waiter")
    waiting = next(s.robots[k] for s in run.trace.steps if s.robots[k]["mode"] == "WAITING")
    route = system.trees["waiter"].routes[waiting["route"]].cells
    here, nxt = route[waiting["index"]], route[waiting["index"] + 1]
    wait = next(s for s in _view((system, run.trace)).tracks[k].segments if isinstance(s, Wait))
    lane = wait.lane
    assert wait.cell == here and nxt in lane and here not in lane
    assert len(lane) == len(disc.lane_offsets(
        disc.heading_of(nxt[0] - here[0], nxt[1] - here[1]), 0.255, 0.2, 0.2, 0.02,
        system.scenario.robots[k].stop_zone))
