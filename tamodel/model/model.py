"""The whole model: the network, its properties, and how robots show in traces (DESIGN §8).

Every engine, the interpreter and (next) the exporters take a `Model` and read nothing
else: no backend imports `tamodel.system` or knows a robot fact by a table name. The
builder (`tamodel.system`) writes each property once, here, as data:

* `BadState` — a state predicate that must never hold, one case per robot so that a
  report can name the robot (no_stuck, in_free_space);
* `NoCollision` — the DESIGN §7 geometry: for each robot its moving body (cells,
  mover clock, crossing time, which locations are a crossing) and every move it can
  make (with jitter as a duration range), and the squared collision distance of each
  pair. The exact test and the integer windows (`tamodel.collision_windows`) both
  read this one description;
* `Deadline` — every robot at its goal by the horizon (all_reach);
* `NoCycle` — no reachable cycle in which some robot never reaches its goal
  (no_livelock).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import TYPE_CHECKING

from tamodel.model.expr import Clock, Expr, Or, Var, ite
from tamodel.model.network import Network

if TYPE_CHECKING:
    from tamodel.model.compiled import CompiledNetwork

Cell = tuple[int, int]


@dataclass(frozen=True)
class BadCase:
    """One robot's share of a bad-state property."""

    robot: str
    bad: Expr
    message: str  # what a report says, e.g. "r1 is STUCK"
    cell: tuple[Expr, Expr]  # the cell a report shows for the robot


@dataclass(frozen=True)
class BadState:
    name: str
    cases: tuple[BadCase, ...]

    def predicate(self) -> Expr:
        """The property's bad states as one expression (what an exporter prints)."""
        return Or(*(c.bad for c in self.cases))


@dataclass(frozen=True)
class MoveRange:
    """A crossing from `start` to the neighbouring cell `end` lasting ms_lo..ms_hi ms."""

    start: Cell
    end: Cell
    ms_lo: int
    ms_hi: int

    @property
    def step(self) -> Cell:
        return (self.end[0] - self.start[0], self.end[1] - self.start[1])


@dataclass(frozen=True)
class Body:
    """A robot as no_collision sees it.

    While `crossing` holds, the centre moves from `source` to `target` (cells) at
    constant speed, `clock` ms into a crossing of `duration` ms; otherwise it stands at
    `source` (turning is standing). `moves` and `cells` are everything the route tree
    lets it do, so an engine or exporter can precompute windows for exactly those.
    """

    robot: str
    source: tuple[Var, Var]
    target: tuple[Var, Var]
    clock: Clock
    duration: Var
    crossing: Expr
    moves: tuple[MoveRange, ...]
    cells: frozenset[Cell]

    def position(self) -> tuple[Expr, Expr, Expr]:
        """(X, Y, D): the centre is at (X/D, Y/D) cells, linear in time between events."""
        (fx, fy), (tx, ty), tc, mc = self.source, self.target, self.duration, self.clock
        return (
            ite(self.crossing, fx * tc + (tx - fx) * mc, fx),
            ite(self.crossing, fy * tc + (ty - fy) * mc, fy),
            ite(self.crossing, tc, 1),
        )


@dataclass(frozen=True)
class PairBad:
    """no_collision's bad states for robots a and b (indices into the bodies): a
    predicate over cells, crossing states and clocks that reads the window tables
    (tamodel.model.collision_tables) and holds iff the two come too close in the delay
    that follows."""

    a: int
    b: int
    bad: Expr


@dataclass(frozen=True)
class NoCollision:
    name: str
    bodies: tuple[Body, ...]
    distance2: tuple[tuple[Fraction, ...], ...]  # squared collision distance, cells^2
    resolution: float  # metres per cell, for reports
    pairs: tuple[PairBad, ...]

    def predicate(self) -> Expr:
        """The property's bad states as one expression (what an exporter prints)."""
        return Or(*(p.bad for p in self.pairs))


@dataclass(frozen=True)
class Deadline:
    """Every `goal[k]` holds by `horizon` ms (bounded response)."""

    name: str
    robots: tuple[str, ...]
    goal: tuple[Expr, ...]
    horizon: int


@dataclass(frozen=True)
class NoCycle:
    """No reachable cycle (a lasso) with some `progress[k]` false on it; clocks that never
    reset (`ignore_clocks`, absolute time) are not part of a state's identity."""

    name: str
    robots: tuple[str, ...]
    progress: tuple[Expr, ...]
    ignore_clocks: tuple[str, ...]


Property = BadState | NoCollision | Deadline | NoCycle


@dataclass(frozen=True)
class Observable:
    """A value the trace shows for a robot: one expression, a list, a list of pairs, a
    position (X, Y, D) shown as X/D, Y/D, or a lane (x, y, heading) shown as the cells of
    the robot's lane for that heading from (x, y)."""

    name: str
    exprs: tuple[Expr, ...]
    shape: str = "scalar"  # scalar | list | pairs | ratio | lane


@dataclass(frozen=True)
class RobotView:
    """How one robot appears in traces and reports."""

    id: str
    controller: str  # process names
    mover: str
    modes: Mapping[str, str]  # controller location -> robot mode (READY, MOVING, ...)
    observables: tuple[Observable, ...]
    lanes: tuple[tuple[Cell, ...], ...] = ()  # per heading: cell offsets the lane check reads
    lane_modes: tuple[str, ...] = ()  # the modes in which a trace shows the lane


@dataclass(frozen=True, eq=False)
class Model:
    network: Network
    properties: tuple[Property, ...]
    robots: tuple[RobotView, ...]
    horizon: int  # ms; the bound of bounded checks by default
    source: str  # the scenario file, recorded in traces
    digest: str  # its digest, so a trace is replayed only against the model it came from
    choice_size: float  # the builder's estimate of the choice tree (engine selection)

    def prop(self, name: str) -> Property:
        for p in self.properties:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def robot_ids(self) -> tuple[str, ...]:
        return tuple(r.id for r in self.robots)

    @cached_property
    def compiled(self) -> CompiledNetwork:
        """The network compiled once per model (every run and replay of a command shares it)."""
        from tamodel.model.compiled import CompiledNetwork

        return CompiledNetwork(self.network)
