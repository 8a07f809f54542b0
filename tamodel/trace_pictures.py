"""Pictures of one run, drawn from its trace: a PNG of the whole run and a GIF of its course.

A trace holds every robot's exact position at each step, and between steps a robot
moves on a straight line at constant speed, so linear interpolation gives its true
position at any instant. A run that stops at a collision ends *between* steps (the
contact is found inside a delay), so the last leg is extrapolated at the model's own
crossing rate: the CROSS table plus the jitter the controller chose for that move.

Both pictures are the map (with the first robot's inflated planning cells in light
red, as `pictures.map_image` draws them) under a caption strip, so the map area is
exactly `pictures.auto_scale` pixels per cell and lines up with every other picture
of the same map. Robots are discs of their real width, the quantity the collision
check compares.
"""

from __future__ import annotations

import bisect
import contextlib
import math
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from tamodel import discretization as disc
from tamodel.errors import InputError
from tamodel.gridmap import planning_blocked
from tamodel.pictures import (
    INFLATED_RGB,
    RGB,
    ROBOT_COLOURS,
    auto_scale,
    cell_centre_px,
    map_image,
    save_png,
)
from tamodel.system import CONTROLLER, RobotSystem
from tamodel.trace import Trace

Point = tuple[float, float]

CONTACT_RGB: RGB = (255, 0, 0)  # the ring around a collision's contact point
TEXT_RGB: RGB = (20, 20, 20)
CAPTION_BG_RGB: RGB = (236, 236, 236)
OUTLINE_RGB: RGB = (0, 0, 0)
WHITE: RGB = (255, 255, 255)
FONT_PX = 14
LINE_PX = 18
PAD_PX = 4
HOLD_MS = 2000  # how long the GIF shows its last frame
CROSSING = ("Crossing", "Crossing2")  # mover locations in which a robot moves


# -- where every robot is, at any instant ---------------------------------------------
@dataclass(frozen=True)
class _Motion:
    """Sampled positions [step, robot, xy] plus the rate at which the last leg continues."""

    times: npt.NDArray[np.float64]
    pos: npt.NDArray[np.float64]
    rate: npt.NDArray[np.float64]  # cells per ms after the last step, [robot, xy]
    leg_end: npt.NDArray[np.float64]  # ms after the last step at which that leg arrives

    def at(self, t: float) -> npt.NDArray[np.float64]:
        """Positions of all robots at model time t (ms), [robot, xy] in cells."""
        i = bisect.bisect_right(self.times.tolist(), t) - 1
        if i < 0:
            return self.pos[0].copy()
        if i + 1 < len(self.times):
            t0, t1 = self.times[i], self.times[i + 1]
            u = (t - t0) / (t1 - t0)
            return self.pos[i] + (self.pos[i + 1] - self.pos[i]) * u
        dt = np.minimum(t - self.times[-1], self.leg_end)
        return self.pos[-1] + self.rate * dt[:, None]


def _check_robots(system: RobotSystem, trace: Trace) -> list[str]:
    ids = [r.id for r in system.scenario.robots]
    for n, step in enumerate(trace.steps[:1]):
        found = [r.get("id") for r in step.robots]
        if found != ids:
            raise InputError(trace.scenario, f"steps[{n}].robots",
                             "the trace's robots are not the scenario's", expected=str(ids),
                             found=found)
    return ids


def _last_jitter(trace: Trace, process: str, before: int) -> int:
    """The jitter `j` the controller chose for its latest move at or before `before` ms."""
    for c in reversed(trace.choices):
        if c.process == process and c.time <= before and "j" in c.values:
            return c.values["j"]
    return 0


