"""Precomputed collision windows (DESIGN §7) against the real motions.

Every claim of tamodel.collision_windows is checked against an independent exact
brute force (the minimum of the convex squared distance over the real interval, in
Fractions, straight from the motion definitions), against dense sampling of the motions
(which can only under-detect), against the model's own exact segment test
(`exact_collision.collides_int`), and against hand-computed cases.
"""

from __future__ import annotations

import itertools
import random
from fractions import Fraction

import numpy as np
import pytest

from tamodel.collision_windows import (
    DIRECTIONS,
    crossing_deltas,
    crossing_hull,
    segments_apart,
    still_collides,
    still_hull,
    still_window,
)
from tamodel.engines.exact_collision import collides_int

# (0.2 m / 0.255 m)^2 as the model builds it (NoCollision.distance2) = 1600/2601.
D2 = (Fraction(repr(0.2)) / Fraction(repr(0.255))) ** 2
# d2 > 1 (collision distance over one cell), and two boundary values: with d2 = 1 a
# robot passing a diagonal neighbour only touches; with d2 = 1/2 a diagonal crossing past
# an orthogonal neighbour only touches (tangent): both must be "no collision".
D2S = (D2, Fraction(3, 2), Fraction(1), Fraction(1, 2), Fraction(64, 25))
OFFSETS: tuple[tuple[int, int], ...] = tuple((x, y) for x in range(-2, 3) for y in range(-2, 3))
TIMES = (170, 240, 255, 361, 1, 2)


# -- independent brute force --------------------------------------------------------------
def min_quadratic(r: tuple[int, int], w: tuple[int, int], lo: int, hi: int) -> tuple[int, int]:
    """Exact min over real tau in [lo, hi] of |r + w*tau|^2 (convex in tau), as (num, den).

    The nearest point is the vertex -r.w/|w|^2 clamped to [lo, hi]. The callers scale
    positions to integers first, so the work is integer and exact with no rational
    arithmetic (Fraction objects were four fifths of this file's time).
    """
    rx, ry = r
    wx, wy = w
    ww = wx * wx + wy * wy
    num = -(rx * wx + ry * wy)  # vertex = num / ww
    if ww == 0 or num <= lo * ww:
        px, py = rx + wx * lo, ry + wy * lo
        return px * px + py * py, 1
    if num >= hi * ww:
        px, py = rx + wx * hi, ry + wy * hi
        return px * px + py * py, 1
    px, py = rx * ww + wx * num, ry * ww + wy * num
    return px * px + py * py, ww * ww


def _below(m: tuple[int, int], scale: int, d2: Fraction) -> bool:
    """m[0] / (m[1] * scale^2) < d2, exactly."""
    return m[0] * d2.denominator < d2.numerator * m[1] * scale * scale


def still_below(u: tuple[int, int], t: int, e: tuple[int, int], c: int, d: int,
                d2: Fraction) -> bool:
    """min over tau in [c, d] of |u*tau/t - e|^2 < d2 (positions scaled by t)."""
    return _below(min_quadratic((-e[0] * t, -e[1] * t), u, c, d), t, d2)


def crossing_below(u: tuple[int, int], ta: int, v: tuple[int, int], tb: int,
                   e: tuple[int, int], delta: int, d2: Fraction) -> bool:
    """min over the overlap of |a(tau) - b(tau - delta)|^2 < d2, a(s) = u s/ta,
    b(s) = e + v s/tb."""
    lo, hi = max(0, delta), min(ta, tb + delta)
    assert lo <= hi
    # a - b = u tau/ta - e - v (tau - delta)/tb = r0 + w tau; times D = ta tb, integer
    big = ta * tb
    r = (v[0] * delta * ta - e[0] * big, v[1] * delta * ta - e[1] * big)
    w = (u[0] * tb - v[0] * ta, u[1] * tb - v[1] * ta)
    return _below(min_quadratic(r, w, lo, hi), big, d2)


def window_hits(win: tuple[int, int] | None, c: int, d: int) -> bool:
    return win is not None and c <= win[1] and d >= win[0]


