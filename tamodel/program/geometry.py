"""Footprints in metres: where a robot is during a motion, and when two footprints first touch.

A robot's footprint is its rectangle (length along the heading, width across), grown
by half its collision margin on every side. Between two events of the program every
robot does one thing: stands, turns in place at its turn rate, or drives straight at
constant speed, so its pose is an exact function of time (`Motion`).

Two rectangles overlap iff no separating axis exists among their four edge normals
(SAT). While both robots keep their yaw, the centre offset is linear in time, so every
axis gives an open interval of times and the first contact is the start of the
intersection of the four intervals: exact, no sampling. While one of them turns the
axes rotate; then the overlap is sampled every `TURN_SAMPLE_MS` and the first
overlapping sample bisected (a turning 0.2 m robot's corner moves under 1 mm per ms
at 360 deg/s, so a contact cannot hide between samples by more than that).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

TURN_SAMPLE_MS = 0.5
BISECT_STEPS = 40
EPS_MS = 1e-9


@dataclass(frozen=True)
class Motion:
    """A robot's pose over [t0, t1]: from (x0, y0, yaw0) to (x1, y1, yaw1), linear in time.

    Straight driving changes the position, turning the yaw, standing neither; `t1` is
    inf for standing with no end in sight (a DONE robot).
    """

    t0: float
    t1: float
    x0: float
    y0: float
    yaw0: float  # radians, 0 = east, counter-clockwise
    x1: float
    y1: float
    yaw1: float
    kind: str  # "stand" | "turn" | "cross" | "back"

    @staticmethod
    def stand(t0: float, x: float, y: float, yaw: float) -> Motion:
        return Motion(t0, math.inf, x, y, yaw, x, y, yaw, "stand")

    def share(self, t: float) -> float:
        """How far through the motion t is: 0 at t0, 1 at t1 (clamped)."""
        if not math.isfinite(self.t1) or self.t1 <= self.t0:
            return 0.0 if t < self.t1 else 1.0
        return min(1.0, max(0.0, (t - self.t0) / (self.t1 - self.t0)))

    def pose(self, t: float) -> tuple[float, float, float]:
        f = self.share(t)
        return (self.x0 + (self.x1 - self.x0) * f, self.y0 + (self.y1 - self.y0) * f,
                self.yaw0 + (self.yaw1 - self.yaw0) * f)

    def velocity(self) -> tuple[float, float]:
        """Metres per ms (0 for standing and turning)."""
        if not math.isfinite(self.t1) or self.t1 <= self.t0:
            return (0.0, 0.0)
        d = self.t1 - self.t0
        return ((self.x1 - self.x0) / d, (self.y1 - self.y0) / d)

    @property
    def turning(self) -> bool:
        return self.yaw1 != self.yaw0


def motion_at(motions: Sequence[Motion], t: float) -> Motion:
    """The motion holding at time t (the later one at a boundary between two)."""
    cur = motions[0]
    for m in motions:
        if m.t0 <= t + 1e-9:
            cur = m
        else:
            break
    return cur


@dataclass(frozen=True)
class Footprint:
    """Half length and half width of the collision rectangle (metres), margin included."""

    half_length: float
    half_width: float

    @property
    def radius(self) -> float:
        return math.hypot(self.half_length, self.half_width)


def _axes(yaw: float) -> tuple[tuple[float, float], tuple[float, float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c, s), (-s, c)


def _extent(n: tuple[float, float], yaw: float, fp: Footprint) -> float:
    """Half extent of a rectangle with this yaw along the unit axis n."""
    (ux, uy), (vx, vy) = _axes(yaw)
    return fp.half_length * abs(ux * n[0] + uy * n[1]) + fp.half_width * abs(vx * n[0] + vy * n[1])


def overlap(pa: tuple[float, float, float], fa: Footprint,
            pb: tuple[float, float, float], fb: Footprint) -> bool:
    """Whether the interiors of two rectangles (poses x, y, yaw) overlap (SAT)."""
    rx, ry = pb[0] - pa[0], pb[1] - pa[1]
    for n in (*_axes(pa[2]), *_axes(pb[2])):
        if abs(rx * n[0] + ry * n[1]) >= _extent(n, pa[2], fa) + _extent(n, pb[2], fb):
            return False
    return True


def _linear_contact(ma: Motion, fa: Footprint, mb: Motion, fb: Footprint,
                    ta: float, tb: float) -> float | None:
    """First time in [ta, tb] at which two non-turning rectangles overlap, exactly."""
    xa, ya, yawa = ma.pose(ta)
    xb, yb, yawb = mb.pose(ta)
    va, vb = ma.velocity(), mb.velocity()
    if ta >= ma.t1:
        va = (0.0, 0.0)
    if ta >= mb.t1:
        vb = (0.0, 0.0)
    rx, ry = xb - xa, yb - ya
    vx, vy = vb[0] - va[0], vb[1] - va[1]
    lo, hi = 0.0, tb - ta
    for n in (*_axes(yawa), *_axes(yawb)):
        e = _extent(n, yawa, fa) + _extent(n, yawb, fb)
        r0 = rx * n[0] + ry * n[1]
        vn = vx * n[0] + vy * n[1]
        if abs(vn) < 1e-15:
            if abs(r0) >= e:
                return None
            continue
        s1, s2 = (-e - r0) / vn, (e - r0) / vn
        if s1 > s2:
            s1, s2 = s2, s1
        lo, hi = max(lo, s1), min(hi, s2)
        if lo >= hi:
            return None
    return ta + lo


def _sampled_contact(ma: Motion, fa: Footprint, mb: Motion, fb: Footprint,
                     ta: float, tb: float) -> float | None:
    """First overlap in [ta, tb] while a robot turns: samples, then bisection."""
    def hit(t: float) -> bool:
        return overlap(ma.pose(t), fa, mb.pose(t), fb)

    steps = max(1, math.ceil((tb - ta) / TURN_SAMPLE_MS))
    prev = ta
    if hit(ta):
        return ta
    for k in range(1, steps + 1):
        t = ta + (tb - ta) * k / steps
        if hit(t):
            lo, hi = prev, t
            for _ in range(BISECT_STEPS):
                mid = (lo + hi) / 2
                if hit(mid):
                    hi = mid
                else:
                    lo = mid
            return hi
        prev = t
    return None


def _min_centre_distance(ma: Motion, mb: Motion, ta: float, tb: float) -> float:
    """Least distance of the two centres over [ta, tb] (each moves linearly there)."""
    xa, ya, _ = ma.pose(ta)
    xb, yb, _ = mb.pose(ta)
    xa1, ya1, _ = ma.pose(tb)
    xb1, yb1, _ = mb.pose(tb)
    rx, ry = xb - xa, yb - ya
    dx, dy = (xb1 - xa1) - rx, (yb1 - ya1) - ry
    dd = dx * dx + dy * dy
    s = 0.0 if dd < 1e-30 else min(1.0, max(0.0, -(rx * dx + ry * dy) / dd))
    return math.hypot(rx + dx * s, ry + dy * s)


def first_contact(ma: Motion, fa: Footprint, mb: Motion, fb: Footprint,
                  ta: float, tb: float) -> float | None:
    """First time in [ta, tb] at which the two footprints overlap, or None.

    [ta, tb] must lie inside one motion of each robot (the simulator calls it between
    consecutive events, where that holds by construction).
    """
    if tb < ta:
        return None
    if _min_centre_distance(ma, mb, ta, tb) >= fa.radius + fb.radius:
        return None
    if ma.turning or mb.turning:
        return _sampled_contact(ma, fa, mb, fb, ta, tb)
    return _linear_contact(ma, fa, mb, fb, ta, tb)


def centre_distance(pa: tuple[float, float, float], pb: tuple[float, float, float]) -> float:
    """Distance of two robots' centres (metres): what a report prints beside a contact."""
    return math.hypot(pb[0] - pa[0], pb[1] - pa[1])