def _last_leg(system: RobotSystem, trace: Trace, k: int) -> tuple[Point, float]:
    """Rate (cells/ms) and remaining time of robot k's crossing in progress at the last step."""
    step = trace.steps[-1]
    r = step.robots[k]
    if r.get("mover") not in CROSSING:
        return (0.0, 0.0), 0.0
    (fx, fy), (tx, ty) = r["cell"], r["to"]
    dx, dy = tx - fx, ty - fy
    if (dx, dy) == (0, 0):
        return (0.0, 0.0), 0.0
    diagonal = int(disc.is_diagonal(disc.heading_of(dx, dy)))
    cross = system.network.table("CROSS").values[k * 2 + diagonal]
    tcross = cross + _last_jitter(trace, system.process_name(CONTROLLER, k), step.time)
    x, y = r["pos"]
    done = math.hypot(x - fx, y - fy) / math.hypot(dx, dy)
    return (dx / tcross, dy / tcross), max(0.0, (1.0 - done) * tcross)


def _motion(system: RobotSystem, trace: Trace) -> _Motion:
    _check_robots(system, trace)
    robots = system.scenario.robots
    if not trace.steps:
        starts = np.array([[list(map(float, r.start)) for r in robots]])
        zeros = np.zeros((len(robots), 2))
        return _Motion(np.zeros(1), starts, zeros, np.zeros(len(robots)))
    times = np.array([float(s.time) for s in trace.steps])
    pos = np.array([[r["pos"] for r in s.robots] for s in trace.steps], dtype=np.float64)
    legs = [_last_leg(system, trace, k) for k in range(len(robots))]
    rate = np.array([leg[0] for leg in legs], dtype=np.float64)
    leg_end = np.array([leg[1] for leg in legs], dtype=np.float64)
    return _Motion(times, pos, rate, leg_end)


def positions_at(system: RobotSystem, trace: Trace, t_ms: float) -> list[Point]:
    """Every robot's exact position (cells, cell centre = integers) at model time t_ms."""
    return [(float(x), float(y)) for x, y in _motion(system, trace).at(t_ms)]


def _state_index(trace: Trace, t: float) -> int:
    """The step whose state holds at time t (the last one at or before t), 0 before the first."""
    return max(0, bisect.bisect_right([s.time for s in trace.steps], t) - 1)


# -- what the run came to ---------------------------------------------------------------
def collision(trace: Trace) -> dict[str, Any] | None:
    """The first no_collision violation, or None."""
    for v in trace.violations:
        if v.get("property") == "no_collision":
            return v
    return None


def end_time_ms(trace: Trace) -> float:
    """When the run ends: its last step, a later violation (exact contact time), or the horizon."""
    times = [float(trace.steps[-1].time)] if trace.steps else [0.0]
    times += [float(v.get("exact_time_ms", v.get("time_ms", 0))) for v in trace.violations]
    if trace.end == "horizon":
        times.append(float(trace.horizon))
    return max(times)


def outcome_text(trace: Trace) -> str:
    """"no violation", or each violation as "no_collision violated at 3175 ms: r3 & r4 head-on"."""
    if not trace.violations:
        return "no violation"
    parts = []
    for v in trace.violations:
        text = f"{v.get('property', '?')} violated at {v.get('time_ms', '?')} ms"
        robots = v.get("robots") or []
        if robots:
            text += ": " + " & ".join(str(r) for r in robots)
        if v.get("kind"):
            text += f" {v['kind']}"
        if v.get("distance_m") is not None:
            text += f" ({float(v['distance_m']):.3f} m apart)"
        parts.append(text)
    return "; ".join(parts)


# -- drawing ----------------------------------------------------------------------------
def _colour(k: int) -> RGB:
    return ROBOT_COLOURS[k % len(ROBOT_COLOURS)]


def _font(size: int = FONT_PX) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


