"""A network of timed automata as plain data: what every engine reads.

Semantics (DESIGN §6, recorded in DESIGN-NOTES.md):

* Time is integer milliseconds. Clocks advance together.
* Every edge is *eager*: it fires as soon as its guard holds. Edges whose guard reads
  no clock are urgent (UPPAAL: an urgent broadcast channel); edges with a clock
  guard `x == e` sit on a location with invariant `x <= e`, so they fire exactly then.
  Nondeterminism is only in `select` bindings (scan phases, jitter, back-off
  choices), never in *when* an edge fires — this is the digitization that keeps
  integer time exact.
* When several processes can fire at one instant, the one with the highest
  `priority` fires first (arrival > scan > decision); processes of equal priority
  fire in declaration order. The builder guarantees that equal-priority edges of
  different processes commute, so this fixed order stands for every interleaving.
* Within one process at most one edge is enabled at a time (guards are disjoint);
  the interpreter checks this and reports a model error otherwise.
* Updates run in order, like UPPAAL's comma-separated assignments.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import overload

from tamodel.model.expr import TRUE, Clock, Expr, Var, children


@dataclass(frozen=True)
class IntVar:
    """A bounded integer variable, or an array of them (size > 1 or is_array)."""

    name: str
    lo: int
    hi: int
    init: tuple[int, ...]
    is_array: bool = False
    comment: str = ""

    @property
    def size(self) -> int:
        return len(self.init)


@dataclass(frozen=True)
class ClockDecl:
    name: str
    size: int = 1
    is_array: bool = False
    comment: str = ""


@dataclass(frozen=True)
class ConstTable:
    """A constant integer table; `lo`/`hi` declare its value range (UPPAAL's
    `const int[lo,hi]`), computed from the values when not given.

    `values` may be a `LazyValues`: entries computed when first read, for tables too
    large to build in full that a run only ever reads a little of (the collision
    windows of a scenario with timing jitter); a printer that needs every entry
    materializes it and says how large it is.
    """

    name: str
    values: Sequence[int]
    comment: str = ""
    lo: int | None = None
    hi: int | None = None

    def value_range(self) -> tuple[int, int]:
        if self.lo is not None and self.hi is not None:
            return self.lo, self.hi
        return min(self.values), max(self.values)


class LazyValues(Sequence[int]):
    """A table's entries as a function of the index, each computed once, on first read."""

    def __init__(self, size: int, entry: Callable[[int], int]) -> None:
        self.size = size
        self.entry = entry
        self.known: dict[int, int] = {}

    def __len__(self) -> int:
        return self.size

    @overload
    def __getitem__(self, j: int) -> int: ...

    @overload
    def __getitem__(self, j: slice) -> Sequence[int]: ...

    def __getitem__(self, j: int | slice) -> int | Sequence[int]:
        if isinstance(j, slice):
            return [self[k] for k in range(*j.indices(self.size))]
        if not 0 <= j < self.size:
            raise IndexError(j)
        hit = self.known.get(j)
        if hit is None:
            hit = self.known[j] = self.entry(j)
        return hit


@dataclass(frozen=True)
class Assign:
    """`target := value`; a clock target is a reset to `value` (normally 0)."""

    target: Var | Clock
    value: Expr


@dataclass(frozen=True)
class Select:
    """Bind `name` to a value in lo..hi (inclusive) when the edge fires."""

    name: str
    lo: int
    hi: int


@dataclass(frozen=True)
class Edge:
    """An edge; `urgent` ones fire as soon as their guard holds, with no time passing.

    Every edge of this network is eager: an urgent one (its guard reads no clock) fires
    the instant it is enabled; a timed one (`x == e`) sits on a location whose
    invariant `x <= e` makes it fire exactly then. `Template` fills in `urgent` from the
    guard and a unique `id` ("Mover.e3") when the builder leaves them out, so that a
    trace imported from SPIN or UPPAAL can name the edge it took.
    """

    src: str
    dst: str
    guard: Expr = TRUE
    updates: tuple[Assign, ...] = ()
    selects: tuple[Select, ...] = ()
    label: str = ""  # the event kind shown in traces: arrive, scan, decide-move, ...
    id: str = ""
    urgent: bool | None = None


@dataclass(frozen=True)
class Location:
    name: str
    invariant: Expr = TRUE  # a conjunction of `clock <= expr`


@dataclass(frozen=True)
class Template:
    """One role (Mover, Scanner, Controller) written once, with parameter `i` = robot."""

    name: str
    locations: tuple[Location, ...]
    initial: str
    edges: tuple[Edge, ...]
    priority: int
    params: tuple[str, ...] = ("i",)
    comment: str = ""

    def __post_init__(self) -> None:
        edges = tuple(
            replace(e, id=e.id or f"{self.name}.e{j}",
                    urgent=(not _reads_clock(e.guard)) if e.urgent is None else e.urgent)
            for j, e in enumerate(self.edges))
        object.__setattr__(self, "edges", edges)

    def location(self, name: str) -> Location:
        for loc in self.locations:
            if loc.name == name:
                return loc
        raise KeyError(name)


@dataclass(frozen=True)
class Process:
    """A template instantiated with concrete parameter values."""

    name: str
    template: Template
    args: tuple[tuple[str, int], ...]

    @property
    def priority(self) -> int:
        return self.template.priority


@dataclass(frozen=True)
class Network:
    name: str
    variables: tuple[IntVar, ...]
    clocks: tuple[ClockDecl, ...]
    tables: tuple[ConstTable, ...]
    templates: tuple[Template, ...]
    processes: tuple[Process, ...]
    meta: dict[str, object] = field(default_factory=dict)

    def variable(self, name: str) -> IntVar:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def table(self, name: str) -> ConstTable:
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)

    def process(self, name: str) -> Process:
        for p in self.processes:
            if p.name == name:
                return p
        raise KeyError(name)


def _reads_clock(e: Expr) -> bool:
    return isinstance(e, Clock) or any(_reads_clock(x) for x in children(e))
