"""Where every robot is, and which way it faces, at any model time: motion from the trace view.

The model moves a robot on a straight line at constant speed while it crosses (from
its cell at the crossing's start to the next cell at its end) and keeps it in its
cell otherwise, so a robot's position at any instant follows exactly from its
segments in the typed trace view (tamodel.trace_view). A turn is a rotation in place
at the constant turn rate, so the heading during a turn is interpolated the same way;
the model itself switches `head` at the turn's end, and the two agree at every
segment boundary. A run that stops at a collision ends inside a crossing: the
crossing's own end time (from the trace) carries the motion to the contact.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from tamodel.trace_view import Cross, Segment, Stand, TraceView, Turn, Wait

Point = tuple[float, float]


def _ends(s: Segment) -> tuple[Point, Point, float, float]:
    """Start and end position (cells) and heading (degrees, 0 = east, counter-clockwise)."""
    if isinstance(s, Cross):
        a = (float(s.start[0]), float(s.start[1]))
        return a, (float(s.end[0]), float(s.end[1])), 45.0 * s.heading, 45.0 * s.heading
    here = (float(s.cell[0]), float(s.cell[1]))
    if isinstance(s, Turn):
        h0 = 45.0 * s.heading_from
        return here, here, h0, h0 + 45.0 * s.steps
    return here, here, 45.0 * s.heading, 45.0 * s.heading


class Motion:
    """Exact positions and headings of every robot of a trace view, at any model time."""

    def __init__(self, view: TraceView) -> None:
        self.view = view
        self._starts = [[s.t0 for s in t.segments] for t in view.tracks]
        self._ends = [[_ends(s) for s in t.segments] for t in view.tracks]

    @property
    def n(self) -> int:
        return len(self.view.tracks)

    def _share(self, k: int, t: float) -> tuple[int, float]:
        """Robot k's segment at t and how far through it t is (0 at t0 .. 1 at t1)."""
        i = max(0, bisect.bisect_right(self._starts[k], t) - 1)
        s = self.view.tracks[k].segments[i]
        if s.t1 <= s.t0 or isinstance(s, Stand | Wait):
            return i, 0.0
        return i, min(1.0, max(0.0, (t - s.t0) / (s.t1 - s.t0)))

    def position(self, k: int, t: float) -> Point:
        """Robot k's centre at model time t (ms), in cells (cell centres are integers)."""
        i, f = self._share(k, t)
        (x0, y0), (x1, y1), _, _ = self._ends[k][i]
        return (x0 + (x1 - x0) * f, y0 + (y1 - y0) * f)

    def heading(self, k: int, t: float) -> float:
        """Robot k's heading at t, degrees in [0, 360): 0 = east, 90 = north."""
        i, f = self._share(k, t)
        _, _, h0, h1 = self._ends[k][i]
        return (h0 + (h1 - h0) * f) % 360.0

    def positions(self, t: float) -> npt.NDArray[np.float64]:
        """Every robot's position at t, [robot, xy] in cells."""
        return np.array([self.position(k, t) for k in range(self.n)], dtype=np.float64).reshape(
            self.n, 2)

    def headings(self, t: float) -> list[float]:
        return [self.heading(k, t) for k in range(self.n)]

    def path(self, k: int, t: float) -> list[Point]:
        """Robot k's travelled polyline from its start to where it is at t."""
        track = self.view.tracks[k].segments
        points = [self._ends[k][0][0]]
        for i, s in enumerate(track):
            if s.t0 > t:
                break
            if isinstance(s, Cross) and s.t1 <= t:
                points.append(self._ends[k][i][1])
        points.append(self.position(k, t))
        return points

    def paths(self, t: float) -> list[list[Point]]:
        return [self.path(k, t) for k in range(self.n)]

    def samples(self) -> npt.NDArray[np.float64]:
        """Every robot's position at every recorded instant, [instant * robot, xy]."""
        return np.array([self.positions(t) for t in self.view.times] or [self.positions(0)],
                        dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class Contact:
    """The first collision of a run: when, which pair, where everyone is, where they touch."""

    time: float
    pair: tuple[int, int]
    positions: npt.NDArray[np.float64]  # every robot at the contact instant, [robot, xy]
    point: Point  # where the two discs touch (cells)


def contact(motion: Motion, widths: Sequence[float]) -> Contact | None:
    """The view's first collision, placed: the two discs (of these widths) touch on the line
    between their centres, each reaching its share of the distance."""
    v, pair = motion.view.collision, motion.view.collision_pair
    if v is None or pair is None or v.time_ms is None:
        return None
    at = motion.positions(v.time_ms)
    a, b = pair
    point = at[a] + (at[b] - at[a]) * (widths[a] / (widths[a] + widths[b]))
    return Contact(v.time_ms, pair, at, (float(point[0]), float(point[1])))


__all__ = ["Contact", "Motion", "Point", "contact"]
