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
import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from tamodel import discretization as disc
from tamodel.errors import InputError
from tamodel.files import write_atomic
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
PointLike = Sequence[float] | npt.NDArray[np.float64]

CONTACT_RGB: RGB = (255, 0, 0)  # the ring around a collision's contact point
TEXT_RGB: RGB = (20, 20, 20)
CAPTION_BG_RGB: RGB = (236, 236, 236)
OUTLINE_RGB: RGB = (0, 0, 0)
WHITE: RGB = (255, 255, 255)
GREY: RGB = (90, 90, 90)
OK_RGB: RGB = (0, 110, 0)
INSET_FRAME_RGB: RGB = (60, 60, 60)
TRAIL_SHARE = 0.45  # GIF trails: the robot colour this much over white
FONT_PX = 14
LINE_PX = 18
PAD_PX = 4
SYMBOL_PX = 14
INSET_ROBOT_PX = 40  # robot diameter in the contact inset
INSET_MAX_PX = 208
INSET_GAP = 8
OBSTACLE_WEIGHT = 0.02  # inset placement: per non-white map pixel; a path sample weighs 1
HEAVY_WEIGHT = 200.0  # a start, a goal or a robot at the contact instant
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
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        if i < 0:
            out: npt.NDArray[np.float64] = self.pos[0].copy()
        elif i + 1 < len(self.times):
            t0, t1 = float(self.times[i]), float(self.times[i + 1])
            out = self.pos[i] + (self.pos[i + 1] - self.pos[i]) * ((t - t0) / (t1 - t0))
        else:
            dt = np.minimum(t - float(self.times[-1]), self.leg_end)
            out = self.pos[-1] + self.rate * dt[:, None]
        return out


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
    """"no violation", or each as "no_collision violated at 3175.7 ms: r3 & r4 head-on (...)"."""
    if not trace.violations:
        return "no violation"
    parts = []
    for v in trace.violations:
        when = v.get("exact_time_ms", v.get("time_ms"))
        at = fmt_ms(float(when)) if when is not None else "?"
        text = f"{v.get('property', '?')} violated at {at} ms"
        robots = v.get("robots") or []
        if robots:
            text += ": " + " & ".join(str(r) for r in robots)
        if v.get("kind"):
            text += f" {v['kind']}"
        if v.get("distance_m") is not None:
            text += f" ({float(v['distance_m']):.3f} m apart)"
        parts.append(text)
    return "; ".join(parts)


def fmt_ms(t: float) -> str:
    """A model time for people: whole ms as an integer, else one decimal (3175.7)."""
    return f"{t:.0f}" if abs(t - round(t)) < 0.05 else f"{t:.1f}"


# -- drawing ----------------------------------------------------------------------------
def _colour(k: int) -> RGB:
    return ROBOT_COLOURS[k % len(ROBOT_COLOURS)]


def _blend(c: RGB, with_: RGB, share: float) -> RGB:
    """`share` of c over `with_` (0 = with_, 1 = c)."""
    r, g, b = (round(share * a + (1 - share) * w) for a, w in zip(c, with_, strict=True))
    return (r, g, b)


@functools.lru_cache(maxsize=4)
def _font(size: int = FONT_PX) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


@dataclass(frozen=True)
class _Pen:
    """Cell coordinates (floats, y up) to image pixels for one image at one scale."""

    draw: ImageDraw.ImageDraw
    scale: float  # pixels per cell
    origin: Point  # pixel centre of cell (0, 0)

    def px(self, p: PointLike) -> Point:
        return (self.origin[0] + p[0] * self.scale, self.origin[1] - p[1] * self.scale)

    def disc(self, p: PointLike, radius: float, fill: RGB | None, outline: RGB | None,
             width: int = 1) -> None:
        x, y = self.px(p)
        self.draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=fill,
                          outline=outline, width=width)

    def square(self, cell: PointLike, half: float, colour: RGB, width: int = 1) -> None:
        x, y = self.px(cell)
        self.draw.rectangle((x - half, y - half, x + half, y + half), outline=colour, width=width)

    def cross(self, cell: PointLike, half: float, colour: RGB, width: int) -> None:
        x, y = self.px(cell)
        self.draw.line((x - half, y - half, x + half, y + half), fill=colour, width=width)
        self.draw.line((x - half, y + half, x + half, y - half), fill=colour, width=width)

    def pause(self, p: PointLike, half: float, colour: RGB) -> None:
        """A pause button: white box, robot-coloured frame and two bars (where it waited)."""
        x, y = self.px(p)
        self.draw.rectangle((x - half, y - half, x + half, y + half), fill=WHITE, outline=colour,
                            width=max(1, round(half / 4)))
        bar = max(1.0, half / 3)
        for cx in (x - half / 2.5, x + half / 2.5):
            self.draw.rectangle((cx - bar / 2, y - half / 2, cx + bar / 2, y + half / 2),
                                fill=colour)

    def path(self, points: Sequence[PointLike], colour: RGB, width: int) -> None:
        pixels = _dedupe([self.px(p) for p in points])
        if len(pixels) > 1:
            self.draw.line(pixels, fill=colour, width=width, joint="curve")


