"""The PNG of a run: the whole run in one still, at the moment it ends.

Paths travelled, starts and goals, where a robot waited, backed off or got stuck
(one pause mark per place, with how long), every robot at the end of the run, and
a collision's contact ringed and magnified in an inset.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tamodel.motion import Motion, Point, contact
from tamodel.pictures import (
    CONTACT_RGB,
    GREY,
    NEWLINE,
    OK_RGB,
    RGB,
    TEXT_RGB,
    Caption,
    Pen,
    auto_scale,
    draw_caption,
    draw_starts_and_goals,
    robot_colour,
    save_png,
)
from tamodel.pictures import caption_height as measure
from tamodel.run_report import fmt_ms, outcome_text
from tamodel.system import RobotSystem
from tamodel.trace import Trace
from tamodel.trace_pictures.scene import (
    Scene,
    contact_labels,
    draw_inset,
    inflated_legend,
    inset_zoom,
    ring,
    robot_legend,
    scene,
    widths,
)
from tamodel.trace_view import Cross, RobotTrack, TraceView

EPISODE_WORDS = {"WAITING": "wait", "BACKING": "back-off", "STUCK": "stuck"}


def episodes(track: RobotTrack) -> list[tuple[str, float, float, Point]]:
    """A robot's spells of waiting, backing off or being stuck: (mode, from, to ms, where).

    A spell is a run of segments in one of those modes; backing off includes the steps
    back, and is placed where it began.
    """
    out: list[tuple[str, float, float, Point]] = []
    for s in track.segments:
        if out and out[-1][0] == s.mode and out[-1][2] == s.t0:
            out[-1] = (s.mode, out[-1][1], s.t1, out[-1][3])
        elif s.mode in EPISODE_WORDS:
            cell = s.start if isinstance(s, Cross) else s.cell
            out.append((s.mode, s.t0, s.t1, (float(cell[0]), float(cell[1]))))
    return out


def _episode_marks(view: TraceView, k: int) -> list[tuple[Point, str]]:
    """Where robot k paused and a label: spells at one place join ("wait 560 ms, back-off ...")."""
    marks: list[tuple[Point, str]] = []
    last: Point | None = None
    for mode, t0, t1, where in episodes(view.tracks[k]):
        t1 = min(t1, view.end_ms)
        text = EPISODE_WORDS[mode] + (f" {fmt_ms(t1 - t0)} ms" if mode != "STUCK" else "")
        if marks and last is not None and math.dist(last, where) < 1e-6:
            head, _, at = marks[-1][1].rpartition(" @ ")
            marks[-1] = (where, f"{head}, {text} @ {at}")
        else:
            marks.append((where, f"{text} @ {fmt_ms(t0)} ms"))
        last = where
    return marks


def _draw_episodes(pen: Pen, sc: Scene, view: TraceView) -> list[tuple[Point, str, RGB]]:
    """A pause mark where a robot waited, backed off or got stuck; returns their labels."""
    out = []
    half = 0.45 * min(sc.scale, 24)
    for k in range(len(view.tracks)):
        for where, text in _episode_marks(view, k):
            pen.pause(where, half, robot_colour(k))
            out.append((where, text, robot_colour(k)))
    return out


def _caption(system: RobotSystem, view: TraceView) -> list[Caption]:
    title = (f"{system.scenario.name}: {view.engine} run, ends at "
             f"{fmt_ms(view.end_ms)} ms ({view.end})")
    outcome = Caption("", outcome_text(view), CONTACT_RGB if view.violations else OK_RGB)
    symbols = [Caption("line", "travelled path", GREY), Caption("square", "start", GREY),
               Caption("cross", "goal (circle: tolerance)", GREY),
               Caption("disc", "end position, tick = heading", GREY)]
    if any(episodes(t) for t in view.tracks):
        symbols.append(Caption("pause", "waited / backed off / stuck here", GREY))
    word = "contact (inset: magnified)" if inset_zoom(system) else "contact"
    ringed = [Caption("ring", word, CONTACT_RGB)] if view.collision is not None else []
    return [Caption("", title, TEXT_RGB), NEWLINE, outcome, NEWLINE, *robot_legend(system),
            NEWLINE, *symbols, inflated_legend(system), *ringed]


def run_png(system: RobotSystem, trace: Trace, path: Path) -> None:
    """The whole run in one picture: paths, starts, goals, end positions, the contact if any."""
    view = TraceView.of(trace, system.scenario.robots)
    motion = Motion(view)
    caption = _caption(system, view)
    width = auto_scale(system.scenario.map) * system.scenario.map.width
    sc = scene(system, measure(caption, width))
    img = sc.background.copy()
    pen = sc.pen(img)
    draw_caption(pen.draw, caption, img.width)
    draw_starts_and_goals(pen, system.scenario.robots)
    end = view.end_ms
    for k, points in enumerate(motion.paths(end)):
        pen.path(points, robot_colour(k), sc.line_width)
    pauses = _draw_episodes(pen, sc, view)
    hit = contact(motion, widths(system))
    final = motion.positions(end)
    headings = motion.headings(end)
    at_contact = hit is not None and bool(np.allclose(hit.positions, final))
    if hit is not None and not at_contact:
        for k in hit.pair:  # the run went on after the contact: show it separately
            pen.disc(hit.positions[k], sc.radii[k], None, robot_colour(k), width=2)
    labels = sc.labels(pen)
    for k in range(system.n):
        pen.robot(final[k], sc.radii[k], robot_colour(k), headings[k])
        labels.reserve(final[k], sc.radii[k])
    for where, _, _ in pauses:
        labels.reserve(where, 0.45 * min(sc.scale, 24))
    if hit is not None:
        clearance = ring(pen, sc, hit)
        if at_contact:
            contact_labels(labels, sc, hit, clearance)
    for k, r in enumerate(system.scenario.robots):
        if not (at_contact and hit is not None and k in hit.pair):
            labels.add(final[k], r.id, robot_colour(k), sc.radii[k], force=True)
    for where, text, colour in pauses:
        labels.add(where, text, colour, 0.45 * min(sc.scale, 24))
    labels.draw()
    if hit is not None:
        draw_inset(img, sc, hit, motion)
    save_png(img, path)
