"""The GIF of a run: robots, headings, trails, lanes and scan records over time.

One frame per 1000/fps*speedup ms of model time (wider if that exceeds max_frames),
each shown 1000/fps ms; the last frame, at the end of the run with the violation
marked as in the PNG, is held 2 s. Every frame reads its moment from the typed
trace view (mode, lane, scan record) and the motion (position, heading).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from PIL import Image

from tamodel.files import write_atomic
from tamodel.motion import Contact, Motion, contact
from tamodel.pictures import (
    CAPTION_BG_RGB,
    CONTACT_RGB,
    GREY,
    INFLATED_RGB,
    NEWLINE,
    OK_RGB,
    OUTLINE_RGB,
    RGB,
    ROBOT_COLOURS,
    TEXT_RGB,
    WHITE,
    Caption,
    Pen,
    auto_scale,
    blend,
    draw_caption,
    draw_starts_and_goals,
    font,
    robot_colour,
)
from tamodel.pictures import caption_height as measure
from tamodel.run_report import fmt_ms, outcome_text
from tamodel.system import RobotSystem
from tamodel.trace import Trace
from tamodel.trace_pictures.scene import (
    INSET_FRAME_RGB,
    Scene,
    contact_labels,
    draw_inset,
    ring,
    scene,
    widths,
)
from tamodel.trace_view import Cross, TraceView, Turn, Wait

HOLD_MS = 2000  # how long the GIF shows its last frame
TRAIL_SHARE = 0.45  # trails and lanes: the robot colour this much over white
MODE_LEGEND = "R ready  M moving  W waiting  B backing off  D done  S stuck"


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


def _caption(view: TraceView, t: float) -> list[Caption]:
    modes = [Caption("disc", f"{track.id} {track.segment_at(t).mode[:1]}", robot_colour(k))
             for k, track in enumerate(view.tracks)]
    slot = int(font().getlength(f"t = {fmt_ms(view.end_ms)}8.8 ms")) + 16
    outcome = f"outcome: {outcome_text(view)}"
    return [Caption("", f"t = {fmt_ms(t)} ms", TEXT_RGB, slot), *modes,
            Caption("", MODE_LEGEND, GREY), NEWLINE,
            Caption("small-square", "scan record: where a robot last saw the others", GREY),
            Caption("", "dots: lane of its move", GREY),
            Caption("square", "start", GREY), Caption("cross", "goal", GREY), NEWLINE,
            Caption("ring" if view.collision else "", outcome,
                    CONTACT_RGB if view.violations else OK_RGB)]


def _draw_lanes(pen: Pen, sc: Scene, view: TraceView, t: float) -> None:
    """Each moving or waiting robot's lane as small dots in a light shade of its colour."""
    radius = max(1.0, 0.12 * sc.scale)
    for k, track in enumerate(view.tracks):
        s = track.segment_at(t)
        if isinstance(s, Cross | Turn | Wait):
            shade = blend(robot_colour(k), WHITE, TRAIL_SHARE)
            for cell in s.lane:
                pen.disc(cell, radius, shade, None)


def _draw_records(pen: Pen, sc: Scene, view: TraceView, t: float) -> None:
    """Robot k's record of each other robot: a hollow square in k's colour, nested by k."""
    for k, track in enumerate(view.tracks):
        half = sc.scale * (0.2 + 0.07 * (k % 5))
        for j, cell in enumerate(track.record_at(t)):
            if j != k and cell is not None:
                pen.square(cell, half, robot_colour(k))


def _frame(sc: Scene, motion: Motion, t: float, hit: Contact | None) -> Image.Image:
    """One frame at model time t; the contact (ring and inset) only on the last one."""
    view = motion.view
    img = sc.background.copy()
    pen = sc.pen(img)
    draw_caption(pen.draw, _caption(view, t), img.width)
    for k, points in enumerate(motion.paths(t)):
        pen.path(points, blend(robot_colour(k), WHITE, TRAIL_SHARE), max(1, sc.line_width // 2))
    _draw_lanes(pen, sc, view, t)
    at = motion.positions(t)
    headings = motion.headings(t)
    labels = sc.labels(pen)
    for k in range(sc.system.n):
        pen.robot(at[k], sc.radii[k], robot_colour(k), headings[k])
        labels.reserve(at[k], sc.radii[k])
    _draw_records(pen, sc, view, t)
    pair = hit.pair if hit is not None and t >= hit.time else ()
    if hit is not None and pair:
        contact_labels(labels, sc, hit, ring(pen, sc, hit))
    for k, track in enumerate(view.tracks):
        mode = track.segment_at(t).mode
        if k not in pair:
            text = track.id if mode == "MOVING" else f"{track.id} {mode.lower()}"
            labels.add(at[k], text, robot_colour(k), sc.radii[k], force=True)
    labels.draw()
    if hit is not None and pair:
        draw_inset(img, sc, hit, motion)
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
        colours[blend(ink, WHITE, TRAIL_SHARE)] = None
        colours[blend(ink, WHITE, 0.35)] = None  # goal tolerance circles
    for ink in inks:  # anti-aliased text edges, on white and on the caption strip
        for paper in (WHITE, CAPTION_BG_RGB):
            for share in (0.33, 0.67):
                colours[blend(ink, paper, share)] = None
    flat = [v for c in list(colours)[:256] for v in c]
    pal = Image.new("P", (1, 1))
    pal.putpalette(flat + [0] * (768 - len(flat)))
    return pal


def run_gif(system: RobotSystem, trace: Trace, path: Path, fps: int = 10, speedup: float = 4.0,
            max_frames: int = 600) -> None:
    """The run as an animation: robots, headings, trails, lanes and scan records over time."""
    view = TraceView.of(trace, system.scenario.robots)
    motion = Motion(view)
    times = frame_times(view.end_ms, fps, speedup, max_frames)
    width = auto_scale(system.scenario.map) * system.scenario.map.width
    sc = scene(system, measure(_caption(view, view.end_ms), width))
    draw_starts_and_goals(sc.pen(sc.background), system.scenario.robots)
    palette = _palette(sc.background)
    hit = contact(motion, widths(system))
    frames = [_frame(sc, motion, t, hit if n == len(times) - 1 else None)
              .quantize(palette=palette, dither=Image.Dither.NONE)
              for n, t in enumerate(times)]
    durations = [round(1000 / fps)] * (len(frames) - 1) + [HOLD_MS]
    write_atomic(path, lambda out: frames[0].save(
        out, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0,
        optimize=True), "picture")
