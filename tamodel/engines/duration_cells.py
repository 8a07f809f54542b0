"""Jitter in the timestamp engine's collision test: duration ranges, cut where needed.

With jitter a crossing lasts any integer duration in base +- J, and the collision window
of two crossings depends on both durations: spelled out, +-50 ms is 101 x 101 windows
per pair of nearby moves, a formula that does not finish building on the thesis map.
Instead each geometry's duration range is split into cells, and a cell's collision test
is the exact hull of its windows (tamodel.collision_windows.crossing_hull / still_hull):
an over-approximation that is exact on cells of one duration. The engine starts with one
cell per range; when the solver's collision uses a cell where the exact window says
"no", the cell is cut around the durations the solver chose (those become one-duration
cells, exact) and the query runs again (counterexample-guided refinement). Each round
makes at least one (geometry, durations) pair exact, so the loop ends; an "unsat" on
the over-approximation is a proof for the exact model.
"""

from __future__ import annotations

from collections.abc import Hashable


class DurationCells:
    """Per geometry key and axis, the cut points that split [base - J, base + J]."""

    def __init__(self, jitter: int) -> None:
        self.jitter = jitter
        self._cuts: dict[tuple[Hashable, int], set[int]] = {}
        self.refinements = 0

    def ranges(self, key: Hashable, axis: int, base: int) -> list[tuple[int, int]]:
        """The cells of one axis as (lo, hi) duration ranges, in order."""
        lo, hi = base - self.jitter, base + self.jitter
        cuts = sorted(c for c in self._cuts.get((key, axis), ()) if lo < c <= hi)
        out, start = [], lo
        for c in cuts:
            out.append((start, c - 1))
            start = c
        out.append((start, hi))
        return out

    def cell(self, key: Hashable, axis: int, base: int, duration: int) -> tuple[int, int]:
        """The cell of one axis that holds `duration`."""
        return next(c for c in self.ranges(key, axis, base) if c[0] <= duration <= c[1])

    def isolate(self, key: Hashable, axis: int, duration: int) -> bool:
        """Make `duration` a cell of its own; False if it already was one."""
        cuts = self._cuts.setdefault((key, axis), set())
        new = {duration, duration + 1} - cuts
        cuts |= new
        if new:
            self.refinements += 1
        return bool(new)
