"""no_collision as model data: DESIGN §7's windows as constant tables and window atoms.

Whether two robots' current motions bring them within the collision distance depends
only on the two moves — direction and crossing time, the *geometry* of a move — the
integer offset between their cells, and their clocks (tamodel.collision_windows). So
the model carries that dependence as tables, and no_collision as a predicate over the
network's variables and clocks that reads them:

* `DIR[(dx+1)*3 + dy+1]`: the direction index (0=E .. 7=SE) of a step (dx, dy);
* `GEO[d*NT + t-T0]`: the geometry index of a move in direction d lasting t ms, over
  every move any robot's route tree allows (-1 for none);
* per collision distance class c (robots of equal size share one):
  `CWLO_c`/`CWHI_c[((ga*G + gb)*S + ex+R)*S + ey+R]`: two crossing robots collide iff
  their clock difference lies in [LO, HI] (1 > 0 for never);
  `SWLO_c`/`SWHI_c[(g*S2 + ex+R2)*S2 + ey+R2]`: a robot crossing past a standing one
  collides iff its clock passes through [LO, HI] (HI = -1 for never): a `Window` atom;
  `ST_c[(ex+R2)*S2 + ey+R2]`: two standing robots collide (1) or not (0).

The window tables are `LazyValues`: an entry is computed when first read (timing
jitter makes every crossing time its own geometry, millions of entries of which a run
reads a few). Every read is guarded by the range tests before it (`&&` short-circuits),
so no read is ever out of range. The interpreter and the explicit engine decide
collisions with this predicate (then the exact test gives contact time and kind);
tests/test_collision_tables.py shows it flags exactly the delays the exact test does.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import isqrt

from tamodel.collision_windows import (
    DIRECTIONS,
    crossing_deltas,
    still_collides,
    still_window,
)
from tamodel.model.expr import And, Const, Expr, Or, Table, Window, neg
from tamodel.model.model import Body, PairBad
from tamodel.model.network import ConstTable, LazyValues

Geometry = tuple[int, int]  # (direction index, crossing ms)


@dataclass(frozen=True)
class CollisionTables:
    tables: tuple[ConstTable, ...]
    pairs: tuple[PairBad, ...]


def reach(d2: Fraction) -> int:
    """Cells apart along an axis beyond which a standing or crossing robot cannot touch."""
    return isqrt(int(d2)) + 1


class _Geometries:
    """The move geometries of every robot, one index space shared by all."""

    def __init__(self, bodies: tuple[Body, ...]) -> None:
        found = {(DIRECTIONS.index(m.step), t) for b in bodies for m in b.moves
                 for t in range(m.ms_lo, m.ms_hi + 1)}
        self.list: list[Geometry] = sorted(found) or [(0, 1)]
        self.index = {g: j for j, g in enumerate(self.list)}
        self.t0 = min(t for _, t in self.list)
        self.nt = max(t for _, t in self.list) - self.t0 + 1

    def table(self) -> tuple[int, ...]:
        out = [-1] * (8 * self.nt)
        for j, (d, t) in enumerate(self.list):
            out[d * self.nt + t - self.t0] = j
        return tuple(out)

    def of(self, body: Body) -> Expr:
        """The geometry index of the body's current move (read only while it crosses)."""
        (fx, fy), (tx, ty) = body.source, body.target
        d = Table("DIR", (tx - fx + 1) * 3 + (ty - fy + 1))
        return Table("GEO", d * self.nt + body.duration - self.t0)


def _decode(j: int, sizes: tuple[int, ...]) -> list[int]:
    """Mixed-radix digits of j, most significant first."""
    out = []
    for size in reversed(sizes):
        j, r = divmod(j, size)
        out.append(r)
    return out[::-1]