@dataclass(frozen=True)
class _Pen:
    """Cell coordinates (floats, y up) to canvas pixels, the map drawn below a caption of `top` px."""

    draw: ImageDraw.ImageDraw
    scale: int
    top: int
    origin: Point  # pixel centre of cell (0, 0) on the map image

    def px(self, p: Sequence[float]) -> Point:
        return (self.origin[0] + p[0] * self.scale, self.origin[1] - p[1] * self.scale + self.top)

    def disc(self, p: Sequence[float], radius: float, fill: RGB | None, outline: RGB | None,
             width: int = 1) -> None:
        x, y = self.px(p)
        self.draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=fill,
                          outline=outline, width=width)

    def square(self, cell: Sequence[float], half: float, colour: RGB, width: int = 1) -> None:
        x, y = self.px(cell)
        self.draw.rectangle((x - half, y - half, x + half, y + half), outline=colour, width=width)

    def cross(self, cell: Sequence[float], half: float, colour: RGB, width: int) -> None:
        x, y = self.px(cell)
        self.draw.line((x - half, y - half, x + half, y + half), fill=colour, width=width)
        self.draw.line((x - half, y + half, x + half, y - half), fill=colour, width=width)

    def label(self, p: Sequence[float], text: str, colour: RGB, radius: float) -> None:
        x, y = self.px(p)
        self.draw.text((x + radius + 1, y - radius - FONT_PX + 2), text, fill=colour,
                       font=_font(), stroke_width=2, stroke_fill=WHITE)


@dataclass(frozen=True)
class _Canvas:
    """Everything both pictures share: map, scale, radii and the background with the caption."""

    system: RobotSystem
    scale: int
    top: int
    background: Image.Image  # caption strip (empty) above the map

    @property
    def radii(self) -> list[float]:
        res = self.system.scenario.map.resolution
        return [max(2.0, r.width / res * self.scale / 2) for r in self.system.scenario.robots]

    def pen(self, img: Image.Image) -> _Pen:
        m = self.system.scenario.map
        return _Pen(ImageDraw.Draw(img), self.scale, self.top,
                    cell_centre_px(m, (0, 0), self.scale))


class Segment(NamedTuple):
    """One piece of a caption: an optional symbol, its text, a colour, a minimum width (px).

    A symbol segment draws the symbol in `colour` and its text in the text colour; a plain
    segment draws its text in `colour`. The text "\\n" without a symbol starts a new line.
    """

    symbol: str
    text: str
    colour: RGB
    min_width: int = 0


NEWLINE = Segment("", "\n", TEXT_RGB)
SYMBOL_PX = 14


def _layout(segments: Sequence[Segment], width: int) -> list[tuple[int, int, Segment]]:
    """Place segments left to right, wrapping at `width`."""
    font = _font()
    out: list[tuple[int, int, Segment]] = []
    x, line = PAD_PX, 0
    for seg in segments:
        if seg == NEWLINE:
            x, line = PAD_PX, line + 1
            continue
        w = (SYMBOL_PX + 3 if seg.symbol else 0) + int(font.getlength(seg.text)) + 12
        w = max(w, seg.min_width)
        if x > PAD_PX and x + w > width - PAD_PX:
            x, line = PAD_PX, line + 1
        out.append((x, line, seg))
        x += w
    return out


def _caption_height(segments: Sequence[Segment], width: int) -> int:
    placed = _layout(segments, width)
    lines = 1 + max((line for _, line, _ in placed), default=0)
    return lines * LINE_PX + 2 * PAD_PX


def _draw_caption(draw: ImageDraw.ImageDraw, segments: Sequence[Segment], width: int) -> None:
    font = _font()
    for x, line, seg in _layout(segments, width):
        y = PAD_PX + line * LINE_PX
        if seg.symbol:
            _draw_symbol(draw, seg.symbol, x, y + 2, seg.colour)
            x += SYMBOL_PX + 3
        draw.text((x, y), seg.text, fill=TEXT_RGB if seg.symbol else seg.colour, font=font)


