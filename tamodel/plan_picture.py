"""`tamodel plan --png`: the map, the inflated cells and every robot's main route."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from PIL import Image, ImageDraw

from tamodel.gridmap import Cell, planning_blocked
from tamodel.pictures import (
    ROBOT_COLOURS,
    auto_scale,
    cell_centre_px,
    draw_route,
    map_image,
    mark_cell,
    save_png,
)
from tamodel.scenario import Scenario


def plan_png(sc: Scenario, routes: Mapping[str, Sequence[Cell]], path: Path) -> None:
    """Routes in each robot's colour; start = filled circle with the id, goal = square."""
    m = sc.map
    scale = auto_scale(m)
    blocked = planning_blocked(m, max(sc.inflation_m(r) for r in sc.robots))
    img = map_image(m, scale, blocked)
    draw = ImageDraw.Draw(img)
    for k, r in enumerate(sc.robots):
        colour = ROBOT_COLOURS[k % len(ROBOT_COLOURS)]
        cells = routes.get(r.id, [])
        draw_route(draw, m, cells, scale, colour)
        mark_cell(draw, m, r.start, scale, colour, "circle")
        mark_cell(draw, m, r.goal, scale, colour, "square")
        px, py = cell_centre_px(m, r.start, scale)
        draw.text((px + scale * 0.6, py - scale), r.id, fill=colour)
    caption = 22
    framed = Image.new("RGB", (img.width, img.height + caption), (245, 245, 245))
    framed.paste(img, (0, caption))
    ImageDraw.Draw(framed).text(
        (6, 5), f"{sc.name}: main routes (circle = start, square = goal, light red = inflated)",
        fill=(30, 30, 30))
    save_png(framed, path)
