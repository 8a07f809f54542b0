"""Pictures of maps, routes and robots (Pillow only), shared by every report that draws.

One convention everywhere: a cell is a `scale` x `scale` square of pixels, image row 0
is the top of the map (the highest y), exactly as the map image itself is stored, so
a picture lines up with the PGM a user opens in an image viewer. Other modules draw
routes and robots on top of `map_image` with `cell_centre_px`, `draw_route` and
`mark_cell`, so no one re-derives the pixel arithmetic.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw

from tamodel.files import write_atomic
from tamodel.gridmap import FREE, OCCUPIED, UNKNOWN, Cell, OccupancyMap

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
    s = _scale(m, scale)
    w = width or max(1, s // 5)
    points = [cell_centre_px(m, c, s) for c in cells]
    if len(points) == 1:
        px, py = points[0]
        r = max(1.0, w / 2)
        draw.ellipse((px - r, py - r, px + r, py + r), fill=colour)
        return
    draw.line(points, fill=colour, width=w, joint="curve")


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
    s = _scale(m, scale)
    px, py = cell_centre_px(m, cell, s)
    r = max(1.0, 0.4 * s)
    box = (px - r, py - r, px + r, py + r)
    line = max(1, s // 6)
    if shape == "circle":
        draw.ellipse(box, fill=colour)
    elif shape == "square":
        draw.rectangle(box, outline=colour, width=line)
    else:
        draw.line((box[0], box[1], box[2], box[3]), fill=colour, width=line)
        draw.line((box[0], box[3], box[2], box[1]), fill=colour, width=line)


def save_png(img: Image.Image, path: Path) -> None:
    """Write a PNG atomically (tamodel.files): never half a picture a report links to."""
    write_atomic(path, lambda out: img.save(out, format="PNG"), "picture")