def members(intervals: tuple[tuple[int, int], ...]) -> set[int]:
    return {x for lo, hi in intervals for x in range(lo, hi + 1)}


def well_formed(intervals: tuple[tuple[int, int], ...], ta: int, tb: int) -> None:
    for lo, hi in intervals:
        assert -tb <= lo <= hi <= ta
    for (_, h0), (l1, _) in itertools.pairwise(intervals):
        assert l1 > h0 + 1  # sorted, disjoint and merged


# -- still_window ---------------------------------------------------------------------------
def _still_candidates(t: int, win: tuple[int, int] | None, u: tuple[int, int],
                      e: tuple[int, int], d2: Fraction, rng: random.Random) -> list[int]:
    pts = {0, 1, t - 1, t, t // 2}
    if win is not None:
        for x in win:
            pts.update((x - 2, x - 1, x, x + 1, x + 2))
    # the real roots, found in floats independently of the module
    aa = u[0] ** 2 + u[1] ** 2
    bb = -2 * t * (u[0] * e[0] + u[1] * e[1])
    cc = t * t * (e[0] ** 2 + e[1] ** 2 - float(d2))
    disc = bb * bb - 4 * aa * cc
    if disc > 0:
        for r in ((-bb - disc**0.5) / (2 * aa), (-bb + disc**0.5) / (2 * aa)):
            pts.update(int(r) + k for k in (-1, 0, 1, 2))
    pts.update(rng.randint(0, t) for _ in range(4))
    return sorted(p for p in pts if 0 <= p <= t)


def test_still_window_against_exact_minimum_and_sampling() -> None:
    rng = random.Random(7)
    seen_windows = 0
    for u, e, t, d2 in itertools.product(DIRECTIONS, OFFSETS, TIMES, D2S):
        win = still_window(u, t, e, d2)
        # None exactly when nothing in [0, t] collides
        assert (win is None) == (not still_below(u, t, e, 0, t, d2)), (u, e, t, d2)
        if win is not None:
            seen_windows += 1
            assert 0 <= win[0] <= win[1] + 1 and win[1] <= t
        # every integer clock (c = c + delta): pointwise exact, all of [0, t]
        n, m = d2.numerator, d2.denominator
        for tau in range(t + 1):
            dist_t2 = (u[0] * tau - t * e[0]) ** 2 + (u[1] * tau - t * e[1]) ** 2
            assert window_hits(win, tau, tau) == (m * dist_t2 < n * t * t), (u, e, t, d2, tau)
        # delay windows [c, d] near the boundaries and at random
        pts = range(t + 1) if t <= 2 else _still_candidates(t, win, u, e, d2, rng)
        for c, d in itertools.combinations_with_replacement(pts, 2):
            assert window_hits(win, c, d) == still_below(u, t, e, c, d, d2), (u, e, t, d2, c, d)
        # dense exact sampling tau = k t / 2000: a colliding sample must be reported
        k = np.arange(2001, dtype=np.int64)
        dist2 = (u[0] * k - 2000 * e[0]) ** 2 + (u[1] * k - 2000 * e[1]) ** 2
        hit = np.nonzero(m * dist2 < n * 2000 * 2000)[0]
        if win is None:
            assert hit.size == 0
        else:
            floors, ceils = (hit * t) // 2000, -((-hit * t) // 2000)
            assert np.all(floors <= win[1]) and np.all(ceils >= win[0]), (u, e, t, d2)
    assert seen_windows > 500


def test_still_window_agrees_with_model_segment_test() -> None:
    """collides_int decides one delay segment exactly; positions are X/D."""
    rng = random.Random(11)
    for _ in range(4000):
        u = rng.choice(DIRECTIONS)
        e = (rng.randint(-2, 2), rng.randint(-2, 2))
        t = rng.choice((*TIMES, rng.randint(1, 500)))
        d2 = rng.choice(D2S)
        c = rng.randint(0, t)
        d = rng.choice((c, rng.randint(c, t), min(t, c + rng.randint(0, 5))))
        # a: u*c/t -> u*d/t (D = t); b stands at e (D = 1)
        exact = collides_int(u[0] * c, u[1] * c, e[0], e[1], u[0] * d, u[1] * d, e[0], e[1],
                              t, 1, d2.numerator, d2.denominator)
        assert window_hits(still_window(u, t, e, d2), c, d) == exact, (u, e, t, d2, c, d)


# -- crossing_deltas -----------------------------------------------------------------------
def check_crossing(u: tuple[int, int], ta: int, v: tuple[int, int], tb: int,
                   e: tuple[int, int], d2: Fraction) -> int:
    got = crossing_deltas(u, ta, v, tb, e, d2)
    well_formed(got, ta, tb)
    hit = members(got)
    for delta in range(-tb, ta + 1):
        assert (delta in hit) == crossing_below(u, ta, v, tb, e, delta, d2), (
            u, ta, v, tb, e, d2, delta)
    return len(got)


SMALL_T = ((1, 1), (1, 2), (2, 1), (2, 2), (3, 5))
LARGE_T = ((240, 240), (170, 255), (361, 240), (255, 361), (361, 361))


def test_crossing_deltas_small_times_exhaustive() -> None:
    most = 0
    for u, v, e, d2, (ta, tb) in itertools.product(DIRECTIONS, DIRECTIONS, OFFSETS,
                                                   D2S[:4], SMALL_T):
        most = max(most, check_crossing(u, ta, v, tb, e, d2))
    assert most >= 1


def test_crossing_deltas_large_times_against_exact_minimum() -> None:
    """Every Delta of [-tb, ta], for all direction pairs near a neighbour, and at random."""
    geoms = [(u, v, e) for u, v in itertools.product(DIRECTIONS, repeat=2)
             for e in ((1, 0), (1, 1), (0, 2), (2, -1))]
    rng = random.Random(3)
    geoms += [(rng.choice(DIRECTIONS), rng.choice(DIRECTIONS), rng.choice(OFFSETS))
              for _ in range(40)]
    for i, (u, v, e) in enumerate(geoms):
        ta, tb = LARGE_T[i % len(LARGE_T)]
        check_crossing(u, ta, v, tb, e, D2S[i % 2])


def test_crossing_deltas_never_miss_a_sampled_collision() -> None:
    """Dense float sampling of both motions, 401 clocks over each Delta's overlap; it can
    only under-detect (kept off the boundary by a small margin), so a colliding sample
    must be a reported Delta.

    Along one Delta's overlap the squared distance is convex in the clock, so the
    nearest of the 401 samples is one of the (at most four) around the real minimizer:
    those are the samples evaluated, with the same float formula as a full scan (which
    computed every sample of 4,800 geometries and was this file's slowest test).
    """
    most = 0
    n = 400
    for ta, tb, d2 in ((240, 240, D2), (170, 361, Fraction(3, 2)), (255, 361, D2)):
        deltas = np.arange(-tb, ta + 1)
        lo = np.maximum(0, deltas)
        hi = np.minimum(ta, tb + deltas)
        s = np.linspace(0.0, 1.0, n + 1)
        span = (hi - lo).astype(float)
        limit = float(d2) - 1e-9
        for u, v in itertools.product(DIRECTIONS, repeat=2):
            # a - b = p + q tau (tau a's clock), p = v Delta / tb, q = u/ta - v/tb
            qx, qy = u[0] / ta - v[0] / tb, u[1] / ta - v[1] / tb
            qq = qx * qx + qy * qy
            for e in OFFSETS:
                got = crossing_deltas(u, ta, v, tb, e, d2)
                well_formed(got, ta, tb)
                most = max(most, len(got))
                px, py = v[0] * deltas / tb - e[0], v[1] * deltas / tb - e[1]
                best = -(px * qx + py * qy) / qq if qq else lo.astype(float)
                k = np.divide((best - lo) * n, span, out=np.zeros_like(span), where=span > 0)
                k = np.clip(np.floor(k), 0, n).astype(np.int64)
                sampled = np.zeros(len(deltas), dtype=bool)
                for j in (-1, 0, 1, 2):
                    tau = lo + span * s[np.clip(k + j, 0, n)]  # a's clock at that sample
                    sig = tau - deltas  # b's clock
                    dx = u[0] * tau / ta - v[0] * sig / tb - e[0]
                    dy = u[1] * tau / ta - v[1] * sig / tb - e[1]
                    sampled |= dx * dx + dy * dy < limit
                assert set(deltas[sampled].tolist()) <= members(got), (u, ta, v, tb, e, d2)
    assert most == 1  # straight crossings give one interval (the colliding set is convex)


def test_crossing_deltas_agree_with_model_segment_test() -> None:
    rng = random.Random(5)
    for _ in range(300):
        u, v = rng.choice(DIRECTIONS), rng.choice(DIRECTIONS)
        e = rng.choice(OFFSETS)
        ta, tb = rng.randint(1, 400), rng.randint(1, 400)
        d2 = rng.choice(D2S)
        hit = members(crossing_deltas(u, ta, v, tb, e, d2))
        for delta in {-tb, ta, 0, *(rng.randint(-tb, ta) for _ in range(20))}:
            lo, hi = max(0, delta), min(ta, tb + delta)
            # a at u*tau/ta (D = ta); b at e + v*(tau - delta)/tb (D = tb)
            b0 = (e[0] * tb + v[0] * (lo - delta), e[1] * tb + v[1] * (lo - delta))
            b1 = (e[0] * tb + v[0] * (hi - delta), e[1] * tb + v[1] * (hi - delta))
            exact = collides_int(u[0] * lo, u[1] * lo, *b0, u[0] * hi, u[1] * hi, *b1,
                                  ta, tb, d2.numerator, d2.denominator)
            assert (delta in hit) == exact, (u, ta, v, tb, e, d2, delta)


def _symmetries() -> list[tuple[int, int, int, int]]:
    """The 8 symmetries of the grid as integer matrices (a, b, c, d): (x, y) -> (ax+by, cx+dy)."""
    out = []
    for a, b, c, d in itertools.product((-1, 0, 1), repeat=4):
        if abs(a * d - b * c) == 1 and a * b + c * d == 0 and a * a + c * c == 1:
            out.append((a, b, c, d))
    return out


def test_crossing_deltas_symmetries() -> None:
    """Grid symmetries leave the answer unchanged; swapping the robots negates Delta."""
    syms = _symmetries()
    assert len(syms) == 8
    rng = random.Random(13)
    for _ in range(150):
        u, v, e = rng.choice(DIRECTIONS), rng.choice(DIRECTIONS), rng.choice(OFFSETS)
        ta, tb = rng.choice(TIMES), rng.choice(TIMES)
        d2 = rng.choice(D2S)
        got = crossing_deltas(u, ta, v, tb, e, d2)
        for a, b, c, d in syms:
            def g(p: tuple[int, int], a: int = a, b: int = b, c: int = c,
                  d: int = d) -> tuple[int, int]:
                return (a * p[0] + b * p[1], c * p[0] + d * p[1])
            assert crossing_deltas(g(u), ta, g(v), tb, g(e), d2) == got
            assert still_window(g(u), ta, g(e), d2) == still_window(u, ta, e, d2)
        swapped = crossing_deltas(v, tb, u, ta, (-e[0], -e[1]), d2)
        assert members(swapped) == {-x for x in members(got)}


# -- hand-computed cases ---------------------------------------------------------------------
@pytest.mark.parametrize("t", [1, 2, 170, 240, 255])
def test_head_on_in_a_corridor_collides_at_every_delta(t: int) -> None:
    # a: 0 -> 1, b: 1 -> 0, relative (2 tau - Delta)/t - 1. For Delta >= 0 the overlap
    # tau in [Delta, t] makes 2 tau - Delta run over [Delta, 2t - Delta], which holds t:
    # distance 0. For Delta < 0 it runs over [|Delta|, 2t - |Delta|]: again 0. Every
    # Delta in [-t, t] collides, the end points too (they meet in one cell).
    assert crossing_deltas((1, 0), t, (-1, 0), t, (1, 0), D2) == ((-t, t),)


def test_head_on_two_cells_apart() -> None:
    # a: 0 -> 1, b: 2 -> 1; distance |2 tau - Delta - 2t|/t is smallest at the end of the
    # overlap: |Delta|/t. d = 40/51, so |Delta| < 40t/51: t = 255 gives |Delta| < 200.
    assert crossing_deltas((1, 0), 255, (-1, 0), 255, (2, 0), D2) == ((-199, 199),)
    # t = 240: 40*240/51 = 188.2
    assert crossing_deltas((1, 0), 240, (-1, 0), 240, (2, 0), D2) == ((-188, 188),)


def test_rear_end_same_speed_is_constant_distance() -> None:
    # a follows b one cell behind at the same speed: the relative position is
    # (Delta/t - 1, 0) while both cross; |.| < 40/51 iff Delta > 11t/51 (t = 255: 55).
    assert crossing_deltas((1, 0), 255, (1, 0), 255, (1, 0), D2) == ((56, 255),)


def test_diagonal_pass_by_a_standing_robot() -> None:
    # a crosses (0,0) -> (1,1) in 361 ms past b at (1,0): with s = tau/361,
    # (s-1)^2 + s^2 < 1600/2601 <=> s in 1/2 -+ sqrt(599)/102 = (0.26005, 0.73995),
    # tau in (93.88, 267.12): LO = 94, HI = 267.
    assert still_window((1, 1), 361, (1, 0), D2) == (94, 267)
    assert window_hits((94, 267), 0, 94) and not window_hits((94, 267), 0, 93)
    assert window_hits((94, 267), 267, 361) and not window_hits((94, 267), 268, 361)
    # the same pass, d2 = 1/2: the closest approach is exactly 1/sqrt(2), not closer
    assert still_window((1, 1), 361, (1, 0), Fraction(1, 2)) is None
    # an orthogonal crossing past a diagonal neighbour of its target: nearest 1 cell
    assert still_window((1, 0), 240, (1, 1), D2) is None
    assert still_window((1, 0), 240, (1, 1), Fraction(1)) is None
    # d2 = 3/2 > 1: (1-s)^2 + 1 < 3/2 <=> s > 1 - 1/sqrt(2) = 0.29289: tau > 70.29,
    # and the colliding set is closed at t = 240
    assert still_window((1, 0), 240, (1, 1), Fraction(3, 2)) == (71, 240)


def test_window_between_two_integers() -> None:
    # a crosses (0,0) -> (1,0) in 1 ms past b at (1,1) with d2 = 3/2: tau in (0.29, 1]:
    # LO = 1 = HI.
    assert still_window((1, 0), 1, (1, 1), Fraction(3, 2)) == (1, 1)
    # a: (0,0) -> (1,1) in 2 ms past b at (1,0), d2 = 1/2 + 1/100: the colliding clocks
    # are 1 -+ sqrt(1/50) = (0.86, 1.14): the integer 1 is inside.
    assert still_window((1, 1), 2, (1, 0), Fraction(51, 100)) == (1, 1)
    # in 3 ms: 3/2 -+ 3/2*sqrt(1/50)= (1.29, 1.71), no integer: LO = HI + 1
    win = still_window((1, 1), 3, (1, 0), Fraction(51, 100))
    assert win == (2, 1)
    assert window_hits(win, 1, 2) and not window_hits(win, 1, 1)
    assert not window_hits(win, 2, 3) and not window_hits(win, 0, 1)


def test_moving_apart_never_collides() -> None:
    # b two diagonal cells away, each moving away from the other: distance >= 2 sqrt(2)
    for ta, tb in ((361, 361), (1, 361), (240, 2)):
        for d2 in D2S:
            assert crossing_deltas((-1, -1), ta, (1, 1), tb, (2, 2), d2) == ()
    assert still_window((-1, -1), 361, (2, 2), Fraction(64, 25)) is None


def test_still_collides() -> None:
    assert still_collides((0, 0), D2) and not still_collides((1, 0), D2)
    assert not still_collides((1, 0), Fraction(1)) and still_collides((1, 0), Fraction(3, 2))
    assert still_collides((1, 1), Fraction(64, 25)) and not still_collides((1, 1), Fraction(2))
    assert not still_collides((0, 0), 0)


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError):
        still_window((0, 0), 240, (1, 0), D2)
    with pytest.raises(ValueError):
        still_window((2, 0), 240, (1, 0), D2)
    with pytest.raises(ValueError):
        crossing_deltas((1, 0), 0, (1, 0), 240, (1, 0), D2)
    with pytest.raises(ValueError):
        still_collides((1, 0), Fraction(-1))


