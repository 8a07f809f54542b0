"""The properties of DESIGN §7, evaluated on concrete states and time intervals.

State properties (no_stuck, in_free_space) are model expressions checked in every
state. no_collision is exact in continuous time: between two events every robot
moves on a straight line at constant speed (or stands still), so over a delay the
relative motion of two robots is one segment, and whether it enters the disc of
radius collision distance is decided exactly in rational arithmetic. all_reach is
checked at the horizon; no_livelock by a repeated state (a lasso).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass
from fractions import Fraction
from math import isqrt

from tamodel.collision_windows import crossing_deltas, still_collides, still_window
from tamodel.model.compiled import CompiledNetwork, State
from tamodel.model.expr import And, Const, Var
from tamodel.model.model import BadState, Deadline, Model, NoCollision

Point = tuple[Fraction, Fraction]


@dataclass(frozen=True)
class Violation:
    property: str
    time_ms: int
    robots: tuple[str, ...]
    detail: str
    kind: str = ""
    cells: tuple[tuple[int, int], ...] = ()
    distance_m: float | None = None
    exact_time_ms: float | None = None

    def to_json(self) -> dict[str, object]:
        out: dict[str, object] = {
            "property": self.property,
            "time_ms": self.time_ms,
            "robots": list(self.robots),
            "detail": self.detail,
        }
        if self.kind:
            out["kind"] = self.kind
        if self.cells:
            out["cells"] = [list(c) for c in self.cells]
        if self.distance_m is not None:
            out["distance_m"] = round(self.distance_m, 4)
        if self.exact_time_ms is not None:
            out["exact_time_ms"] = round(self.exact_time_ms, 3)
        return out


def closest_approach(r0: Point, r1: Point) -> tuple[Fraction, Fraction]:
    """(u, squared distance) of the point of the segment r0 -> r1 nearest the origin."""
    wx, wy = r1[0] - r0[0], r1[1] - r0[1]
    ww = wx * wx + wy * wy
    if ww == 0:
        u = Fraction(0)
    else:
        u = min(Fraction(1), max(Fraction(0), -(r0[0] * wx + r0[1] * wy) / ww))
    px, py = r0[0] + u * wx, r0[1] + u * wy
    return u, px * px + py * py


def first_entry(r0: Point, r1: Point, d2: Fraction) -> float:
    """Smallest u in [0,1] where |r0 + u (r1 - r0)|^2 < d2 begins (float; for reports)."""
    wx, wy = float(r1[0] - r0[0]), float(r1[1] - r0[1])
    a = wx * wx + wy * wy
    b = 2 * (float(r0[0]) * wx + float(r0[1]) * wy)
    c = float(r0[0]) ** 2 + float(r0[1]) ** 2 - float(d2)
    if c < 0 or a == 0:
        return 0.0
    disc = max(0.0, b * b - 4 * a * c)
    return max(0.0, min(1.0, (-b - math.sqrt(disc)) / (2 * a)))


class PropertyChecker:
    """A model's properties compiled for concrete states (the interpreter and explicit engine).

    Collisions are decided in two stages. The integer windows of DESIGN §7
    (`tamodel.collision_windows`, memoized per geometry) say for a pair whether its
    two current motions can bring it within the collision distance at all: robots
    many cells apart, or standing, or passing outside the window, are answered by
    integer comparisons. Only a pair that a window flags gets the exact rational
    segment test, which also gives the contact time, distance and kind for the report.
    """

    def __init__(self, model: Model, cn: CompiledNetwork) -> None:
        self.model = model
        self.cn = cn
        self.ids = list(model.robot_ids)
        self.bad_states = [
            (p.name, [(c.robot, c.message, cn.function(c.bad), cn.function(c.cell[0]),
                       cn.function(c.cell[1])) for c in p.cases])
            for p in model.properties if isinstance(p, BadState)]
        goal = next(p for p in model.properties if isinstance(p, Deadline))
        self.done = [cn.function(g) for g in goal.goal]
        self.all_done = cn.function(And(*goal.goal))
        self.collisions = next(p for p in model.properties if isinstance(p, NoCollision))
        bodies = self.collisions.bodies
        self.pos = [tuple(cn.function(e) for e in b.position()) for b in bodies]
        self.crossing = [cn.function(b.crossing) for b in bodies]
        # per robot: the state slots of its source x, y, target x, y and crossing time
        self.slots = [tuple(cn.var_slot[v.name][0] + _const_index(v)
                            for v in (*b.source, *b.target, b.duration)) for b in bodies]
        self.clock = [cn.clock_index(b.clock) for b in bodies]
        self.d2 = self.collisions.distance2
        # beyond this many cells apart along an axis (plus one for two crossings) no
        # pair can touch: the windows' own reach
        self.reach = [[isqrt(int(d)) + 1 for d in row] for row in self.d2]
        self.res = self.collisions.resolution

    def position(self, s: State, k: int) -> Point:
        fx, fy, fd = self.pos[k]
        d = fd(s.v, s.c, s.loc)
        return Fraction(fx(s.v, s.c, s.loc), d), Fraction(fy(s.v, s.c, s.loc), d)

    def state_violations(self, s: State, names: Collection[str] | None = None) -> list[Violation]:
        """Bad states of s, robot by robot (in robot order, as reports list them)."""
        out = []
        cases = [(name, c) for name, cs in self.bad_states
                 if names is None or name in names for c in cs]
        order = {rid: j for j, rid in enumerate(self.ids)}
        cases.sort(key=lambda nc: order[nc[1][0]])
        for name, (rid, message, bad, cx, cy) in cases:
            if bad(s.v, s.c, s.loc):
                out.append(Violation(name, s.time, (rid,), message,
                                     cells=((cx(s.v, s.c, s.loc), cy(s.v, s.c, s.loc)),)))
        return out

    def _cell(self, s: State, k: int) -> tuple[int, int]:
        return (s.v[self.slots[k][0]], s.v[self.slots[k][1]])

    def may_collide(self, s: State, delay: int, a: int, b: int) -> bool:
        """The windows' answer: can a and b come too close in the delay after s?

        Exact for a standing pair and for a robot crossing past a standing one; for two
        crossing robots it answers for their whole overlap (the exact test then decides
        this delay), so it never misses a collision.
        """
        v = s.v
        sa, sb = self.slots[a], self.slots[b]
        e = (v[sb[0]] - v[sa[0]], v[sb[1]] - v[sa[1]])
        reach = self.reach[a][b]
        if abs(e[0]) > reach + 1 or abs(e[1]) > reach + 1:
            return False
        d2 = self.d2[a][b]
        cross_a = self.crossing[a](s.v, s.c, s.loc)
        cross_b = self.crossing[b](s.v, s.c, s.loc)
        if not cross_a and not cross_b:
            return still_collides(e, d2)
        if cross_a and cross_b:
            ua = (v[sa[2]] - v[sa[0]], v[sa[3]] - v[sa[1]])
            ub = (v[sb[2]] - v[sb[0]], v[sb[3]] - v[sb[1]])
            diff = s.c[self.clock[a]] - s.c[self.clock[b]]
            spans = crossing_deltas(ua, v[sa[4]], ub, v[sb[4]], e, d2)
            return any(lo <= diff <= hi for lo, hi in spans)
        mover, sm, offset = (a, sa, e) if cross_a else (b, sb, (-e[0], -e[1]))
        u = (v[sm[2]] - v[sm[0]], v[sm[3]] - v[sm[1]])
        w = still_window(u, v[sm[4]], offset, d2)
        c = s.c[self.clock[mover]]
        return w is not None and c <= w[1] and c + delay >= w[0]

    def collision(self, s: State, delay: int) -> Violation | None:
        """The first pair whose centres come closer than the collision distance in [t, t+delay]."""
        n = len(self.ids)
        flagged = [(a, b) for a in range(n) for b in range(a + 1, n)
                   if self.may_collide(s, delay, a, b)]
        if not flagged:
            return None
        end = self.cn.delay(s, delay)
        found: tuple[float, int, int, Fraction] | None = None
        for a, b in flagged:
            d2 = self.d2[a][b]
            pa0, pb0 = self.position(s, a), self.position(s, b)
            pa1, pb1 = self.position(end, a), self.position(end, b)
            r0 = (pa0[0] - pb0[0], pa0[1] - pb0[1])
            r1 = (pa1[0] - pb1[0], pa1[1] - pb1[1])
            _, dist2 = closest_approach(r0, r1)
            if dist2 < d2:
                u = first_entry(r0, r1, d2)
                if found is None or u < found[0]:
                    found = (u, a, b, dist2)
        if found is None:
            return None
        u, a, b, dist2 = found
        t_exact = s.time + u * delay
        return Violation(
            "no_collision",
            int(t_exact),
            (self.ids[a], self.ids[b]),
            f"{self.ids[a]} and {self.ids[b]} come {float(dist2) ** 0.5 * self.res:.3f} m apart "
            f"(limit {float(self.d2[a][b]) ** 0.5 * self.res:.3f} m)",
            kind=self.collision_kind(s, end, a, b),
            cells=(self._cell(s, a), self._cell(s, b)),
            distance_m=float(dist2) ** 0.5 * self.res,
            exact_time_ms=float(t_exact),
        )

    def collision_kind(self, s: State, end: State, a: int, b: int) -> str:
        """head-on, rear-end, side, crossing/merge, or with a stationary robot."""
        va = _sub(self.position(end, a), self.position(s, a))
        vb = _sub(self.position(end, b), self.position(s, b))
        still_a = va[0] == 0 and va[1] == 0
        still_b = vb[0] == 0 and vb[1] == 0
        if still_a or still_b:
            return "with a stationary robot"
        cross = va[0] * vb[1] - va[1] * vb[0]
        dot = va[0] * vb[0] + va[1] * vb[1]
        if cross == 0:
            if dot < 0:
                return "head-on"
            rel = _sub(self.position(s, b), self.position(s, a))
            along = rel[0] * va[1] - rel[1] * va[0]
            return "rear-end" if along == 0 else "side"
        ta, tb = self.slots[a], self.slots[b]
        if (s.v[ta[2]], s.v[ta[3]]) == (s.v[tb[2]], s.v[tb[3]]):
            return "crossing/merge (same target cell)"
        return "crossing/merge"


def _const_index(v: Var) -> int:
    """The element a body's variable names (bodies name one robot's element)."""
    assert isinstance(v.index, Const), v
    return v.index.value


def _sub(p: Point, q: Point) -> Point:
    return (p[0] - q[0], p[1] - q[1])
