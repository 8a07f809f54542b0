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
from collections.abc import Callable, Collection
from dataclasses import dataclass
from fractions import Fraction
from weakref import WeakKeyDictionary

from tamodel.model.compiled import CompiledNetwork, State
from tamodel.model.expr import And, Const, Var
from tamodel.model.model import BadState, Deadline, Model, NoCollision

Point = tuple[Fraction, Fraction]
# one robot's case of a bad-state property: robot, message, bad, cell x, cell y
Case = tuple[str, str, Callable[..., int], Callable[..., int], Callable[..., int]]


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
    closest_m: float | None = None  # nearest approach of the two moves involved
    closest_time_ms: float | None = None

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
        if self.closest_m is not None:
            out["closest_m"] = round(self.closest_m, 4)
        if self.closest_time_ms is not None:
            out["closest_time_ms"] = round(self.closest_time_ms, 3)
        return out


Motion = tuple[Point, Point, Fraction]
"""A robot from some instant on: (position, velocity per ms, ms it keeps that velocity).

After the given time it stands where it got to: a crossing ends at its target cell.
"""


def motions_closest_approach(a: Motion, b: Motion) -> tuple[Fraction, Fraction]:
    """(time from now, squared distance) of the nearest approach of two motions, exactly.

    The relative position is piecewise linear: both moving until the first motion
    ends, one moving until the second ends, then constant. Each piece is a segment,
    whose point nearest the origin `closest_approach` finds in rationals; the earliest
    of the nearest wins a tie. This is what a collision report calls the closest
    approach of the two moves: the contact is where the distance first drops below
    the limit, the closest approach where it bottoms out if both moves are driven
    to their ends.
    """
    (pa, va, ta), (pb, vb, tb) = a, b
    if ta < 0 or tb < 0:
        raise ValueError("a motion cannot last a negative time")
    r = (pa[0] - pb[0], pa[1] - pb[1])
    best_t, best_d2 = Fraction(0), r[0] * r[0] + r[1] * r[1]
    now = Fraction(0)
    for end in sorted({ta, tb}):
        span = end - now
        if span <= 0:
            continue
        wa = va if now < ta else (Fraction(0), Fraction(0))
        wb = vb if now < tb else (Fraction(0), Fraction(0))
        w = ((wa[0] - wb[0]) * span, (wa[1] - wb[1]) * span)
        r_end = (r[0] + w[0], r[1] + w[1])
        u, d2 = closest_approach(r, r_end)
        if d2 < best_d2:
            best_t, best_d2 = now + u * span, d2
        r, now = r_end, end
    return best_t, best_d2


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

    Collisions are decided in two stages. The model's no_collision predicate (DESIGN
    §7's windows as tables, tamodel.model.collision_tables) says for each pair, in
    integer comparisons, whether its two current motions bring it within the collision
    distance in the delay: exactly, for a standing pair and a robot passing a standing
    one; for two crossing robots, over their whole overlap. Only a flagged pair gets
    the exact rational segment test of this delay, which also gives the contact time,
    distance and kind for the report.
    """

    def __init__(self, model: Model, cn: CompiledNetwork) -> None:
        self.model = model
        self.cn = cn
        self.ids = list(model.robot_ids)
        self.bad_states: list[tuple[str, list[Case]]] = [
            (p.name, [(c.robot, c.message, cn.function(c.bad), cn.function(c.cell[0]),
                       cn.function(c.cell[1])) for c in p.cases])
            for p in model.properties if isinstance(p, BadState)]
        goal = next(p for p in model.properties if isinstance(p, Deadline))
        self.done = [cn.function(g) for g in goal.goal]
        self.all_done = cn.function(And(*goal.goal))
        self.collisions = next(p for p in model.properties if isinstance(p, NoCollision))
        bodies = self.collisions.bodies
        self.pos = [tuple(cn.function(e) for e in b.position()) for b in bodies]
        self.pairs = [(p.a, p.b, cn.function(p.bad, delay=True)) for p in self.collisions.pairs]
        # per robot: the state slots of its source x, y, target x, y and crossing time
        self.slots = [tuple(cn.var_slot[v.name][0] + _const_index(v)
                            for v in (*b.source, *b.target, b.duration)) for b in bodies]
        self.crossing = [cn.function(b.crossing) for b in bodies]
        self.clock = [cn.clock_index(b.clock) for b in bodies]
        self.d2 = self.collisions.distance2
        self.res = self.collisions.resolution
        self._cases: dict[frozenset[str] | None, list[tuple[str, Case]]] = {}

    def _centre(self, s: State, k: int) -> tuple[int, int, int]:
        """Robot k's centre in s as integers (X, Y, D): the point (X/D, Y/D), D > 0."""
        fx, fy, fd = self.pos[k]
        return fx(s.v, s.c, s.loc), fy(s.v, s.c, s.loc), fd(s.v, s.c, s.loc)

    def position(self, s: State, k: int) -> Point:
        fx, fy, fd = self.pos[k]
        d = fd(s.v, s.c, s.loc)
        return Fraction(fx(s.v, s.c, s.loc), d), Fraction(fy(s.v, s.c, s.loc), d)

    def state_violations(self, s: State, names: Collection[str] | None = None) -> list[Violation]:
        """Bad states of s, robot by robot (in robot order, as reports list them)."""
        out = []
        key = None if names is None else frozenset(names)
        cases = self._cases.get(key)
        if cases is None:  # asked at every state of a search: sorted once per name set
            order = {rid: j for j, rid in enumerate(self.ids)}
            cases = sorted([(name, c) for name, cs in self.bad_states
                            if key is None or name in key for c in cs],
                           key=lambda nc: order[nc[1][0]])
            self._cases[key] = cases
        for name, (rid, message, bad, cx, cy) in cases:
            if bad(s.v, s.c, s.loc):
                out.append(Violation(name, s.time, (rid,), message,
                                     cells=((cx(s.v, s.c, s.loc), cy(s.v, s.c, s.loc)),)))
        return out

    def _cell(self, s: State, k: int) -> tuple[int, int]:
        return (s.v[self.slots[k][0]], s.v[self.slots[k][1]])

    def collision(self, s: State, delay: int) -> Violation | None:
        """The first pair whose centres come closer than the collision distance in [t, t+delay]."""
        v, c, loc = s.v, s.c, s.loc
        flagged = [(a, b) for a, b, bad in self.pairs if bad(v, c, loc, delay)]
        return self.exact_collision(s, delay, flagged) if flagged else None

    def exact_collision(self, s: State, delay: int,
                        pairs: list[tuple[int, int]] | None = None) -> Violation | None:
        """The exact rational segment test over the delay, for `pairs` (default: all):
        the oracle of the window tables, and where a report's contact comes from."""
        n = len(self.ids)
        if pairs is None:
            pairs = [(a, b) for a in range(n) for b in range(a + 1, n)]
        end = self.cn.delay(s, delay)
        # each robot's centres once, whatever the pairs, as integers (X, Y, D) for X/D, Y/D
        at_start: dict[int, tuple[int, int, int]] = {}
        at_end: dict[int, tuple[int, int, int]] = {}
        for k in {k for pair in pairs for k in pair}:
            at_start[k], at_end[k] = self._centre(s, k), self._centre(end, k)
        found: tuple[float, int, int, Fraction] | None = None
        for a, b in pairs:
            d2 = self.d2[a][b]
            (xa0, ya0, da0), (xb0, yb0, db0) = at_start[a], at_start[b]
            (xa1, ya1, da1), (xb1, yb1, db1) = at_end[a], at_end[b]
            # the relative motion r0 -> r1 over a common denominator n, and its closest
            # approach to the origin as closest_approach gives it, in integers (the
            # Fraction arithmetic was half of every exact test)
            n = math.lcm(da0, db0, da1, db1)
            x0, y0 = xa0 * (n // da0) - xb0 * (n // db0), ya0 * (n // da0) - yb0 * (n // db0)
            x1, y1 = xa1 * (n // da1) - xb1 * (n // db1), ya1 * (n // da1) - yb1 * (n // db1)
            wx, wy = x1 - x0, y1 - y0
            ww = wx * wx + wy * wy
            if ww == 0:
                num, den = x0 * x0 + y0 * y0, n * n
            else:  # nearest at u = t / ww along the motion
                t = min(ww, max(0, -(x0 * wx + y0 * wy)))
                cx, cy = ww * x0 + t * wx, ww * y0 + t * wy
                num, den = cx * cx + cy * cy, n * n * ww * ww
            if d2.denominator * num < d2.numerator * den:  # closer than the limit
                r0, r1 = (Fraction(x0, n), Fraction(y0, n)), (Fraction(x1, n), Fraction(y1, n))
                u = first_entry(r0, r1, d2)
                if found is None or u < found[0]:
                    found = (u, a, b, Fraction(num, den))
        if found is None:
            return None
        u, a, b, dist2 = found
        t_exact = s.time + u * delay
        # before the contact the pair is farther than the limit, so the two moves'
        # nearest approach from s on is their nearest approach at all
        t_near, near2 = motions_closest_approach(self.motion(s, a), self.motion(s, b))
        near_m = float(near2) ** 0.5 * self.res
        return Violation(
            "no_collision",
            int(t_exact),
            (self.ids[a], self.ids[b]),
            f"{self.ids[a]} and {self.ids[b]} come {float(dist2) ** 0.5 * self.res:.3f} m apart "
            f"(limit {float(self.d2[a][b]) ** 0.5 * self.res:.3f} m); first contact at "
            f"{float(t_exact):.1f} ms, closest approach of the two moves {near_m:.3f} m "
            f"at {float(s.time + t_near):.1f} ms",
            kind=self.collision_kind(s, end, a, b),
            cells=(self._cell(s, a), self._cell(s, b)),
            distance_m=float(dist2) ** 0.5 * self.res,
            exact_time_ms=float(t_exact),
            closest_m=near_m,
            closest_time_ms=float(s.time + t_near),
        )

    def motion(self, s: State, k: int) -> Motion:
        """Robot k's current move from state s on: crossing to its target, else standing."""
        here = self.position(s, k)
        if not self.crossing[k](s.v, s.c, s.loc):
            return here, (Fraction(0), Fraction(0)), Fraction(0)
        fx, fy, tx, ty, tc = (s.v[j] for j in self.slots[k])
        left = Fraction(tc - s.c[self.clock[k]])
        return here, (Fraction(tx - fx, tc), Fraction(ty - fy, tc)), max(left, Fraction(0))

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


_CHECKERS: WeakKeyDictionary[Model, PropertyChecker] = WeakKeyDictionary()


def checker_of(model: Model) -> PropertyChecker:
    """The model's property checker, compiled once (every run and replay of a command
    shares it: at 50 robots the pair predicates alone take seconds to compile)."""
    hit = _CHECKERS.get(model)
    if hit is None:
        hit = _CHECKERS[model] = PropertyChecker(model, model.compiled)
    return hit


def _const_index(v: Var) -> int:
    """The element a body's variable names (bodies name one robot's element)."""
    assert isinstance(v.index, Const), v
    return v.index.value


def _sub(p: Point, q: Point) -> Point:
    return (p[0] - q[0], p[1] - q[1])