def test_cached() -> None:
    """A second call with the same geometry is the cached result, the first computes it
    afresh (the uncached function gives the same deltas). Speed itself is not asserted:
    a wall-clock bound fails on a loaded machine; docs/performance.md measures it."""
    raw = crossing_deltas.__wrapped__
    crossing_deltas.cache_clear()
    for args in (((1, 0), 240, (-1, 0), 240, (1, 0), D2),
                 ((1, 1), 400, (-1, 1), 400, (2, 0), Fraction(3, 2))):
        assert crossing_deltas(*args) == raw(*args)
    assert crossing_deltas.cache_info().misses == 2
    args = ((0, 1), 255, (1, 0), 255, (-1, 1), D2)
    first = crossing_deltas(*args)
    assert crossing_deltas(*args) is first
    assert crossing_deltas.cache_info().hits == 1


# -- hulls over duration ranges (jitter) ---------------------------------------------------
def test_crossing_hull_is_the_exact_hull_of_every_window_in_the_box() -> None:
    """The two-corner hull against all (ta, tb) of random boxes: it holds every window,
    it is tight (the corners' windows are attained), it is None exactly when no duration
    pair collides, and a one-duration box gives the window itself."""
    rng = random.Random(7)
    seen_tight = seen_empty = 0
    for _ in range(700):
        u, v = rng.choice(DIRECTIONS), rng.choice(DIRECTIONS)
        e = (rng.randint(-3, 3), rng.randint(-3, 3))
        d2 = rng.choice(D2S)
        ta0, tb0 = rng.randint(1, 90), rng.randint(1, 90)
        ta1, tb1 = ta0 + rng.randint(0, 6), tb0 + rng.randint(0, 6)
        windows = [w for ta in range(ta0, ta1 + 1) for tb in range(tb0, tb1 + 1)
                   for w in crossing_deltas(u, ta, v, tb, e, d2)]
        hull = crossing_hull(u, ta0, ta1, v, tb0, tb1, e, d2)
        if not windows:
            assert hull is None, (u, v, e, d2, ta0, ta1, tb0, tb1, hull)
            seen_empty += 1
            continue
        assert hull == (min(w[0] for w in windows), max(w[1] for w in windows))
        seen_tight += 1
        one = crossing_deltas(u, ta0, v, tb0, e, d2)
        assert crossing_hull(u, ta0, ta0, v, tb0, tb0, e, d2) == \
            ((one[0][0], one[-1][1]) if one else None)
    assert seen_tight > 100 and seen_empty > 100


def test_segments_apart_against_sampling() -> None:
    """`segments_apart` says no crossing pair along two segments collides: then no
    window exists even for long crossings; when it says they come close, some do."""
    rng = random.Random(9)
    cases = list(itertools.product(DIRECTIONS, DIRECTIONS, OFFSETS, D2S))
    for u, v, e, d2 in rng.sample(cases, 800):
        apart = segments_apart(u, v, e, d2)
        long_window = crossing_deltas(u, 400, v, 400, e, d2)
        assert apart == (not long_window), (u, v, e, d2)


def test_still_hull_is_the_hull_of_the_still_windows() -> None:
    rng = random.Random(8)
    for _ in range(1500):
        u, e, d2 = rng.choice(DIRECTIONS), rng.choice(OFFSETS), rng.choice(D2S)
        t0 = rng.randint(1, 300)
        t1 = t0 + rng.randint(0, 12)
        ws = [still_window(u, t, e, d2) for t in range(t0, t1 + 1)]
        hull = still_hull(u, t0, t1, e, d2)
        if ws[0] is None:
            assert hull is None and all(w is None for w in ws)
        else:
            assert all(w is not None for w in ws)
            assert hull == (min(w[0] for w in ws if w), max(w[1] for w in ws if w))