def _canvas(system: RobotSystem, caption_height: int) -> _Canvas:
    """The map with the first robot's inflated cells, below an empty caption strip."""
    sc = system.scenario
    m = sc.map
    scale = auto_scale(m)
    blocked = planning_blocked(m, sc.inflation_m(sc.robots[0])) if sc.robots else None
    plain = map_image(m, scale, blocked)
    img = Image.new("RGB", (plain.width, plain.height + caption_height), CAPTION_BG_RGB)
    img.paste(plain, (0, caption_height))
    ImageDraw.Draw(img).line((0, caption_height - 1, img.width, caption_height - 1),
                             fill=(150, 150, 150))
    return _Canvas(system, scale, caption_height, img)


def _starts_and_goals(canvas: _Canvas, pen: _Pen) -> None:
    """Start = hollow square, goal = cross with a thin circle of the goal tolerance."""
    s = canvas.scale
    for k, r in enumerate(canvas.system.scenario.robots):
        c = _colour(k)
        pen.square(r.start, 0.45 * s, c, width=max(1, s // 6))
        pen.cross(r.goal, 0.45 * s, c, width=max(1, s // 6))
        if r.tolerance > 0:
            pen.disc(r.goal, r.tolerance * s, None, c, width=1)


def _robot(pen: _Pen, p: Sequence[float], radius: float, colour: RGB, heading: int | None) -> None:
    """A disc of the robot's real width, outlined, with a tick in its heading."""
    pen.disc(p, radius, colour, OUTLINE_RGB, width=1)
    if heading is None:
        return
    hx, hy = disc.HEADINGS[heading % 8]
    norm = math.hypot(hx, hy)
    x, y = pen.px(p)
    reach = radius + max(2.0, 0.3 * pen.scale)
    pen.draw.line((x, y, x + hx / norm * reach, y - hy / norm * reach), fill=OUTLINE_RGB,
                  width=2)


def _contact(canvas: _Canvas, motion: _Motion, pen: _Pen, hit: dict[str, Any]) -> Point | None:
    """Both robots at the contact instant and a red ring around the contact point."""
    ids = [r.id for r in canvas.system.scenario.robots]
    pair = [ids.index(r) for r in hit.get("robots", []) if r in ids]
    if len(pair) != 2:
        return None
    t = float(hit.get("exact_time_ms", hit.get("time_ms", 0)))
    at = motion.at(t)
    radii = canvas.radii
    a, b = pair
    for k in pair:
        _robot(pen, at[k], radii[k], _colour(k), None)
    share = radii[a] / (radii[a] + radii[b])
    point = at[a] + (at[b] - at[a]) * share
    ring = max(radii) * 2.2
    pen.disc(point, ring + 2, None, WHITE, width=2)
    pen.disc(point, ring, None, CONTACT_RGB, width=max(2, canvas.scale // 5))
    return float(point[0]), float(point[1])


def _legend(canvas: _Canvas, extra: Sequence[Segment]) -> list[Segment]:
    ids = [("disc", r.id, _colour(k)) for k, r in enumerate(canvas.system.scenario.robots)]
    first = canvas.system.scenario.robots[0].id if canvas.system.scenario.robots else "-"
    return [*ids, *extra, ("swatch", f"inflated for {first}", INFLATED_RGB)]


# -- the PNG ----------------------------------------------------------------------------
def _png_caption(system: RobotSystem, trace: Trace, robots_legend: list[Segment]) -> list[Segment]:
    sc = system.scenario
    title = f"{sc.name}: {trace.engine} run to {end_time_ms(trace):.0f} ms ({trace.end})"
    hit = collision(trace)
    outcome = outcome_text(trace)
    return [("", title, TEXT_RGB), ("", "\n", TEXT_RGB),
            ("", outcome, CONTACT_RGB if trace.violations else (0, 110, 0)),
            ("", "\n", TEXT_RGB), *robots_legend,
            *([("ring", "contact", CONTACT_RGB)] if hit else [])]


def _png_symbols() -> list[Segment]:
    grey = (90, 90, 90)
    return [("line", "path", grey), ("square", "start", grey), ("cross", "goal (circle: tolerance)",
            grey), ("disc", "end", grey)]


def run_png(system: RobotSystem, trace: Trace, path: Path) -> None:
    """The whole run in one picture: paths, starts, goals, end positions, the contact if any."""
    motion = _motion(system, trace)
    probe = _Canvas(system, auto_scale(system.scenario.map), 0, Image.new("RGB", (1, 1)))
    caption = _png_caption(system, trace, _legend(probe, _png_symbols()))
    width = auto_scale(system.scenario.map) * system.scenario.map.width
    canvas = _canvas(system, _caption_height(caption, width))
    img = canvas.background.copy()
    pen = canvas.pen(img)
    _draw_caption(pen.draw, caption, img.width)
    _starts_and_goals(canvas, pen)
    end = end_time_ms(trace)
    final = motion.at(end)
    line = max(1, canvas.scale // 5)
    for k in range(system.n):
        points = [pen.px(p) for p in motion.pos[:, k]] + [pen.px(final[k])]
        pen.draw.line(_dedupe(points), fill=_colour(k), width=line, joint="curve")
    last = trace.steps[-1].robots if trace.steps else None
    radii = canvas.radii
    for k, r in enumerate(system.scenario.robots):
        heading = int(last[k]["heading"]) if last else None
        _robot(pen, final[k], radii[k], _colour(k), heading)
        pen.label(final[k], r.id, _colour(k), radii[k])
    hit = collision(trace)
    if hit:
        _contact(canvas, motion, pen, hit)
    save_png(img, path)


def _dedupe(points: list[Point]) -> list[Point]:
    out = points[:1]
    for p in points[1:]:
        if p != out[-1]:
            out.append(p)
    return out * 2 if len(out) == 1 else out


# -- the GIF ----------------------------------------------------------------------------
def frame_times(end_ms: float, fps: int = 10, speedup: float = 4.0,
                max_frames: int = 600) -> list[float]:
    """Model times of the frames: every 1000/fps*speedup ms, widened to fit max_frames, + end."""
    if fps <= 0 or speedup <= 0 or max_frames < 2:
        raise ValueError(f"need fps > 0, speedup > 0, max_frames >= 2; got {fps}, {speedup}, "
                         f"{max_frames}")
    step = 1000.0 / fps * speedup
    if end_ms / step + 1 > max_frames - 1:
        step = end_ms / (max_frames - 2)
    count = int(end_ms / step) if step > 0 else 0
    times = [i * step for i in range(count + 1) if i * step < end_ms]
    return times + [end_ms]


MODE_INITIALS = "R ready, M moving, W waiting, B backing off, D done, S stuck"


def _frame_caption(canvas: _Canvas, trace: Trace, t: float, i: int, last: bool) -> list[Segment]:
    robots = trace.steps[i].robots if trace.steps else None
    modes = [("disc", f"{r.id} {str(robots[k]['mode'])[:1] if robots else 'R'}", _colour(k))
             for k, r in enumerate(canvas.system.scenario.robots)]
    head = f"t = {t:7.0f} ms"
    segs: list[Segment] = [("", head, TEXT_RGB), *modes, ("", MODE_INITIALS, (90, 90, 90)),
                           ("", "\n", TEXT_RGB),
                           ("square", "scan record (where a robot last saw the others)",
                            (90, 90, 90)), ("cross", "goal", (90, 90, 90))]
    if last:
        hit = collision(trace)
        segs += [("", "\n", TEXT_RGB),
                 ("ring" if hit else "", outcome_text(trace),
                  CONTACT_RGB if trace.violations else (0, 110, 0))]
    return segs


def _draw_records(pen: _Pen, canvas: _Canvas, robots: Sequence[dict[str, Any]]) -> None:
    """Robot k's record of each other robot: a hollow square of k's colour, nested by k."""
    s = canvas.scale
    for k, r in enumerate(robots):
        half = s * (0.2 + 0.07 * (k % 5))
        for j, cell in enumerate(r.get("record", [])):
            if j != k and cell[0] >= 0 and cell[1] >= 0:
                pen.square(cell, half, _colour(k))


def _frame(canvas: _Canvas, motion: _Motion, trace: Trace, t: float, last: bool) -> Image.Image:
    img = canvas.background.copy()
    pen = canvas.pen(img)
    pen.draw.fontmode = "1"  # no anti-aliasing: the frame keeps the palette's exact colours
    i = _state_index(trace, t)
    _draw_caption(pen.draw, _frame_caption(canvas, trace, t, i, last), img.width)
    robots = trace.steps[i].robots if trace.steps else ()
    at = motion.at(t)
    for k, r in enumerate(canvas.system.scenario.robots):
        heading = int(robots[k]["heading"]) if robots else None
        _robot(pen, at[k], canvas.radii[k], _colour(k), heading)
    _draw_records(pen, canvas, robots)
    for k, r in enumerate(canvas.system.scenario.robots):
        pen.label(at[k], r.id, _colour(k), canvas.radii[k])
    hit = collision(trace) if last else None
    if hit:
        _contact(canvas, motion, pen, hit)
    return img


def _palette(background: Image.Image) -> Image.Image:
    """One fixed palette: the background's colours plus every colour the frames draw."""
    pixels = np.asarray(background).reshape(-1, 3)
    colours = [tuple(int(c) for c in row) for row in np.unique(pixels, axis=0)]
    extra = [*ROBOT_COLOURS, CONTACT_RGB, TEXT_RGB, OUTLINE_RGB, WHITE, (90, 90, 90),
             (0, 110, 0), INFLATED_RGB]
    for c in extra:
        if c not in colours:
            colours.append(c)
    flat = [v for c in colours[:256] for v in c]
    pal = Image.new("P", (1, 1))
    pal.putpalette(flat + [0] * (768 - len(flat)))
    return pal


def run_gif(system: RobotSystem, trace: Trace, path: Path, fps: int = 10, speedup: float = 4.0,
            max_frames: int = 600) -> None:
    """The run as an animation: robots, headings and scan records over time, violation last.

    One frame per 1000/fps*speedup ms of model time (wider if that exceeds max_frames),
    shown 1000/fps ms each; the last frame, at the end of the run, is held 2 s.
    """
    motion = _motion(system, trace)
    times = frame_times(end_time_ms(trace), fps, speedup, max_frames)
    width = auto_scale(system.scenario.map) * system.scenario.map.width
    probe = _Canvas(system, auto_scale(system.scenario.map), 0, Image.new("RGB", (1, 1)))
    last_caption = _frame_caption(probe, trace, times[-1], _state_index(trace, times[-1]), True)
    canvas = _canvas(system, _caption_height(last_caption, width))
    pen = canvas.pen(canvas.background)
    _starts_and_goals(canvas, pen)
    palette = _palette(canvas.background)
    frames = [
        _frame(canvas, motion, trace, t, n == len(times) - 1)
        .quantize(palette=palette, dither=Image.Dither.NONE)
        for n, t in enumerate(times)
    ]
    durations = [round(1000 / fps)] * (len(frames) - 1) + [HOLD_MS]
    _save_atomic(path, lambda out: frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0,
        optimize=True))


def _save_atomic(path: Path, write: Callable[[Any], None]) -> None:
    """Write through a temporary file in the target directory, then rename it into place."""
    path = Path(path)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                        dir=path.parent or Path("."))
    except OSError as exc:
        raise InputError(path, None, "cannot write the picture", found=exc.strerror) from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as out:
            write(out)
        tmp.chmod(0o644)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise InputError(path, None, "cannot write the picture", found=exc.strerror) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


__all__ = ["CONTACT_RGB", "collision", "end_time_ms", "frame_times", "outcome_text",
           "positions_at", "run_gif", "run_png"]
