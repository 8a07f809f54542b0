"""no_collision in Z3 by the exact segment test (`--engine z3`'s default encoding).

Between two events every robot moves on a straight line at constant speed, so over one
delay the relative motion of two robots is one segment; whether it enters the disc of
the collision distance is a polynomial test in the positions (degree 4 in the clocks
once they are symbolic). Exact and fast where the step is concrete; for symbolic
timing the linear windows (tamodel.engines.linear_collision) are the encoding to use.
`apart` is the cheap filter both share: boxes of the possible cells far apart.
"""

from __future__ import annotations

from functools import partial

from tamodel.engines.symbolic import SymbolicNetwork, SymState
from tamodel.engines.values import Val, ite, lor


class ExactCollision:
    """Collision terms over one delay, from the states at its two ends."""

    def __init__(self, sn: SymbolicNetwork) -> None:
        self.sn = sn
        self.position = [b.position() for b in sn.bodies]

    def point(self, s: SymState, k: int) -> tuple[Val, Val, Val]:
        x, y, d = self.position[k]
        ev = self.sn.eval
        return ev(x, s, {}), ev(y, s, {}), ev(d, s, {})

    def pair(self, a_state: SymState, b_state: SymState, a: int, b: int) -> Val:
        """Robots a and b come closer than the collision distance between the two states.

        Positions are X/D with D constant over the delay; with Q = Da*Db the relative
        positions at the two ends are integer vectors R0, R1 over Q, and the segment
        R0 -> R1 enters the disc |r| < d iff (cases on where the nearest point lies)
        m*|R|^2 < n*Q^2 for an end point, or m*(R0 x W)^2 < n*Q^2*|W|^2 inside.
        """
        d2 = self.sn.distance2[a][b]
        if apart(self.sn, a_state, a, b):
            return 0
        n, m = d2.numerator, d2.denominator
        alg = self.sn.alg
        xa0, ya0, da = self.point(a_state, a)
        xb0, yb0, db = self.point(a_state, b)
        xa1, ya1, _ = self.point(b_state, a)
        xb1, yb1, _ = self.point(b_state, b)
        if all(isinstance(x, int) for x in (xa0, ya0, da, xb0, yb0, db, xa1, ya1, xb1, yb1)):
            return int(collides_int(xa0, ya0, xb0, yb0, xa1, ya1, xb1, yb1,
                                     da, db, n, m))
        q = alg.arith("*", da, db)
        r0x = alg.arith("-", alg.arith("*", xa0, db), alg.arith("*", xb0, da))
        r0y = alg.arith("-", alg.arith("*", ya0, db), alg.arith("*", yb0, da))
        r1x = alg.arith("-", alg.arith("*", xa1, db), alg.arith("*", xb1, da))
        r1y = alg.arith("-", alg.arith("*", ya1, db), alg.arith("*", yb1, da))
        wx, wy = alg.arith("-", r1x, r0x), alg.arith("-", r1y, r0y)
        lim = alg.arith("*", n, alg.arith("*", q, q))

        def norm2(x: Val, y: Val) -> Val:
            return alg.arith("+", alg.arith("*", x, x), alg.arith("*", y, y))

        dot0 = alg.arith("+", alg.arith("*", r0x, wx), alg.arith("*", r0y, wy))
        dot1 = alg.arith("+", alg.arith("*", r1x, wx), alg.arith("*", r1y, wy))
        cross = alg.arith("-", alg.arith("*", r0x, wy), alg.arith("*", r0y, wx))
        at0 = alg.compare("<", alg.arith("*", m, norm2(r0x, r0y)), lim)
        at1 = alg.compare("<", alg.arith("*", m, norm2(r1x, r1y)), lim)
        inside = alg.compare("<", alg.arith("*", m, alg.arith("*", cross, cross)),
                         alg.arith("*", lim, norm2(wx, wy)))
        return ite(alg.compare(">=", dot0, 0), at0, ite(alg.compare("<=", dot1, 0), at1, inside))

    def any(self, start: SymState, end: SymState) -> Val:
        """Some pair collides over the delay from `start` to `end`."""
        out: Val = 0
        for a in range(self.sn.n):
            for b in range(a + 1, self.sn.n):
                out = lor(out, partial(self.pair, start, end, a, b))
        return out


def collides_int(xa0: int, ya0: int, xb0: int, yb0: int, xa1: int, ya1: int, xb1: int,
                  yb1: int, da: int, db: int, n: int, m: int) -> bool:
    """Exact integer version of ExactCollision.pair for concrete positions."""
    q = da * db
    r0x, r0y = xa0 * db - xb0 * da, ya0 * db - yb0 * da
    r1x, r1y = xa1 * db - xb1 * da, ya1 * db - yb1 * da
    wx, wy = r1x - r0x, r1y - r0y
    lim = n * q * q
    if r0x * wx + r0y * wy >= 0:
        return m * (r0x * r0x + r0y * r0y) < lim
    if r1x * wx + r1y * wy <= 0:
        return m * (r1x * r1x + r1y * r1y) < lim
    cross = r0x * wy - r0y * wx
    return m * cross * cross < lim * (wx * wx + wy * wy)


def apart(sn: SymbolicNetwork, s: SymState, a: int, b: int) -> bool:
    """Robots a and b are too far apart to collide before their next event.

    Over a delay a robot stays in the box of its `from` and `to` cells (it crosses
    between them, or stands at `from`), and those cells do not change; when the
    boxes spanned by every possible value are at least the collision distance
    apart, the exact test (nonlinear once clocks and durations are symbolic) is
    not needed. Measured on thesis-nonworking-noisy: the first step's collision
    query, over ten pairs far apart at the start, got no answer from Z3 in 60 s.
    """
    boxes = []
    for k in (a, b):
        box = []
        body = sn.bodies[k]
        for ends in zip(body.source, body.target, strict=True):
            vals: set[int] = set()
            for var in ends:
                got = sn.sets.values(sn.eval(var, s, {}))
                if got is None:
                    return False
                vals |= got
            box.append((min(vals), max(vals)))
        boxes.append(box)
    gaps = [max(0, lb - ha, la - hb) for (la, ha), (lb, hb) in zip(*boxes, strict=True)]
    return bool(sum(g * g for g in gaps) >= sn.distance2[a][b])