def _dedupe(points: list[Point]) -> list[Point]:
    out = points[:1]
    for p in points[1:]:
        if p != out[-1]:
            out.append(p)
    return out


Box = tuple[float, float, float, float]
AROUND = (-45, 0, 45, -135, 135, 180, -90, 90)  # label directions tried, degrees, y down
FAN = (0, 30, -30, 60, -60, 90, -90)  # around the direction away from a contact


def _overlap(a: Box, b: Box) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@dataclass
class _Labels:
    """Text labels placed where they cover neither each other nor the marks reserved.

    A label that must appear (a robot's id) takes its first choice if nothing is free;
    one that may go (how long a robot waited) is dropped instead. All are drawn last,
    on top, with a white outline so they read over paths and obstacles.
    """

    pen: _Pen
    bounds: Box
    taken: list[Box] = field(default_factory=list)
    placed: list[tuple[Point, str, RGB]] = field(default_factory=list)

    def reserve(self, p: PointLike, half: float) -> None:
        x, y = self.pen.px(p)
        self.taken.append((x - half, y - half, x + half, y + half))

    def add(self, p: PointLike, text: str, colour: RGB, radius: float, *,
            away: PointLike | None = None, clearance: float = 0.0, force: bool = False) -> bool:
        """Place `text` next to p (radius px clear of it), or outside `clearance` px from `away`
        on p's side of it. Returns whether it was placed."""
        w, h = _font().getlength(text) + 4, FONT_PX + 4
        x, y = self.pen.px(p)
        if away is None:
            origin, gap, angles = (x, y), radius + 2, [math.radians(a) for a in AROUND]
        else:
            ax, ay = self.pen.px(away)
            base = math.atan2(y - ay, x - ax) if math.hypot(x - ax, y - ay) > 1e-6 else -0.8
            origin, gap, angles = (ax, ay), clearance, [base + math.radians(a) for a in FAN]
        boxes = []
        for a in angles:
            dx, dy = math.cos(a), math.sin(a)
            reach = gap + abs(dx) * w / 2 + abs(dy) * h / 2
            cx, cy = origin[0] + dx * reach, origin[1] + dy * reach
            boxes.append((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        free = [b for b in boxes if self._inside(b) and not any(_overlap(b, t) for t in self.taken)]
        if not free and not force:
            return False
        box = free[0] if free else boxes[0]
        self.taken.append(box)
        self.placed.append((((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), text, colour))
        return True

    def _inside(self, b: Box) -> bool:
        x0, y0, x1, y1 = self.bounds
        return b[0] >= x0 and b[1] >= y0 and b[2] <= x1 and b[3] <= y1

    def draw(self) -> None:
        for centre, text, colour in self.placed:
            self.pen.draw.text(centre, text, fill=colour, font=_font(), anchor="mm",
                               stroke_width=2, stroke_fill=WHITE)


@dataclass(frozen=True)
class _Canvas:
    """What both pictures share: the map below a caption strip of `top` px, robot radii."""

    system: RobotSystem
    scale: int
    top: int
    background: Image.Image
    radii: tuple[float, ...]  # robot radius in pixels (real width)

    def pen(self, img: Image.Image) -> _Pen:
        ox, oy = cell_centre_px(self.system.scenario.map, (0, 0), self.scale)
        return _Pen(ImageDraw.Draw(img), self.scale, (ox, oy + self.top))

    def labels(self, pen: _Pen) -> _Labels:
        """A label placer for the map area, with every start and goal mark reserved."""
        labels = _Labels(pen, (0.0, float(self.top), float(self.background.width),
                               float(self.background.height)))
        for r in self.system.scenario.robots:
            labels.reserve(r.start, 0.5 * self.scale)
            labels.reserve(r.goal, 0.5 * self.scale)
        return labels

    @property
    def line_width(self) -> int:
        """Width of a travelled path: a fifth of a cell, as pictures.draw_route, at most 6 px."""
        return max(1, min(6, self.scale // 5))


def _canvas(system: RobotSystem, caption_height: int) -> _Canvas:
    """The map with the first robot's inflated cells, below an empty caption strip."""
    sc = system.scenario
    m = sc.map
    scale = auto_scale(m)
    blocked = planning_blocked(m, sc.inflation_m(sc.robots[0])) if sc.robots else None
    plain = map_image(m, scale, blocked)
    img = Image.new("RGB", (plain.width, plain.height + caption_height), CAPTION_BG_RGB)
    img.paste(plain, (0, caption_height))
    if caption_height:
        ImageDraw.Draw(img).line((0, caption_height - 1, img.width, caption_height - 1),
                                 fill=GREY)
    return _Canvas(system, scale, caption_height, img, _radii(system, scale))


def _radii(system: RobotSystem, scale: int) -> tuple[float, ...]:
    """Each robot's radius in pixels: half its real width."""
    res = system.scenario.map.resolution
    return tuple(max(2.0, r.width / res * scale / 2) for r in system.scenario.robots)


def _inset_zoom(system: RobotSystem) -> int:
    """Magnification of the contact inset (robots about 40 px wide), 0 when not worth one."""
    m = system.scenario.map
    scale = auto_scale(m)
    zoom = int(INSET_ROBOT_PX // (2 * max(_radii(system, scale), default=1.0)))
    side = min(INSET_MAX_PX, int(0.42 * min(m.width, m.height) * scale))
    return zoom if zoom >= 2 and side >= 60 else 0


class Segment(NamedTuple):
    """One piece of a caption: an optional symbol, its text, a colour, a minimum width (px).

    A symbol segment draws the symbol in `colour` and its text in the text colour; a plain
    segment draws its text in `colour`. NEWLINE starts a new line.
    """

    symbol: str
    text: str
    colour: RGB
    min_width: int = 0


NEWLINE = Segment("", "\n", TEXT_RGB)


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
    lines = 1 + max((line for _, line, _ in _layout(segments, width)), default=0)
    return lines * LINE_PX + 2 * PAD_PX


def _draw_caption(draw: ImageDraw.ImageDraw, segments: Sequence[Segment], width: int) -> None:
    for x, line, seg in _layout(segments, width):
        y = PAD_PX + line * LINE_PX
        if seg.symbol:
            _draw_symbol(draw, seg.symbol, x, y + 2, seg.colour)
            x += SYMBOL_PX + 3
        draw.text((x, y), seg.text, fill=TEXT_RGB if seg.symbol else seg.colour, font=_font())


def _draw_symbol(draw: ImageDraw.ImageDraw, symbol: str, x: int, y: int, colour: RGB) -> None:
    box = (x + 1, y + 1, x + SYMBOL_PX - 2, y + SYMBOL_PX - 2)
    mid = y + SYMBOL_PX // 2
    if symbol == "disc":
        draw.ellipse(box, fill=colour, outline=OUTLINE_RGB)
    elif symbol == "square":
        draw.rectangle(box, outline=colour, width=2)
    elif symbol == "cross":
        draw.line(box, fill=colour, width=2)
        draw.line((box[0], box[3], box[2], box[1]), fill=colour, width=2)
    elif symbol == "ring":
        draw.ellipse(box, outline=colour, width=2)
    elif symbol == "swatch":
        draw.rectangle(box, fill=colour, outline=GREY)
    elif symbol == "small-square":
        draw.rectangle((x + 4, y + 4, x + SYMBOL_PX - 5, y + SYMBOL_PX - 5), outline=colour)
    elif symbol == "pause":
        _Pen(draw, 1.0, (x + SYMBOL_PX / 2, y + SYMBOL_PX / 2)).pause((0, 0), 6, colour)
    elif symbol == "line":
        draw.line((box[0], mid, box[2], mid), fill=colour, width=3)


def _robot_legend(system: RobotSystem) -> list[Segment]:
    return [Segment("disc", r.id, _colour(k)) for k, r in enumerate(system.scenario.robots)]


def _inflated_legend(system: RobotSystem) -> Segment:
    first = system.scenario.robots[0].id if system.scenario.robots else "-"
    return Segment("swatch", f"inflated for {first}", INFLATED_RGB)


def _starts_and_goals(canvas: _Canvas, pen: _Pen) -> None:
    """Start = hollow square, goal = cross inside a thin circle of the goal tolerance."""
    s = canvas.scale
    for k, r in enumerate(canvas.system.scenario.robots):
        c = _colour(k)
        pen.square(r.start, 0.45 * s, c, width=max(1, s // 6))
        pen.cross(r.goal, 0.4 * s, c, width=max(1, s // 6))
        if r.tolerance > 0:
            pen.disc(r.goal, r.tolerance * s, None, _blend(c, WHITE, 0.35), width=1)


def _robot(pen: _Pen, p: PointLike, radius: float, colour: RGB, heading: int | None) -> None:
    """A disc of the robot's real width, outlined, with a tick in its heading."""
    pen.disc(p, radius, colour, OUTLINE_RGB, width=1)
    if heading is None:
        return
    hx, hy = disc.HEADINGS[heading % 8]
    norm = math.hypot(hx, hy)
    x, y = pen.px(p)
    reach = radius * 1.6
    pen.draw.line((x, y, x + hx / norm * reach, y - hy / norm * reach), fill=OUTLINE_RGB,
                  width=max(2, round(radius / 4)))


def _headings(trace: Trace, t: float) -> list[int] | None:
    if not trace.steps:
        return None
    return [int(r["heading"]) for r in trace.steps[_state_index(trace, t)].robots]


def _paths_until(motion: _Motion, t: float) -> list[list[PointLike]]:
    """Each robot's travelled polyline from the start to its position at time t."""
    n = int(np.searchsorted(motion.times, t, side="right"))
    now = motion.at(t)
    return [[*motion.pos[:n, k], now[k]] for k in range(motion.pos.shape[1])]


# -- the contact of a collision ---------------------------------------------------------
@dataclass(frozen=True)
class _Contact:
    time: float
    pair: tuple[int, int]
    positions: npt.NDArray[np.float64]  # every robot at the contact instant
    point: Point  # where the two discs touch (cells)


def _contact(system: RobotSystem, motion: _Motion, trace: Trace) -> _Contact | None:
    hit = collision(trace)
    if hit is None:
        return None
    ids = [r.id for r in system.scenario.robots]
    pair = [ids.index(r) for r in hit.get("robots", []) if r in ids]
    if len(pair) != 2:
        return None
    t = float(hit.get("exact_time_ms", hit.get("time_ms", 0)))
    at = motion.at(t)
    a, b = pair
    wa, wb = system.scenario.robots[a].width, system.scenario.robots[b].width
    point = at[a] + (at[b] - at[a]) * (wa / (wa + wb))
    return _Contact(t, (a, b), at, (float(point[0]), float(point[1])))


def _ring(pen: _Pen, canvas: _Canvas, c: _Contact, zoom: float = 1.0) -> float:
    """A red ring (white halo) around the contact point, just clear of both discs.

    Returns its outer radius in px, the clearance labels keep from the contact point.
    """
    body = 2 * max(canvas.radii[k] for k in c.pair) * zoom  # the far edge of either disc
    width = max(2, min(4, round(canvas.scale / 6)))
    outer = body + max(2.0, 0.15 * body) + width
    pen.disc(c.point, outer + 2, None, WHITE, width=2)
    pen.disc(c.point, outer, None, CONTACT_RGB, width=width)
    return outer + 2


def _contact_labels(labels: _Labels, canvas: _Canvas, c: _Contact, clearance: float,
                    zoom: float = 1.0) -> None:
    """The ids of the two colliding robots, outside the ring on each robot's side."""
    for k in c.pair:
        robot = canvas.system.scenario.robots[k]
        labels.add(c.positions[k], robot.id, _colour(k), canvas.radii[k] * zoom, away=c.point,
                   clearance=clearance, force=True)
    x, y = labels.pen.px(c.point)
    labels.taken.append((x - clearance, y - clearance, x + clearance, y + clearance))


def _inset_geometry(canvas: _Canvas, img: Image.Image, c: _Contact,
                    motion: _Motion) -> tuple[int, tuple[int, int, int, int], Point] | None:
    """Zoom, source box (canvas px) and where the inset goes (its top-left corner)."""
    zoom = _inset_zoom(canvas.system)
    map_w, map_h = img.width, img.height - canvas.top
    side = min(INSET_MAX_PX, int(0.42 * min(map_w, map_h)))
    if not zoom:
        return None
    src = max(4, side // zoom)
    pen = canvas.pen(img)
    cx, cy = pen.px(c.point)
    left = min(max(0, round(cx - src / 2)), map_w - src)
    top = min(max(canvas.top, round(cy - src / 2)), img.height - src)
    box = (left, top, left + src, top + src)
    return zoom, box, _inset_place(canvas, img, motion, c, box, src * zoom)


def _inset_place(canvas: _Canvas, img: Image.Image, motion: _Motion, c: _Contact,
                 box: tuple[int, int, int, int], size: int) -> Point:
    """Top-left corner for the inset: hiding the least of the paths, starts, goals, robots and
    obstacles (a summed-area table over the map), clear of the source box, nearest on ties."""
    pen = canvas.pen(img)
    robots = canvas.system.scenario.robots
    heavy = [r.start for r in robots] + [r.goal for r in robots] + list(c.positions)
    marks = [(pen.px(p), 1.0) for p in motion.pos.reshape(-1, 2)]
    marks += [(pen.px(p), HEAVY_WEIGHT) for p in heavy]
    weight = np.zeros((img.height + 1, img.width + 1))
    shown = np.asarray(canvas.background.convert("L"), dtype=np.float64)
    weight[1:, 1:] = np.where(shown < 250, OBSTACLE_WEIGHT, 0.0)  # obstacles, inflation, marks
    weight[1:canvas.top + 1, :] = 0.0
    for (x, y), w in marks:
        if 0 <= x < img.width and 0 <= y < img.height:
            weight[int(y) + 1, int(x) + 1] += w
    table = weight.cumsum(axis=0).cumsum(axis=1)
    lo_y, hi_y = canvas.top + INSET_GAP, img.height - size - INSET_GAP
    hi_x = img.width - size - INSET_GAP
    xs = sorted({*range(INSET_GAP, max(INSET_GAP, hi_x) + 1, 8), max(INSET_GAP, hi_x)})
    ys = sorted({*range(lo_y, max(lo_y, hi_y) + 1, 8), max(lo_y, hi_y)})
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    reach = canvas.scale

    def cost(corner: tuple[int, int]) -> tuple[float, float]:
        x0, y0 = corner
        x1, y1 = min(x0 + size, img.width), min(y0 + size, img.height)
        # marks are drawn about a cell wide: count those within a cell of the inset too
        a, b = max(0, x0 - reach), max(0, y0 - reach)
        c, d = min(img.width, x1 + reach), min(img.height, y1 + reach)
        hidden = table[d, c] - table[b, c] - table[d, a] + table[b, a]
        clash = (x0 - INSET_GAP < box[2] and box[0] < x1 + INSET_GAP
                 and y0 - INSET_GAP < box[3] and box[1] < y1 + INSET_GAP)
        return (hidden + 1e9 * clash, math.dist((x0 + size / 2, y0 + size / 2), (cx, cy)))

    x0, y0 = min(((x, y) for x in xs for y in ys), key=cost)
    return float(x0), float(y0)


def _draw_inset(img: Image.Image, canvas: _Canvas, c: _Contact, motion: _Motion,
                trace: Trace) -> None:
    """A magnified view of the contact where it hides least, linked to where it is."""
    geo = _inset_geometry(canvas, img, c, motion)
    if geo is None:
        return
    zoom, (left, top, right, bottom), (x0, y0) = geo
    inset = canvas.background.crop((left, top, right, bottom))
    inset = inset.resize((inset.width * zoom, inset.height * zoom), Image.Resampling.NEAREST)
    main = canvas.pen(img)
    ox, oy = main.origin
    half = (zoom - 1) / 2
    pen = _Pen(ImageDraw.Draw(inset), canvas.scale * zoom,
               ((ox - left) * zoom + half, (oy - top) * zoom + half))
    for k, points in enumerate(_paths_until(motion, c.time)):
        pen.path(points, _colour(k), max(2, min(8, canvas.scale * zoom // 10)))
    headings = _headings(trace, c.time)
    labels = _Labels(pen, (0.0, FONT_PX + 4.0, float(inset.width), inset.height - 16.0))
    for k in range(canvas.system.n):
        _robot(pen, c.positions[k], canvas.radii[k] * zoom, _colour(k),
               headings[k] if headings else None)
        labels.reserve(c.positions[k], canvas.radii[k] * zoom)
    _contact_labels(labels, canvas, c, _ring(pen, canvas, c, zoom), zoom)
    for k, r in enumerate(canvas.system.scenario.robots):
        if k not in c.pair:
            labels.add(c.positions[k], r.id, _colour(k), canvas.radii[k] * zoom)
    labels.draw()
    _inset_text(pen.draw, inset, canvas, zoom, c)
    frame = (x0 - 2, y0 - 2, x0 + inset.width + 1, y0 + inset.height + 1)
    source = (left, top, right - 1, bottom - 1)
    main.draw.line(_nearest_corners(source, frame), fill=INSET_FRAME_RGB, width=1)
    main.draw.rectangle(source, outline=INSET_FRAME_RGB, width=1)
    img.paste(inset, (int(x0), int(y0)))
    main.draw.rectangle(frame, outline=INSET_FRAME_RGB, width=2)


def _nearest_corners(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """The closest pair of corners of two boxes (x0, y0, x1, y1): where a leader line goes."""
    ca = [(x, y) for x in (a[0], a[2]) for y in (a[1], a[3])]
    cb = [(x, y) for x in (b[0], b[2]) for y in (b[1], b[3])]
    p, q = min(((p, q) for p in ca for q in cb), key=lambda pq: math.dist(*pq))
    return (*p, *q)


def _inset_text(draw: ImageDraw.ImageDraw, inset: Image.Image, canvas: _Canvas, zoom: int,
                c: _Contact) -> None:
    """Title (zoom, time) at the top, a one-cell scale bar at the bottom."""
    ids = [canvas.system.scenario.robots[k].id for k in c.pair]
    draw.text((4, 2), f"contact {ids[0]}-{ids[1]} at {fmt_ms(c.time)} ms  (x{zoom})",
              fill=TEXT_RGB, font=_font(), stroke_width=2, stroke_fill=WHITE)
    cell = canvas.scale * zoom
    y = inset.height - 8
    draw.line((6, y, 6 + cell, y), fill=TEXT_RGB, width=3)
    draw.text((10 + cell, y - FONT_PX + 2), f"1 cell = {canvas.system.scenario.map.resolution:g} m",
              fill=TEXT_RGB, font=_font(), stroke_width=2, stroke_fill=WHITE)


# -- the PNG ----------------------------------------------------------------------------
EPISODE_WORDS = {"WAITING": "wait", "BACKING": "back-off", "STUCK": "stuck"}


def _episodes(trace: Trace, k: int) -> list[tuple[str, int, int, PointLike]]:
    """Robot k's spells of waiting, backing off or being stuck: (mode, from, to ms, where)."""
    out: list[tuple[str, int, int, PointLike]] = []
    current: tuple[str, int, PointLike] | None = None
    for step in trace.steps:
        mode = str(step.robots[k]["mode"])
        if current is not None and mode != current[0]:
            out.append((current[0], current[1], step.time, current[2]))
            current = None
        if current is None and mode in EPISODE_WORDS:
            current = (mode, step.time, step.robots[k]["pos"])
    if current is not None:
        out.append((current[0], current[1], trace.steps[-1].time, current[2]))
    return out


def _episode_marks(trace: Trace, k: int) -> list[tuple[PointLike, str]]:
    """Where robot k paused and a label: spells at one place join ("wait 560 ms, back-off ...")."""
    marks: list[tuple[PointLike, str]] = []
    last: PointLike | None = None
    for mode, t0, t1, where in _episodes(trace, k):
        text = EPISODE_WORDS[mode] + (f" {t1 - t0} ms" if mode != "STUCK" else "")
        if marks and last is not None and math.dist(last, where) < 1e-6:
            head, _, at = marks[-1][1].rpartition(" @ ")
            marks[-1] = (where, f"{head}, {text} @ {at}")
        else:
            marks.append((where, f"{text} @ {t0} ms"))
        last = where
    return marks


def _draw_episodes(pen: _Pen, canvas: _Canvas, trace: Trace) -> list[tuple[PointLike, str, RGB]]:
    """A pause mark where a robot waited, backed off or got stuck; returns their labels."""
    out = []
    half = 0.45 * min(canvas.scale, 24)
    for k in range(canvas.system.n):
        for where, text in _episode_marks(trace, k):
            pen.pause(where, half, _colour(k))
            out.append((where, text, _colour(k)))
    return out


def _png_caption(system: RobotSystem, trace: Trace) -> list[Segment]:
    title = (f"{system.scenario.name}: {trace.engine} run, ends at "
             f"{fmt_ms(end_time_ms(trace))} ms ({trace.end})")
    outcome = Segment("", outcome_text(trace), CONTACT_RGB if trace.violations else OK_RGB)
    symbols = [Segment("line", "travelled path", GREY), Segment("square", "start", GREY),
               Segment("cross", "goal (circle: tolerance)", GREY),
               Segment("disc", "end position, tick = heading", GREY)]
    if any(_episodes(trace, k) for k in range(system.n)):
        symbols.append(Segment("pause", "waited / backed off / stuck here", GREY))
    word = "contact (inset: magnified)" if _inset_zoom(system) else "contact"
    contact = [Segment("ring", word, CONTACT_RGB)] if collision(trace) is not None else []
    return [Segment("", title, TEXT_RGB), NEWLINE, outcome, NEWLINE, *_robot_legend(system),
            NEWLINE, *symbols, _inflated_legend(system), *contact]


def run_png(system: RobotSystem, trace: Trace, path: Path) -> None:
    """The whole run in one picture: paths, starts, goals, end positions, the contact if any."""
    motion = _motion(system, trace)
    caption = _png_caption(system, trace)
    width = auto_scale(system.scenario.map) * system.scenario.map.width
    canvas = _canvas(system, _caption_height(caption, width))
    img = canvas.background.copy()
    pen = canvas.pen(img)
    _draw_caption(pen.draw, caption, img.width)
    _starts_and_goals(canvas, pen)
    end = end_time_ms(trace)
    for k, points in enumerate(_paths_until(motion, end)):
        pen.path(points, _colour(k), canvas.line_width)
    pauses = _draw_episodes(pen, canvas, trace)
    contact = _contact(system, motion, trace)
    final = motion.at(end)
    headings = _headings(trace, end)
    at_contact = contact is not None and bool(np.allclose(contact.positions, final))
    if contact is not None and not at_contact:
        for k in contact.pair:  # the run went on after the contact: show it separately
            pen.disc(contact.positions[k], canvas.radii[k], None, _colour(k), width=2)
    labels = canvas.labels(pen)
    for k in range(system.n):
        _robot(pen, final[k], canvas.radii[k], _colour(k), headings[k] if headings else None)
        labels.reserve(final[k], canvas.radii[k])
    for where, _, _ in pauses:
        labels.reserve(where, 0.45 * min(canvas.scale, 24))
    if contact is not None:
        clearance = _ring(pen, canvas, contact)
        if at_contact:
            _contact_labels(labels, canvas, contact, clearance)
    for k, r in enumerate(system.scenario.robots):
        if not (at_contact and contact is not None and k in contact.pair):
            labels.add(final[k], r.id, _colour(k), canvas.radii[k], force=True)
    for where, text, colour in pauses:
        labels.add(where, text, colour, 0.45 * min(canvas.scale, 24))
    labels.draw()
    if contact is not None:
        _draw_inset(img, canvas, contact, motion, trace)
    save_png(img, path)


# -- the GIF ----------------------------------------------------------------------------
def frame_times(end_ms: float, fps: int = 10, speedup: float = 4.0,
                max_frames: int = 600) -> list[float]:
    """Model times of the frames: every 1000/fps*speedup ms (wider to fit max_frames), then end."""
    if fps <= 0 or speedup <= 0 or max_frames < 2:
        raise ValueError(f"need fps > 0, speedup > 0 and max_frames >= 2, got fps={fps}, "
                         f"speedup={speedup}, max_frames={max_frames}")
    step = 1000.0 / fps * speedup
    before = max(0, math.ceil(end_ms / step - 1e-9))  # frames strictly before the end
    if before + 1 > max_frames:
        before = max_frames - 1
        step = end_ms / before
    return [i * step for i in range(before)] + [end_ms]


MODE_LEGEND = "R ready  M moving  W waiting  B backing off  D done  S stuck"


def _frame_caption(canvas: _Canvas, trace: Trace, t: float, end: float) -> list[Segment]:
    robots = trace.steps[_state_index(trace, t)].robots if trace.steps else None
    ids = [r.id for r in canvas.system.scenario.robots]
    modes = [Segment("disc", f"{rid} {str(robots[k]['mode'])[:1] if robots else 'R'}", _colour(k))
             for k, rid in enumerate(ids)]
    slot = int(_font().getlength(f"t = {fmt_ms(end)}8.8 ms")) + 16
    outcome = f"outcome: {outcome_text(trace)}"
    return [Segment("", f"t = {fmt_ms(t)} ms", TEXT_RGB, slot), *modes,
            Segment("", MODE_LEGEND, GREY), NEWLINE,
            Segment("small-square", "scan record: where a robot last saw the others", GREY),
            Segment("", "dots: lane of its move", GREY),
            Segment("square", "start", GREY), Segment("cross", "goal", GREY), NEWLINE,
            Segment("ring" if collision(trace) else "", outcome,
                    CONTACT_RGB if trace.violations else OK_RGB)]


def _lane(system: RobotSystem, k: int, r: dict[str, Any]) -> list[tuple[int, int]]:
    """The lane robot k checks for its current move (MOVING) or the move it waits for."""
    cell = (int(r["cell"][0]), int(r["cell"][1]))
    if r["mode"] == "MOVING":
        nxt = (int(r["to"][0]), int(r["to"][1]))
    elif r["mode"] == "WAITING":
        route = system.trees[system.scenario.robots[k].id].routes[int(r["route"])].cells
        i = int(r["index"])
        nxt = route[i + 1] if i + 1 < len(route) else cell
    else:
        return []
    if nxt == cell:
        return []
    spec = system.scenario.robots[k]
    offsets = disc.lane_offsets(disc.heading_of(nxt[0] - cell[0], nxt[1] - cell[1]),
                                system.scenario.map.resolution, spec.length, spec.width,
                                spec.safe_margin, spec.stop_zone)
    return [(cell[0] + dx, cell[1] + dy) for dx, dy in offsets]


def _draw_lanes(pen: _Pen, canvas: _Canvas, robots: Sequence[dict[str, Any]]) -> None:
    """Each moving or waiting robot's lane as small dots in a light shade of its colour."""
    radius = max(1.0, 0.12 * canvas.scale)
    for k, r in enumerate(robots):
        shade = _blend(_colour(k), WHITE, TRAIL_SHARE)
        for cell in _lane(canvas.system, k, r):
            pen.disc(cell, radius, shade, None)


def _draw_records(pen: _Pen, canvas: _Canvas, robots: Sequence[dict[str, Any]]) -> None:
    """Robot k's record of each other robot: a hollow square in k's colour, nested by k."""
    s = canvas.scale
    for k, r in enumerate(robots):
        half = s * (0.2 + 0.07 * (k % 5))
        for j, cell in enumerate(r.get("record", [])):
            if j != k and cell[0] >= 0 and cell[1] >= 0:
                pen.square(cell, half, _colour(k))


def _frame(canvas: _Canvas, motion: _Motion, trace: Trace, t: float, end: float,
           contact: _Contact | None) -> Image.Image:
    """One frame at model time t; the contact (ring and inset) only on the last one."""
    img = canvas.background.copy()
    pen = canvas.pen(img)
    _draw_caption(pen.draw, _frame_caption(canvas, trace, t, end), img.width)
    for k, points in enumerate(_paths_until(motion, t)):
        pen.path(points, _blend(_colour(k), WHITE, TRAIL_SHARE), max(1, canvas.line_width // 2))
    robots = trace.steps[_state_index(trace, t)].robots if trace.steps else ()
    _draw_lanes(pen, canvas, robots)
    at = motion.at(t)
    labels = canvas.labels(pen)
    for k in range(canvas.system.n):
        heading = int(robots[k]["heading"]) if robots else None
        _robot(pen, at[k], canvas.radii[k], _colour(k), heading)
        labels.reserve(at[k], canvas.radii[k])
    _draw_records(pen, canvas, robots)
    pair = contact.pair if contact is not None and t >= contact.time else ()
    if contact is not None and pair:
        _contact_labels(labels, canvas, contact, _ring(pen, canvas, contact))
    for k, r in enumerate(canvas.system.scenario.robots):
        mode = str(robots[k]["mode"]) if robots else "READY"
        if k not in pair:
            text = r.id if mode == "MOVING" else f"{r.id} {mode.lower()}"
            labels.add(at[k], text, _colour(k), canvas.radii[k], force=True)
    labels.draw()
    if contact is not None and pair:
        _draw_inset(img, canvas, contact, motion, trace)
    return img


def _palette(background: Image.Image) -> Image.Image:
    """One fixed palette: the background's colours, every drawing colour, text edge blends."""
    rgb = np.asarray(background, dtype=np.int32).reshape(-1, 3)
    codes = np.unique((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2])
    colours: dict[RGB, None] = {(int(c) >> 16, (int(c) >> 8) & 255, int(c) & 255): None
                                for c in codes}
    inks = [*ROBOT_COLOURS, CONTACT_RGB, TEXT_RGB, OUTLINE_RGB, WHITE, GREY, OK_RGB,
            INFLATED_RGB, INSET_FRAME_RGB, CAPTION_BG_RGB]
    for ink in inks:
        colours[ink] = None
    for ink in ROBOT_COLOURS:
        colours[_blend(ink, WHITE, TRAIL_SHARE)] = None
        colours[_blend(ink, WHITE, 0.35)] = None  # goal tolerance circles
    for ink in inks:  # anti-aliased text edges, on white and on the caption strip
        for paper in (WHITE, CAPTION_BG_RGB):
            for share in (0.33, 0.67):
                colours[_blend(ink, paper, share)] = None
    flat = [v for c in list(colours)[:256] for v in c]
    pal = Image.new("P", (1, 1))
    pal.putpalette(flat + [0] * (768 - len(flat)))
    return pal


def run_gif(system: RobotSystem, trace: Trace, path: Path, fps: int = 10, speedup: float = 4.0,
            max_frames: int = 600) -> None:
    """The run as an animation: robots, headings, trails and scan records over time.

    One frame per 1000/fps*speedup ms of model time (wider if that exceeds max_frames),
    each shown 1000/fps ms; the last frame, at the end of the run with the violation
    marked as in the PNG, is held 2 s.
    """
    motion = _motion(system, trace)
    end = end_time_ms(trace)
    times = frame_times(end, fps, speedup, max_frames)
    width = auto_scale(system.scenario.map) * system.scenario.map.width
    probe = _Canvas(system, 1, 0, Image.new("RGB", (1, 1)), ())
    canvas = _canvas(system, _caption_height(_frame_caption(probe, trace, end, end), width))
    _starts_and_goals(canvas, canvas.pen(canvas.background))
    palette = _palette(canvas.background)
    contact = _contact(system, motion, trace)
    frames = [_frame(canvas, motion, trace, t, end, contact if n == len(times) - 1 else None)
              .quantize(palette=palette, dither=Image.Dither.NONE)
              for n, t in enumerate(times)]
    durations = [round(1000 / fps)] * (len(frames) - 1) + [HOLD_MS]
    write_atomic(path, lambda out: frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0,
        optimize=True), "picture")




__all__ = ["CONTACT_RGB", "Segment", "collision", "end_time_ms", "fmt_ms", "frame_times",
           "outcome_text", "positions_at", "run_gif", "run_png"]
