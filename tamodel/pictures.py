"""The drawing kit (Pillow only) every picture of tamodel draws with: maps, routes, robots,
labels and captions.

One convention everywhere: a cell is a `scale` x `scale` square of pixels, image row 0
is the top of the map (the highest y), exactly as the map image itself is stored, so
a picture lines up with the PGM a user opens in an image viewer. Pictures draw on
`map_image` through a `Pen` (cell coordinates, floats with y up, to pixels; `map_pen`
makes the one for a map), or the cell-level `draw_route` and `mark_cell` built on it,
so no one re-derives the pixel arithmetic. `Labels` places text where it hides
nothing it should not, and a caption is a list of `Caption` pieces laid out in lines.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from tamodel.files import write_atomic
from tamodel.gridmap import FREE, OCCUPIED, UNKNOWN, Cell, OccupancyMap
from tamodel.scenario import RobotSpec

RGB = tuple[int, int, int]
Colour = RGB | str

FREE_RGB: RGB = (255, 255, 255)
OCCUPIED_RGB: RGB = (0, 0, 0)
UNKNOWN_RGB: RGB = (160, 160, 160)
INFLATED_RGB: RGB = (255, 190, 190)  # free in the map, blocked for the planner

TARGET_PX = 800  # auto scale: the longer side gets at most this many pixels

ROBOT_COLOURS: list[RGB] = [
    (31, 119, 180),  # blue
    (255, 127, 14),  # orange
    (44, 160, 44),  # green
    (214, 39, 40),  # red
    (148, 103, 189),  # purple
    (140, 86, 75),  # brown
    (227, 119, 194),  # pink
    (23, 190, 207),  # cyan
    (188, 189, 34),  # olive
    (0, 0, 128),  # navy
    (255, 0, 255),  # fuchsia
    (0, 0, 255),  # pure blue
    (0, 255, 0),  # lime
    (85, 107, 47),  # dark olive green
    (127, 255, 212),  # aquamarine
    (255, 20, 147),  # deep pink
    (0, 255, 127),  # spring green
    (138, 43, 226),  # blue violet
    (173, 255, 47),  # green yellow
    (128, 0, 0),  # maroon
]
"""20 colours, far apart in CIELAB and from white, black, grey and the inflation red;
the first ten (matplotlib's tab10 with navy for grey) are the most distinct."""

SHAPES = ("circle", "square", "cross")

CONTACT_RGB: RGB = (255, 0, 0)  # the ring around a collision's contact point
TEXT_RGB: RGB = (20, 20, 20)
CAPTION_BG_RGB: RGB = (236, 236, 236)
OUTLINE_RGB: RGB = (0, 0, 0)
WHITE: RGB = (255, 255, 255)
GREY: RGB = (90, 90, 90)
OK_RGB: RGB = (0, 110, 0)
FONT_PX = 14
LINE_PX = 18  # caption line height
PAD_PX = 4
SYMBOL_PX = 14

Point = tuple[float, float]
PointLike = Sequence[float] | npt.NDArray[np.float64]


def auto_scale(m: OccupancyMap) -> int:
    """Pixels per cell so the longer side is at most 800 px (600-800 for maps up to 200 cells)."""
    return max(1, TARGET_PX // max(m.width, m.height, 1))


def _scale(m: OccupancyMap, scale: int) -> int:
    if scale < 0:
        raise ValueError(f"scale must be >= 0 (0 = auto), got {scale}")
    return scale or auto_scale(m)


def _cell_colours(m: OccupancyMap, blocked: npt.NDArray[np.bool_] | None) -> npt.NDArray[np.uint8]:
    """One RGB per cell, [y, x]: scale-mode values 1..99 as a grey ramp, like an occupancy image."""
    data = m.data.astype(np.int16)
    level = np.clip(255 - (data * 255 + 50) // 100, 0, 255).astype(np.uint8)
    rgb = np.repeat(level[:, :, None], 3, axis=2)
    rgb[data == FREE] = FREE_RGB
    rgb[data == OCCUPIED] = OCCUPIED_RGB
    rgb[data == UNKNOWN] = UNKNOWN_RGB
    if blocked is not None:
        mask = np.asarray(blocked, dtype=bool)
        if mask.shape != data.shape:
            raise ValueError(f"blocked has shape {mask.shape}, map is {data.shape}")
        rgb[mask & (data == FREE)] = INFLATED_RGB
    return rgb


def map_image(
    m: OccupancyMap, scale: int = 0, blocked: npt.NDArray[np.bool_] | None = None
) -> Image.Image:
    """The map as an RGB picture: free white, occupied black, unknown grey.

    With `blocked` (a planning grid [y, x], see gridmap.planning_blocked) the free cells
    the planner may not use are light red, which shows at a glance why a route bends.
    """
    s = _scale(m, scale)
    rgb = _cell_colours(m, blocked)[::-1]  # image row 0 = highest y
    pixels = np.ascontiguousarray(np.repeat(np.repeat(rgb, s, axis=0), s, axis=1))
    return Image.fromarray(pixels)


def cell_centre_px(m: OccupancyMap, cell: Cell, scale: int) -> tuple[float, float]:
    """Centre of a cell in image coordinates (Pillow's: pixel i spans i-0.5 .. i+0.5)."""
    s = _scale(m, scale)
    x, y = cell
    half = (s - 1) / 2
    return (x * s + half, (m.height - 1 - y) * s + half)


def robot_colour(k: int) -> RGB:
    """Robot k's colour, the same in every picture."""
    return ROBOT_COLOURS[k % len(ROBOT_COLOURS)]


def blend(c: RGB, with_: RGB, share: float) -> RGB:
    """`share` of c over `with_` (0 = with_, 1 = c)."""
    r, g, b = (round(share * a + (1 - share) * w) for a, w in zip(c, with_, strict=True))
    return (r, g, b)


@functools.lru_cache(maxsize=4)
def font(size: int = FONT_PX) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


@dataclass(frozen=True)
class Pen:
    """Cell coordinates (floats, y up) to image pixels for one image at one scale."""

    draw: ImageDraw.ImageDraw
    scale: float  # pixels per cell
    origin: Point  # pixel centre of cell (0, 0)

    def px(self, p: PointLike) -> Point:
        return (self.origin[0] + p[0] * self.scale, self.origin[1] - p[1] * self.scale)

    def disc(self, p: PointLike, radius: float, fill: Colour | None, outline: Colour | None,
             width: int = 1) -> None:
        x, y = self.px(p)
        self.draw.ellipse((x - radius, y - radius, x + radius, y + radius), fill=fill,
                          outline=outline, width=width)

    def square(self, cell: PointLike, half: float, colour: Colour, width: int = 1) -> None:
        x, y = self.px(cell)
        self.draw.rectangle((x - half, y - half, x + half, y + half), outline=colour, width=width)

    def cross(self, cell: PointLike, half: float, colour: Colour, width: int) -> None:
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

    def path(self, points: Sequence[PointLike], colour: Colour, width: int) -> None:
        pixels = _dedupe([self.px(p) for p in points])
        if len(pixels) > 1:
            self.draw.line(pixels, fill=colour, width=width, joint="curve")

    def robot(self, p: PointLike, radius: float, colour: RGB, heading_deg: float | None) -> None:
        """A disc of the robot's real width, outlined, with a tick in its heading (0 = east)."""
        self.disc(p, radius, colour, OUTLINE_RGB, width=1)
        if heading_deg is None:
            return
        a = math.radians(heading_deg)
        x, y = self.px(p)
        reach = radius * 1.6
        self.draw.line((x, y, x + math.cos(a) * reach, y - math.sin(a) * reach),
                       fill=OUTLINE_RGB, width=max(2, round(radius / 4)))


def map_pen(draw: ImageDraw.ImageDraw, m: OccupancyMap, scale: int, top: int = 0) -> Pen:
    """The pen of a picture of map m at `scale`, the map `top` pixels below the image top."""
    s = _scale(m, scale)
    ox, oy = cell_centre_px(m, (0, 0), s)
    return Pen(draw, s, (ox, oy + top))


def _dedupe(points: list[Point]) -> list[Point]:
    out = points[:1]
    for p in points[1:]:
        if p != out[-1]:
            out.append(p)
    return out


def draw_starts_and_goals(pen: Pen, robots: Sequence[RobotSpec]) -> None:
    """Start = hollow square, goal = cross inside a thin circle of the goal tolerance."""
    s = round(pen.scale)
    for k, r in enumerate(robots):
        c = robot_colour(k)
        pen.square(r.start, 0.45 * s, c, width=max(1, s // 6))
        pen.cross(r.goal, 0.4 * s, c, width=max(1, s // 6))
        if r.tolerance > 0:
            pen.disc(r.goal, r.tolerance * s, None, blend(c, WHITE, 0.35), width=1)


# -- labels that hide nothing -------------------------------------------------------------
Box = tuple[float, float, float, float]
AROUND = (-45, 0, 45, -135, 135, 180, -90, 90)  # label directions tried, degrees, y down
FAN = (0, 30, -30, 60, -60, 90, -90)  # around the direction away from a contact


def _overlap(a: Box, b: Box) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


@dataclass
class Labels:
    """Text labels placed where they cover neither each other nor the marks reserved.

    A label that must appear (a robot's id) takes its first choice if nothing is free;
    one that may go (how long a robot waited) is dropped instead. All are drawn last,
    on top, with a white outline so they read over paths and obstacles.
    """

    pen: Pen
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
        w, h = font().getlength(text) + 4, FONT_PX + 4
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
            self.pen.draw.text(centre, text, fill=colour, font=font(), anchor="mm",
                               stroke_width=2, stroke_fill=WHITE)


# -- captions -----------------------------------------------------------------------------
class Caption(NamedTuple):
    """One piece of a caption: an optional symbol, its text, a colour, a minimum width (px).

    A symbol piece draws the symbol in `colour` and its text in the text colour; a plain
    piece draws its text in `colour`. NEWLINE starts a new line.
    """

    symbol: str
    text: str
    colour: RGB
    min_width: int = 0


NEWLINE = Caption("", "\n", TEXT_RGB)


def _layout(pieces: Sequence[Caption], width: int) -> list[tuple[int, int, Caption]]:
    """Place pieces left to right, wrapping at `width`."""
    f = font()
    out: list[tuple[int, int, Caption]] = []
    x, line = PAD_PX, 0
    for seg in pieces:
        if seg == NEWLINE:
            x, line = PAD_PX, line + 1
            continue
        w = (SYMBOL_PX + 3 if seg.symbol else 0) + int(f.getlength(seg.text)) + 12
        w = max(w, seg.min_width)
        if x > PAD_PX and x + w > width - PAD_PX:
            x, line = PAD_PX, line + 1
        out.append((x, line, seg))
        x += w
    return out


def caption_height(pieces: Sequence[Caption], width: int) -> int:
    """Pixels a caption of these pieces takes in an image `width` wide."""
    lines = 1 + max((line for _, line, _ in _layout(pieces, width)), default=0)
    return lines * LINE_PX + 2 * PAD_PX


def draw_caption(draw: ImageDraw.ImageDraw, pieces: Sequence[Caption], width: int) -> None:
    for x, line, seg in _layout(pieces, width):
        y = PAD_PX + line * LINE_PX
        if seg.symbol:
            _draw_symbol(draw, seg.symbol, x, y + 2, seg.colour)
            x += SYMBOL_PX + 3
        draw.text((x, y), seg.text, fill=TEXT_RGB if seg.symbol else seg.colour, font=font())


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
        Pen(draw, 1.0, (x + SYMBOL_PX / 2, y + SYMBOL_PX / 2)).pause((0, 0), 6, colour)
    elif symbol == "line":
        draw.line((box[0], mid, box[2], mid), fill=colour, width=3)


# -- cell-level marks ---------------------------------------------------------------------
def draw_route(
    draw: ImageDraw.ImageDraw,
    m: OccupancyMap,
    cells: Sequence[Cell],
    scale: int,
    colour: Colour,
    width: int = 0,
) -> None:
    """A polyline through the cell centres (a dot for a one-cell route); width 0 = auto."""
    if not cells:
        return
    pen = map_pen(draw, m, scale)
    w = width or max(1, round(pen.scale) // 5)
    if len(cells) == 1:
        pen.disc(cells[0], max(1.0, w / 2), colour, None)
        return
    draw.line([pen.px(c) for c in cells], fill=colour, width=w, joint="curve")


def mark_cell(
    draw: ImageDraw.ImageDraw,
    m: OccupancyMap,
    cell: Cell,
    scale: int,
    colour: Colour,
    shape: str = "circle",
) -> None:
    """Mark one cell: a filled circle (robot), an outlined square (goal) or a cross (event)."""
    if shape not in SHAPES:
        raise ValueError(f"unknown shape {shape!r}, expected one of {SHAPES}")
    pen = map_pen(draw, m, scale)
    r = max(1.0, 0.4 * pen.scale)
    line = max(1, round(pen.scale) // 6)
    if shape == "circle":
        pen.disc(cell, r, colour, None)
    elif shape == "square":
        pen.square(cell, r, colour, line)
    else:
        pen.cross(cell, r, colour, line)


def save_png(img: Image.Image, path: Path) -> None:
    """Write a PNG atomically (tamodel.files): never half a picture a report links to."""
    write_atomic(path, lambda out: img.save(out, format="PNG"), "picture")
