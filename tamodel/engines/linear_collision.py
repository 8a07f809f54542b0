"""no_collision as linear constraints on clocks (DESIGN §7's precomputed intervals).

The exact test of `SymbolicNetwork.collision` is a degree-4 polynomial once clocks
are symbolic, which no solver decides at useful speed. Here the geometry is
enumerated instead: every move a robot can make (consecutive cells of its route
tree, forwards or backwards, at each crossing time it can take) and every cell it
can stand in. For each pair of those that can come close, `tamodel.collision_windows`
precomputes the clock values that collide, so the solver only compares clocks with
integer constants:

* a crossing robot and a standing one collide during a delay [c, c+d] of the
  crossing robot's clock iff c <= HI and c + d >= LO;
* two crossing robots collide during the overlap of their crossings iff the
  difference of their clocks lies in a small union of integer intervals. The
  state in which both are crossing is flagged, which may be before the contact:
  nothing can stop a crossing, so the contact is then inevitable, and the replay
  of the counterexample runs on to it;
* two standing robots collide iff their cells are too close.

Only states the model can reach are described faithfully (a cell pair that no route
contains is never flagged); that is all a reachability argument needs.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterator
from dataclasses import dataclass
from functools import partial
from itertools import product
from math import isqrt

from tamodel.collision_windows import crossing_deltas, still_collides, still_window
from tamodel.engines.exact_collision import apart
from tamodel.engines.symbolic import SymbolicNetwork, SymState
from tamodel.engines.values import Val, land, lnot, lor
from tamodel.model.model import Model, MoveRange, NoCollision

Cell = tuple[int, int]


@dataclass(frozen=True)
class Move:
    start: Cell
    end: Cell
    ms: int  # crossing time


class LinearCollision:
    """Collision terms for a SymbolicNetwork, linear in clocks and the delay.

    The candidate moves of a robot are narrowed by what the state fixes: in BMC,
    where only timing is symbolic, cells and crossing times are usually concrete,
    so a term looks at one move per robot; on a fully symbolic state (k-induction)
    it is a disjunction over every move the route tree allows (the model's
    `NoCollision` bodies, each crossing with its range of durations, expanded here
    only to the durations the state allows). The windows themselves are memoized in
    tamodel.collision_windows.
    """

    def __init__(self, model: Model, sn: SymbolicNetwork) -> None:
        self.sn = sn
        self.alg = sn.alg
        collisions = model.prop("no_collision")
        assert isinstance(collisions, NoCollision)
        self.bodies = collisions.bodies
        self.distance2 = collisions.distance2
        self.by_start: list[dict[Cell, list[MoveRange]]] = []
        for body in self.bodies:
            by_start: dict[Cell, list[MoveRange]] = {}
            for m in body.moves:
                by_start.setdefault(m.start, []).append(m)
            self.by_start.append(by_start)

    def _var(self, s: SymState, name: str, k: int) -> Val:
        body = self.bodies[k]
        var = {"fx": body.source[0], "fy": body.source[1], "tx": body.target[0],
               "ty": body.target[1], "tcross": body.duration}[name]
        return self.sn.eval(var, s, {})

    def crossing(self, s: SymState, k: int) -> Val:
        return self.sn.eval(self.bodies[k].crossing, s, {})

    def _at(self, s: SymState, k: int, cell: Cell) -> Val:
        return land(self.alg.compare("==", self._var(s, "fx", k), cell[0]),
                    lambda: self.alg.compare("==", self._var(s, "fy", k), cell[1]))

    def _doing(self, s: SymState, k: int, m: Move) -> Val:
        return _all(self._at(s, k, m.start),
                    *(partial(self.alg.compare, "==", self._var(s, name, k), value)
                      for name, value in (("tx", m.end[0]), ("ty", m.end[1]), ("tcross", m.ms))))

    def _may(self, s: SymState, k: int, names: tuple[str, ...], values: tuple[int, ...]) -> bool:
        """Robot k's variables `names` may have `values` in s."""
        for nm, value in zip(names, values, strict=True):
            possible = self.sn.sets.values(self._var(s, nm, k))
            if possible is not None and value not in possible:
                return False
        return True

    def _cell(self, s: SymState, k: int) -> Cell | None:
        x, y = self._var(s, "fx", k), self._var(s, "fy", k)
        return (x, y) if isinstance(x, int) and isinstance(y, int) else None

    def candidate_moves(self, s: SymState, k: int) -> list[Move]:
        """The moves robot k may be making in s (one, when s fixes them)."""
        start = self._cell(s, k)
        ends = [self._var(s, nm, k) for nm in ("tx", "ty", "tcross")]
        if start is not None and all(isinstance(x, int) for x in ends):
            end = (int(ends[0]), int(ends[1]))
            return [Move(start, end, int(ends[2]))] if end != start else []
        by_start = self.by_start[k]
        if start is not None:
            ranges = by_start.get(start, [])
        else:
            ranges = [m for c, ms in by_start.items() if self._may(s, k, ("fx", "fy"), c)
                      for m in ms]
        return [Move(m.start, m.end, ms) for m in ranges for ms in range(m.ms_lo, m.ms_hi + 1)
                if self._may(s, k, ("tx", "ty", "tcross"), (*m.end, ms))]

    def candidate_cells(self, s: SymState, k: int, near: Cell, reach: int) -> list[Cell]:
        """The cells within `reach` of `near` that robot k may stand in, in s."""
        here = self._cell(s, k)
        if here is not None:
            close = max(abs(here[0] - near[0]), abs(here[1] - near[1])) <= reach
            return [here] if close else []
        return [c for c in _around(near, reach, self.bodies[k].cells)
                if self._may(s, k, ("fx", "fy"), c)]

    def pair(self, s: SymState, delay: Val, a: int, b: int) -> Val:
        """Robots a and b collide during the delay after s (s: after the instant's events).

        A quiescent delay (INF) leaves no crossing robot, so INF never opens a window.
        """
        d2 = self.distance2[a][b]
        if apart(self.sn, s, a, b):
            return 0
        self.sn.check_deadline()  # the candidate products below can be large
        reach = isqrt(int(d2)) + 1  # cells apart per axis beyond which nothing touches
        cross_a, cross_b = self.crossing(s, a), self.crossing(s, b)
        out: Val = 0
        for mover, still, cr_m, cr_s in ((a, b, cross_a, cross_b), (b, a, cross_b, cross_a)):
            if isinstance(cr_m, int) and not cr_m:
                continue
            mc = self.sn.eval(self.bodies[mover].clock, s, {})
            for m in self.candidate_moves(s, mover):
                self.sn.check_deadline()
                for cell in self.candidate_cells(s, still, m.start, reach):
                    w = still_window(_step(m), m.ms, _offset(m.start, cell), d2)
                    if w is None:
                        continue
                    out = lor(out, _all(cr_m, partial(self._doing, s, mover, m), lnot(cr_s),
                                        partial(self._at, s, still, cell),
                                        partial(self.alg.compare, "<=", mc, w[1]),
                                        partial(self.alg.compare, ">=",
                                                self.alg.arith("+", mc, delay), w[0])))
        if not (isinstance(cross_a, int) and not cross_a) and \
                not (isinstance(cross_b, int) and not cross_b):
            diff = self.alg.arith("-", self.sn.eval(self.bodies[a].clock, s, {}),
                         self.sn.eval(self.bodies[b].clock, s, {}))
            moves_b = self.candidate_moves(s, b)
            for ma in self.candidate_moves(s, a):
                self.sn.check_deadline()
                for mb in moves_b:
                    e = _offset(ma.start, mb.start)
                    if max(abs(e[0]), abs(e[1])) > reach + 1:
                        continue
                    spans = crossing_deltas(_step(ma), ma.ms, _step(mb), mb.ms, e, d2)
                    inside: Val = 0
                    for lo, hi in spans:
                        inside = lor(inside, land(self.alg.compare(">=", diff, lo),
                                                  self.alg.compare("<=", diff, hi)))
                    out = lor(out, _all(cross_a, cross_b, partial(self._doing, s, a, ma),
                                        partial(self._doing, s, b, mb), inside))
        here = self._cell(s, a)
        for ca in [here] if here is not None else sorted(
                c for c in self.bodies[a].cells if self._may(s, a, ("fx", "fy"), c)):
            for cb in self.candidate_cells(s, b, ca, reach):
                if still_collides(_offset(ca, cb), d2):
                    out = lor(out, _all(lnot(cross_a), lnot(cross_b),
                                        partial(self._at, s, a, ca),
                                        partial(self._at, s, b, cb)))
        return out

    def any(self, s: SymState, delay: Val) -> Val:
        out: Val = 0
        n = len(self.bodies)
        for a in range(n):
            for b in range(a + 1, n):
                out = lor(out, partial(self.pair, s, delay, a, b))
        return out


def _all(*parts: Val | Callable[[], Val]) -> Val:
    """Short-circuit conjunction of values and thunks (a thunk runs only if still needed)."""
    out: Val = 1
    for part in parts:
        out = land(out, part)
        if isinstance(out, int) and not out:
            return 0
    return out



def _step(m: Move) -> tuple[int, int]:
    return (m.end[0] - m.start[0], m.end[1] - m.start[1])


def _offset(a: Cell, b: Cell) -> tuple[int, int]:
    return (b[0] - a[0], b[1] - a[1])


def _around(c: Cell, reach: int, cells: Collection[Cell]) -> Iterator[Cell]:
    """The cells of `cells` within `reach` of c along each axis."""
    for dx, dy in product(range(-reach, reach + 1), repeat=2):
        o = (c[0] + dx, c[1] + dy)
        if o in cells:
            yield o


