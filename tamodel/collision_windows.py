"""Precomputed collision windows: no_collision as linear clock constraints (DESIGN §7).

The exact collision test of `tamodel.properties` / `SymbolicNetwork.collision` asks
whether the relative motion of two robots over one delay enters the disc of radius
collision distance. With symbolic clocks the end points of that motion are products of
clocks and speeds, and the test is a polynomial of degree 4 in the clocks: fine for
concrete states, hopeless for k-induction, Spacer or BMC with symbolic timing.

But whether two moves bring two robots too close depends only on the two moves (their
directions, durations and the integer offset between their cells) and on the difference
of their start times. This module computes that dependence once per geometry, in exact
integer arithmetic, as integer bounds; an engine then only compares clocks (or clock
differences) with integer constants, which is linear:

- `still_window`: a robot crossing past a robot that stands still. Over a delay in which
  the crossing robot's clock goes from c to c+delta, they collide iff
  c <= HI and c + delta >= LO.
- `crossing_deltas`: two robots crossing at once. Their clock difference is constant
  while both cross; they collide during the overlap iff that difference lies in one of
  the returned integer intervals.
- `still_collides`: two robots standing still (a constant test).

Geometry (DESIGN §4 Motion): a crossing robot moves from cell A0 to A0 + u, with
u in {-1,0,1}^2 minus (0,0), in T ms; with its mover clock tau in [0, T] its centre is at
A0 + u*tau/T. Turning is standing still. Positions are in cells, times in integer ms,
and two centres collide when their squared distance is strictly less than d2 (cells^2,
a Fraction). All results are exact: every comparison is between integers.

The functions are memoized (`functools.cache`, an unbounded `lru_cache`): engines call
them with the same few geometries thousands of times.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache
from math import isqrt

Vec = tuple[int, int]

DIRECTIONS: tuple[Vec, ...] = ((1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1),
                               (1, -1))


def _check_move(u: Vec, t: int) -> None:
    if tuple(u) not in DIRECTIONS:
        raise ValueError(f"direction must be a unit grid step in {DIRECTIONS}, got {u!r}")
    if not isinstance(t, int) or t < 1:
        raise ValueError(f"crossing time must be an integer >= 1 ms, got {t!r}")


def _ratio(d2: Fraction | int) -> tuple[int, int]:
    """(n, m) with d2 = n/m, m > 0."""
    q = Fraction(d2)
    if q < 0:
        raise ValueError(f"squared collision distance must be >= 0, got {d2!r}")
    return q.numerator, q.denominator


@cache
def still_collides(e: Vec, d2: Fraction | int) -> bool:
    """Two robots standing still at integer offset e collide: |e|^2 < d2."""
    n, m = _ratio(d2)
    return m * (e[0] * e[0] + e[1] * e[1]) < n


@cache
def still_window(u: Vec, t: int, e: Vec, d2: Fraction | int) -> tuple[int, int] | None:
    """Clock bounds (LO, HI) for a robot crossing past a robot standing still.

    Robot a crosses from the origin along u in t ms (centre u*tau/t at clock tau);
    robot b stands at the integer offset e. For all integers c, delta with
    0 <= c <= c + delta <= t:

        some real tau in [c, c+delta] has |u*tau/t - e|^2 < d2
            <=>  c <= HI and c + delta >= LO.

    None when no tau in [0, t] collides. The colliding clocks form the open interval
    (r1, r2) between the roots of a convex quadratic, cut to [0, t]; HI is the largest
    integer below r2 (at most t) and LO the smallest integer above r1 (at least 0). When
    (r1, r2) holds no integer, LO = HI + 1: only a delay that spans it collides.
    """
    _check_move(u, t)
    n, m = _ratio(d2)
    ux, uy = u
    ex, ey = e
    # m*t^2*(|u*tau/t - e|^2 - d2) = A tau^2 + B tau + C, integers, A > 0.
    a = m * (ux * ux + uy * uy)
    b = -2 * m * t * (ux * ex + uy * ey)
    c = t * t * (m * (ex * ex + ey * ey) - n)
    disc = b * b - 4 * a * c
    if disc <= 0:  # the quadratic is never negative
        return None
    a2 = 2 * a

    def below_r2(k: int) -> bool:  # k < r2 = (-B + sqrt(D)) / 2A
        s = a2 * k + b
        return s < 0 or s * s < disc

    def above_r1(k: int) -> bool:  # k > r1 = (-B - sqrt(D)) / 2A
        s = a2 * k + b
        return s > 0 or s * s < disc

    if not (below_r2(0) and above_r1(t)):  # (r1, r2) misses [0, t]
        return None
    root = isqrt(disc)
    hi = (root - b) // a2
    while below_r2(hi + 1):
        hi += 1
    while not below_r2(hi):
        hi -= 1
    lo = (-b - root) // a2
    while above_r1(lo - 1):
        lo -= 1
    while not above_r1(lo):
        lo += 1
    return max(lo, 0), min(hi, t)


@cache
def crossing_deltas(u: Vec, ta: int, v: Vec, tb: int, e: Vec,
                    d2: Fraction | int) -> tuple[tuple[int, int], ...]:
    """Clock differences at which two crossing robots collide, as integer intervals.

    Robot a crosses from the origin along u in ta ms; robot b crosses from the integer
    offset e along v in tb ms. With Delta = (a's clock) - (b's clock), constant while
    both cross, they cross at once exactly for integer Delta in [-tb, ta], during a's
    clock tau in [max(0, Delta), min(ta, tb + Delta)] (b's clock tau - Delta). Returns
    the integers Delta for which some real tau of that overlap has squared distance
    < d2, as sorted, disjoint, merged closed intervals ((lo, hi), ...); () for none.

    Scaled by Q = ta*tb the relative position a - b is the integer vector
    P(Delta) + W*tau with W = tb*u - ta*v and P(Delta) = ta*v*Delta - Q*e, linear in
    tau over the overlap; each Delta is one closest-point-of-segment test in integers.
    (The colliding (tau, Delta) set is convex, so the result is one interval in
    practice, but nothing here relies on it.)
    """
    _check_move(u, ta)
    _check_move(v, tb)
    n, m = _ratio(d2)
    q = ta * tb
    wx, wy = tb * u[0] - ta * v[0], tb * u[1] - ta * v[1]
    ww = wx * wx + wy * wy
    lim = n * q * q  # collide iff m * |R|^2 < lim somewhere on the segment
    lim_ww = lim * ww
    sx, sy = ta * v[0], ta * v[1]  # dP/dDelta
    cx, cy = -q * e[0], -q * e[1]  # P(0)
    out: list[tuple[int, int]] = []
    start: int | None = None
    for delta in range(-tb, ta + 1):
        lo = delta if delta > 0 else 0
        hi = tb + delta if tb + delta < ta else ta
        px, py = cx + sx * delta, cy + sy * delta
        r0x, r0y = px + wx * lo, py + wy * lo
        if r0x * wx + r0y * wy >= 0:  # nearest point: the start of the overlap
            hit = m * (r0x * r0x + r0y * r0y) < lim
        else:
            r1x, r1y = px + wx * hi, py + wy * hi
            if r1x * wx + r1y * wy <= 0:  # nearest point: the end of the overlap
                hit = m * (r1x * r1x + r1y * r1y) < lim
            else:  # inside: distance of the line, |P x W| / |W|
                cross = px * wy - py * wx
                hit = m * cross * cross < lim_ww
        if hit:
            if start is None:
                start = delta
        elif start is not None:
            out.append((start, delta - 1))
            start = None
    if start is not None:
        out.append((start, ta))
    return tuple(out)