def _window_tables(geo: _Geometries, d2: Fraction, tag: str) -> list[ConstTable]:
    g = len(geo.list)
    r = reach(d2) + 1  # two crossing robots: each may be a cell away from its source
    s = 2 * r + 1
    r2 = reach(d2)
    s2 = 2 * r2 + 1

    def crossing(j: int) -> tuple[int, int]:
        ga, gb, ex, ey = _decode(j, (g, g, s, s))
        (da, ta), (db, tb) = geo.list[ga], geo.list[gb]
        spans = crossing_deltas(DIRECTIONS[da], ta, DIRECTIONS[db], tb, (ex - r, ey - r), d2)
        if len(spans) > 1:  # measured: never over 512,000 geometries; say so if it happens
            raise ValueError(f"collision window of {geo.list[ga]} and {geo.list[gb]} at offset "
                             f"{(ex - r, ey - r)} is not one interval: {spans}")
        return spans[0] if spans else (1, 0)

    def still(j: int) -> tuple[int, int]:
        ga, ex, ey = _decode(j, (g, s2, s2))
        d, t = geo.list[ga]
        w = still_window(DIRECTIONS[d], t, (ex - r2, ey - r2), d2)
        return w if w is not None else (0, -1)

    n_cross, n_still = g * g * s * s, g * s2 * s2
    longest = max(t for _, t in geo.list)
    where = f"(offsets within {r} cells)"
    return [
        ConstTable(f"CWLO{tag}", LazyValues(n_cross, lambda j: crossing(j)[0]),
                   f"((ga*{g}+gb)*{s}+ex+{r})*{s}+ey+{r} -> least clock difference a-b at "
                   f"which two crossing robots collide {where}", -longest, longest + 1),
        ConstTable(f"CWHI{tag}", LazyValues(n_cross, lambda j: crossing(j)[1]),
                   "the same index -> greatest such clock difference", -longest, longest),
        ConstTable(f"SWLO{tag}", LazyValues(n_still, lambda j: still(j)[0]),
                   f"(g*{s2}+ex+{r2})*{s2}+ey+{r2} -> first clock value at which a robot "
                   "crossing in geometry g collides with one standing at offset (ex,ey)",
                   0, longest + 1),
        ConstTable(f"SWHI{tag}", LazyValues(n_still, lambda j: still(j)[1]),
                   "the same index -> last such clock value (-1 = never)", -1, longest),
        ConstTable(f"ST{tag}", tuple(
            int(still_collides((ex - r2, ey - r2), d2)) for ex in range(s2) for ey in range(s2)),
                   f"(ex+{r2})*{s2}+ey+{r2} -> 1 if two standing robots that far apart collide"),
    ]


def _pair(geo: _Geometries, a: Body, b: Body, d2: Fraction, tag: str) -> Expr:
    g = len(geo.list)
    r = reach(d2) + 1
    s = 2 * r + 1
    r2 = reach(d2)
    s2 = 2 * r2 + 1
    ex = b.source[0] - a.source[0]
    ey = b.source[1] - a.source[1]
    ga, gb = geo.of(a), geo.of(b)

    def within(x: Expr, y: Expr, bound: int) -> Expr:
        return And(x.ge(-bound), x.le(bound), y.ge(-bound), y.le(bound))

    cross_index = ((ga * g + gb) * s + ex + r) * s + ey + r
    diff = a.clock - b.clock

    def past(mover: Body, g_mover: Expr, sx: Expr, sy: Expr) -> Expr:
        """mover crossing, the other standing at offset (sx, sy) from mover's source."""
        i = (g_mover * s2 + sx + r2) * s2 + sy + r2
        return And(g_mover.ge(0), Window(mover.clock, Table(f"SWLO{tag}", i),
                                         Table(f"SWHI{tag}", i)))

    ca, cb = a.crossing, b.crossing
    return And(
        within(ex, ey, r),
        Or(
            And(ca, cb, ga.ge(0), gb.ge(0), diff.ge(Table(f"CWLO{tag}", cross_index)),
                diff.le(Table(f"CWHI{tag}", cross_index))),
            And(ca, neg(cb), within(ex, ey, r2), past(a, ga, ex, ey)),
            And(neg(ca), cb, within(ex, ey, r2), past(b, gb, Const(0) - ex, Const(0) - ey)),
            And(neg(ca), neg(cb), within(ex, ey, r2),
                Table(f"ST{tag}", (ex + r2) * s2 + ey + r2).eq(1)),
        ),
    )


def collision_tables(bodies: tuple[Body, ...],
                     distance2: tuple[tuple[Fraction, ...], ...]) -> CollisionTables:
    """The window tables of a fleet and no_collision's bad states for every pair."""
    geo = _Geometries(bodies)
    classes: dict[Fraction, str] = {}
    tables = [ConstTable("DIR", tuple(DIRECTIONS.index((dx, dy)) if (dx, dy) != (0, 0) else -1
                                      for dx in (-1, 0, 1) for dy in (-1, 0, 1)),
                         "(dx+1)*3+dy+1 -> direction index of a step (0=E .. 7=SE), -1 none"),
              ConstTable("GEO", geo.table(),
                         f"d*{geo.nt}+t-{geo.t0} -> index of the move geometry (direction d, "
                         f"crossing t ms) in the window tables, -1 = no robot moves so")]
    pairs = []
    for a in range(len(bodies)):
        for b in range(a + 1, len(bodies)):
            d2 = distance2[a][b]
            if d2 not in classes:
                classes[d2] = f"_{len(classes)}"
                tables += _window_tables(geo, d2, classes[d2])
            pairs.append(PairBad(a, b, _pair(geo, bodies[a], bodies[b], d2, classes[d2])))
    return CollisionTables(tuple(tables), tuple(pairs))
