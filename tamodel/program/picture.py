"""Pictures of a program run: the travelled paths and the footprints (PNG), or the run as
an animation (GIF), drawn with the project's drawing kit (tamodel.pictures).

Robots are drawn as what the program collides with: their footprint rectangles at
their true yaw, not discs. A collision is a red ring around the contact.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from tamodel.files import write_atomic
from tamodel.pictures import (
    OUTLINE_RGB,
    Pen,
    auto_scale,
    draw_starts_and_goals,
    map_image,
    map_pen,
    robot_colour,
    save_png,
)
from tamodel.program.geometry import motion_at
from tamodel.program.sim import ProgramRun

GIF_FRAMES = 240
GIF_FRAME_MS = 80


def _cellf(run: ProgramRun, x: float, y: float) -> tuple[float, float]:
    m = run.scenario.map
    return ((x - m.origin[0]) / m.resolution - 0.5, (y - m.origin[1]) / m.resolution - 0.5)


def _footprint(pen: Pen, run: ProgramRun, k: int, t: float) -> None:
    spec = run.scenario.robots[k]
    x, y, yaw = motion_at(run.robots[k].motions, t).pose(t)
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = spec.length / 2, spec.width / 2
    corners = [(x + c * a - s * b, y + s * a + c * b)
               for a, b in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
    pts = [pen.px(_cellf(run, px, py)) for px, py in corners]
    pen.draw.polygon(pts, fill=robot_colour(k), outline=OUTLINE_RGB)
    nose = pen.px(_cellf(run, x + c * hl * 1.6, y + s * hl * 1.6))
    pen.draw.line([pen.px(_cellf(run, x, y)), nose], fill=OUTLINE_RGB, width=2)


def _paths(pen: Pen, run: ProgramRun, t: float) -> None:
    for k, r in enumerate(run.robots):
        points = [_cellf(run, r.motions[0].x0, r.motions[0].y0)]
        for m in r.motions:
            if m.t0 > t:
                break
            x, y, _ = m.pose(min(t, m.t1))
            points.append(_cellf(run, x, y))
        pen.path(points, robot_colour(k), max(1, round(pen.scale / 5)))


def _contact(pen: Pen, run: ProgramRun) -> None:
    c = run.collision
    if c is None:
        return
    (xa, ya, _), (xb, yb, _) = c.poses
    pen.disc(_cellf(run, (xa + xb) / 2, (ya + yb) / 2), pen.scale * 1.2, None, (220, 0, 0),
             width=max(2, round(pen.scale / 4)))


def _frame(run: ProgramRun, base: Image.Image, t: float) -> Image.Image:
    img = base.copy()
    pen = map_pen(ImageDraw.Draw(img), run.scenario.map, auto_scale(run.scenario.map))
    _paths(pen, run, t)
    for k in range(len(run.robots)):
        _footprint(pen, run, k, t)
    if run.collision is not None and t >= run.collision.time:
        _contact(pen, run)
    return img


def _base(run: ProgramRun) -> Image.Image:
    img = map_image(run.scenario.map).convert("RGB")
    pen = map_pen(ImageDraw.Draw(img), run.scenario.map, auto_scale(run.scenario.map))
    draw_starts_and_goals(pen, run.scenario.robots)
    return img


def run_png(run: ProgramRun, path: Path) -> None:
    """The run in one still: travelled paths, footprints where the run ended, the contact."""
    save_png(_frame(run, _base(run), run.end_ms), path)


def run_gif(run: ProgramRun, path: Path) -> None:
    """The run as an animation, at most GIF_FRAMES frames evenly over the run."""
    base = _base(run)
    times = np.linspace(0.0, run.end_ms, min(GIF_FRAMES, max(2, int(run.end_ms / 50) + 1)))
    frames = [_frame(run, base, float(t)).quantize(colors=64) for t in times]
    durations = [GIF_FRAME_MS] * (len(frames) - 1) + [2000]
    write_atomic(path, lambda out: frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0),
        "picture")
