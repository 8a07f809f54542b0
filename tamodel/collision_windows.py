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
    The colliding (tau, Delta) set is convex (an ellipse's inside, an affine image,
    cut by the convex overlap region), so the colliding Delta form one interval and the
    closest approach is a convex function of Delta: a binary search on its slope finds
    the closest Delta and two more find the interval's ends, ~40 exact tests instead of
    one per Delta (tests/test_collision_windows.py checks it against the full scan).
    """
    _check_move(u, ta)
    _check_move(v, tb)
    n, m = _ratio(d2)
    q = ta * tb
    wx, wy = tb * u[0] - ta * v[0], tb * u[1] - ta * v[1]
    ww = wx * wx + wy * wy
    lim = n * q * q  # collide iff m * |R|^2 < lim somewhere on the segment
    sx, sy = ta * v[0], ta * v[1]  # dP/dDelta
    cx, cy = -q * e[0], -q * e[1]  # P(0)

    def closest(delta: int) -> tuple[int, int]:
        """min |R|^2 over the overlap at this Delta (scaled by Q^2), exactly, as the
        integer fraction (numerator, denominator > 0): compared by cross-multiplying,
        3x faster than Fraction objects (the UPPAAL export asks 6,000 geometries)."""
        lo = delta if delta > 0 else 0
        hi = tb + delta if tb + delta < ta else ta
        px, py = cx + sx * delta, cy + sy * delta
        r0x, r0y = px + wx * lo, py + wy * lo
        if r0x * wx + r0y * wy >= 0:  # nearest point: the start of the overlap
            return r0x * r0x + r0y * r0y, 1
        r1x, r1y = px + wx * hi, py + wy * hi
        if r1x * wx + r1y * wy <= 0:  # nearest point: the end of the overlap
            return r1x * r1x + r1y * r1y, 1
        cross = px * wy - py * wx  # inside: distance of the line, |P x W| / |W|
        return cross * cross, ww

    def hit(delta: int) -> bool:
        num, den = closest(delta)
        return m * num < lim * den

    def not_closer(d1: int, d0: int) -> bool:  # closest(d1) >= closest(d0)
        (n1, m1), (n0, m0) = closest(d1), closest(d0)
        return n1 * m0 >= n0 * m1

    first, last = -tb, ta
    a, b = first, last  # the closest Delta: the first whose successor is not closer
    while a < b:
        mid = (a + b) // 2
        if not_closer(mid + 1, mid):
            b = mid
        else:
            a = mid + 1
    best = a
    if not hit(best):
        return ()
    a, b = first, best  # the first colliding Delta
    while a < b:
        mid = (a + b) // 2
        if hit(mid):
            b = mid
        else:
            a = mid + 1
    low = a
    a, b = best, last  # the last colliding Delta
    while a < b:
        mid = (a + b + 1) // 2
        if hit(mid):
            a = mid
        else:
            b = mid - 1
    return ((low, a),)


# -- hulls over duration ranges (jitter) ----------------------------------------------------
#
# With jitter a crossing lasts any integer duration of a range, and spelling out one window
# per pair of durations (101 x 101 at +-50 ms) does not fit in a formula. The hulls below
# bound the windows of a whole range by two windows each, exactly:
#
# A crossing robot at clock tau of a crossing of T ms is at the fraction alpha = tau / T of
# its move, so the positions at which two crossings collide, C = {(alpha, beta) in [0,1]^2 :
# |u*alpha - e - v*beta|^2 < d2}, do not depend on the durations; only the clock difference
# does: Delta = alpha*ta - beta*tb. So the window of (ta, tb) is the image of one fixed
# convex set C under a linear map. Its lower end min_C(alpha*ta - beta*tb) grows with ta
# (alpha >= 0) and falls with tb (beta >= 0), its upper end likewise: over a box of
# durations the lowest window end is at (ta0, tb1) and the highest at (ta1, tb0). A robot
# passing a standing one collides at the fixed fractions (alpha1, alpha2), so LO and HI of
# `still_window` both grow with the duration. (tests/test_collision_windows.py checks
# both against every duration pair of random boxes.)


def _corner(u: Vec, ta: int, v: Vec, tb: int, e: Vec, d2: Fraction | int, end: int
            ) -> int | None:
    """The lowest (end 0) or highest (end 1) integer Delta the window of (ta, tb) can
    bound: its own end, or, when that window holds no integer, a bound read on a finer
    clock (1/k ms, rounded outwards); None when even 1/64 ms shows nothing."""
    w = crossing_deltas(u, ta, v, tb, e, d2)
    if w:
        return w[0][0] if end == 0 else w[-1][1]
    for k in (2, 4, 8, 16, 32, 64):
        w = crossing_deltas(u, ta * k, v, tb * k, e, d2)
        if w:  # the real window's end lies within 1/k ms outside the finer integer one
            return -((1 - w[0][0]) // k) if end == 0 else (w[-1][1] + 1) // k
    return None


@cache
def segments_apart(u: Vec, v: Vec, e: Vec, d2: Fraction | int) -> bool:
    """No two points of the segments [0, u] and [e, e + v] are closer than the collision
    distance: crossings along them never collide, whatever their durations."""
    n, m = _ratio(d2)
    a0, a1, b0, b1 = (0, 0), u, e, (e[0] + v[0], e[1] + v[1])

    def side(p: Vec, q: Vec, r: Vec) -> int:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    s1, s2 = side(a0, a1, b0), side(a0, a1, b1)
    s3, s4 = side(b0, b1, a0), side(b0, b1, a1)
    if s1 * s2 < 0 and s3 * s4 < 0:  # proper crossing
        return False

    def d2_point_segment(p: Vec, q0: Vec, q1: Vec) -> tuple[int, int]:
        """|p - segment|^2 as the integer fraction (numerator, denominator > 0)."""
        dx, dy = q1[0] - q0[0], q1[1] - q0[1]
        num, den = (p[0] - q0[0]) * dx + (p[1] - q0[1]) * dy, dx * dx + dy * dy
        num = min(den, max(0, num))  # the nearest point at num/den along the segment
        cx, cy = den * (q0[0] - p[0]) + num * dx, den * (q0[1] - p[1]) + num * dy
        return cx * cx + cy * cy, den * den

    return all(m * num >= n * den for num, den in (
        d2_point_segment(a0, b0, b1), d2_point_segment(a1, b0, b1),
        d2_point_segment(b0, a0, a1), d2_point_segment(b1, a0, a1)))


@cache
def crossing_hull(u: Vec, ta0: int, ta1: int, v: Vec, tb0: int, tb1: int, e: Vec,
                  d2: Fraction | int) -> tuple[int, int] | None:
    """(LO, HI) holding every window of `crossing_deltas` for ta in [ta0, ta1] and tb in
    [tb0, tb1]; the window itself when both ranges are one duration. None: no pair of
    durations in the box collides. (A corner window too thin to see even at 1/64 ms
    gives the whole range of Delta on that side, which is sound.)"""
    if ta0 == ta1 and tb0 == tb1:
        w = crossing_deltas(u, ta0, v, tb0, e, d2)
        return (w[0][0], w[-1][1]) if w else None
    if segments_apart(u, v, e, d2):
        return None
    lo = _corner(u, ta0, v, tb1, e, d2, 0)
    hi = _corner(u, ta1, v, tb0, e, d2, 1)
    return (-tb1 if lo is None else lo, ta1 if hi is None else hi)


@cache
def still_hull(u: Vec, t0: int, t1: int, e: Vec, d2: Fraction | int
               ) -> tuple[int, int] | None:
    """(LO, HI) with: some duration t in [t0, t1] collides over clock [c, c+delta] (per
    `still_window`) only if c <= HI and c + delta >= LO. Exact for t0 == t1."""
    w0 = still_window(u, t0, e, d2)
    if w0 is None:  # whether the move passes close does not depend on its duration
        return None
    w1 = still_window(u, t1, e, d2)
    assert w1 is not None
    return w0[0], w1[1]
