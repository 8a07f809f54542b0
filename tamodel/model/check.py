"""A static check of a network before any engine reads it (in the manner of TChecker).

Every backend relies on the network being a timed-automata network of a restricted
shape; an exporter prints it for tools that insist on it (UPPAAL rejects a clock in
arithmetic), and the explicit engine's clock extrapolation is sound only if clocks are
compared with bounded constants. `check_network` states those rules and reports every
place that breaks one:

* clocks appear only in comparisons `x ~ e` or `x - y ~ e`, with `e` free of clocks
  (in guards and invariants), never in arithmetic or in an assigned value;
* an assignment to a clock is a reset to 0;
* invariants are conjunctions of `x <= e`;
* no guard reads a select variable (the values are bound only when the edge fires);
* every name is declared, template parameters are bound, locations exist, edge ids
  are unique, initial values lie in their ranges, and a constant index is in range.

A table or array read at a non-constant index is checked at run time instead: the
interpreter raises ModelError on an index out of range (DESIGN-NOTES, "Out-of-range
reads"), and `&&`/`||` are evaluated left to right with short-circuit, so a guard can
test an index before it reads with it.

`clock_ceiling` is the largest value any clock is compared with, from the declared
ranges of what it is compared to: the explicit engine caps clocks just above it.
"""

from __future__ import annotations

from tamodel.model.expr import (
    COMPARE,
    BinOp,
    Clock,
    Const,
    Expr,
    InLoc,
    Param,
    Sel,
    Table,
    Var,
    children,
    substituter,
)
from tamodel.model.intervals import Interval, IntervalWalker
from tamodel.model.network import Assign, Network, Template


class NetworkError(Exception):
    """The network breaks a rule of the model's shape (a tamodel bug, not bad input)."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("the model network is malformed:\n  " + "\n  ".join(problems))
        self.problems = problems


class _Bounds(IntervalWalker):
    """An interval of the values an expression can take (None where unknown).

    Variables range over their declared bounds, tables over their values; arithmetic
    combines intervals. Only clock-free expressions are bounded.
    """

    def __init__(self, net: Network, params: dict[str, int]) -> None:
        self.vars = {v.name: Interval(v.lo, v.hi) for v in net.variables}
        self.tables = {t.name: t for t in net.tables}
        self.params = params

    def var(self, e: Var) -> Interval | None:
        return self.vars.get(e.name)

    def table(self, e: Table) -> Interval | None:
        table = self.tables.get(e.name)
        if table is None or not table.values:
            return None
        index = self.walk(e.index)
        if index is not None and index.lo == index.hi and 0 <= index.lo < len(table.values):
            value = table.values[index.lo]
            return Interval(value, value)
        return Interval(*table.value_range())

    def param(self, e: Param) -> Interval | None:
        value = self.params.get(e.name)
        return None if value is None else Interval(value, value)

    def sel(self, e: Sel) -> Interval | None:
        return None


def _clock_side(e: Expr) -> bool:
    """`x` or `x - y`: the clock side of a simple or diagonal clock constraint."""
    if isinstance(e, Clock):
        return True
    return (isinstance(e, BinOp) and e.op == "-" and isinstance(e.a, Clock)
            and isinstance(e.b, Clock))


class _Shape:
    """Walks guards, invariants and values, collecting problems and clock bounds."""

    def __init__(self, net: Network) -> None:
        self.net = net
        self.problems: list[str] = []
        self.ceiling = 0
        self.var_sizes = {v.name: v.size for v in net.variables}
        self.clock_sizes = {c.name: c.size for c in net.clocks}
        self.table_sizes = {t.name: len(t.values) for t in net.tables}
        self.locations = {p.name: {loc.name for loc in p.template.locations}
                          for p in net.processes}
        # subtrees whose names were found clean, by identity (kept alive): a process's
        # substituted guards share subtrees (one substituter per process), each is
        # walked once instead of once per edge that reads it
        self.clean: dict[int, Expr] = {}
        self._clocks: dict[int, tuple[Expr, tuple[Clock, ...]]] = {}
        self._sel: dict[int, tuple[Expr, bool]] = {}

    def clocks_in(self, e: Expr) -> tuple[Clock, ...]:
        """The clocks e reads, in order (once per shared subtree)."""
        hit = self._clocks.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        out = (e,) if isinstance(e, Clock) else tuple(
            c for x in children(e) for c in self.clocks_in(x))
        self._clocks[id(e)] = (e, out)
        return out

    def reads_sel(self, e: Expr) -> bool:
        """e reads a select variable (once per shared subtree)."""
        hit = self._sel.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        out = isinstance(e, Sel) or any(self.reads_sel(x) for x in children(e))
        self._sel[id(e)] = (e, out)
        return out

    def names(self, e: Expr, where: str) -> None:
        """Declared names, bound parameters, constant indices in range."""
        if self.clean.get(id(e)) is e:
            return
        found = len(self.problems)
        sizes: dict[str, int] | None = None
        if isinstance(e, Var):
            sizes = self.var_sizes
        elif isinstance(e, Clock):
            sizes = self.clock_sizes
        elif isinstance(e, Table):
            sizes = self.table_sizes
        if sizes is not None:
            name = e.name  # type: ignore[attr-defined]
            index = e.index  # type: ignore[attr-defined]
            if name not in sizes:
                self.problems.append(f"{where}: {name} is not declared")
            elif isinstance(index, Const) and not 0 <= index.value < sizes[name]:
                self.problems.append(f"{where}: {name}[{index.value}] out of range "
                                     f"0..{sizes[name] - 1}")
        if isinstance(e, InLoc) and e.location not in self.locations.get(e.process, ()):
            self.problems.append(f"{where}: no location {e.process}.{e.location}")
        for x in children(e):
            self.names(x, where)
        if len(self.problems) == found:
            self.clean[id(e)] = e

    def constraint(self, e: Expr, where: str, params: dict[str, int], guard: bool) -> None:
        """A guard (any clock-free expression and clock constraints) or an invariant."""
        if isinstance(e, BinOp) and e.op in COMPARE and _clock_side(e.a):
            self.bound(e.a, e.b, where, params)
            if not guard and e.op != "<=":
                self.problems.append(f"{where}: invariant must bound a clock with <=")
            return
        if isinstance(e, BinOp) and e.op == "&&":
            self.constraint(e.a, where, params, guard)
            self.constraint(e.b, where, params, guard)
            return
        if not guard:
            self.problems.append(f"{where}: invariant must be a conjunction of clock <= e")
            return
        for ck in self.clocks_in(e):
            self.problems.append(f"{where}: clock {ck.name} outside a constraint x ~ e or "
                                 "x - y ~ e")

    def bound(self, side: Expr, e: Expr, where: str, params: dict[str, int]) -> None:
        if self.clocks_in(e):
            self.problems.append(f"{where}: a clock is compared with a clock expression")
            return
        if self.reads_sel(e):
            return  # reported by the edge check
        bounds = _Bounds(self.net, params).walk(e)
        if bounds is None:
            self.problems.append(f"{where}: clock compared with an unbounded expression")
            return
        self.ceiling = max(self.ceiling, abs(bounds.lo), abs(bounds.hi))

    def template(self, t: Template, params: dict[str, int], process: str) -> None:
        names = {loc.name for loc in t.locations}
        if t.initial not in names:
            self.problems.append(f"{process}: initial location {t.initial} does not exist")
        sub = substituter(params)  # shared subtrees of the template: substituted once
        invariants = {loc.name: sub(loc.invariant) for loc in t.locations}
        for name, inv in invariants.items():
            where = f"{process}.{name} invariant"
            self.names(inv, where)
            if inv != Const(1):
                self.constraint(inv, where, params, guard=False)
        for e in t.edges:
            where = f"{process} edge {e.id} ({e.label})"
            for end in (e.src, e.dst):
                if end not in names:
                    self.problems.append(f"{where}: location {end} does not exist")
            guard = sub(e.guard)
            self.names(guard, where)
            self.constraint(guard, where, params, guard=True)
            if self.reads_sel(guard):
                self.problems.append(f"{where}: the guard reads a select variable")
            self.timing(e.urgent, guard, invariants.get(e.src, Const(1)), where)
            bound = {s.name for s in e.selects}
            for a in e.updates:
                target = sub(a.target)
                value = sub(a.value)
                a = Assign(target, value)  # type: ignore[arg-type]
                self.names(a.target, where)
                self.names(a.value, where)
                if isinstance(a.target, Clock) and a.value != Const(0):
                    self.problems.append(f"{where}: clock {a.target.name} is set to a value "
                                         "other than 0")
                if self.clocks_in(a.value):
                    self.problems.append(f"{where}: an assigned value reads a clock")
                for x in _sels(a.value):
                    if x not in bound:
                        self.problems.append(f"{where}: select {x} is not bound on this edge")


    def timing(self, urgent: bool | None, guard: Expr, invariant: Expr, where: str) -> None:
        """Urgent edges read no clock; a timed edge `x == e` has `x <= e` at its source,
        so it fires exactly when due (every edge is eager: integer time stays exact)."""
        clocks = self.clocks_in(guard)
        if urgent and clocks:
            self.problems.append(f"{where}: an urgent edge's guard reads a clock")
        if urgent or not clocks:
            return
        due = [c for c in _conjuncts(guard) if isinstance(c, BinOp) and c.op == "=="
               and isinstance(c.a, Clock)]
        bounds = {(c.a, c.b) for c in _conjuncts(invariant) if isinstance(c, BinOp)}
        if not due or any((c.a, c.b) not in bounds for c in due):
            self.problems.append(f"{where}: a timed edge needs a guard x == e and the "
                                 "invariant x <= e at its source")


def _conjuncts(e: Expr) -> list[Expr]:
    if isinstance(e, BinOp) and e.op == "&&":
        return _conjuncts(e.a) + _conjuncts(e.b)
    return [e]


def _sels(e: Expr) -> list[str]:
    if isinstance(e, Sel):
        return [e.name]
    return [n for x in children(e) for n in _sels(x)]


def _shape(net: Network) -> _Shape:
    shape = _Shape(net)
    for v in net.variables:
        if any(not v.lo <= x <= v.hi for x in v.init):
            shape.problems.append(f"variable {v.name}: initial value outside {v.lo}..{v.hi}")
    for t in net.templates:
        ids = [e.id for e in t.edges]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            shape.problems.append(f"template {t.name}: edge ids not unique: {dup}")
    for p in net.processes:
        missing = set(p.template.params) - {name for name, _ in p.args}
        if missing:
            shape.problems.append(f"{p.name}: parameters {sorted(missing)} not bound")
        shape.template(p.template, dict(p.args), p.name)
    return shape


def check_network(net: Network) -> None:
    """Raise NetworkError naming every rule the network breaks."""
    problems = _shape(net).problems
    if problems:
        raise NetworkError(problems)


def clock_ceiling(net: Network) -> int:
    """The largest constant any clock is compared with, over every process.

    Only invariants and timed (non-urgent) guards compare clocks, so only they are read:
    the explicit engine asks this for every exploration.
    """
    shape = _Shape(net)
    for p in net.processes:
        params = dict(p.args)
        sub = substituter(params)
        for loc in p.template.locations:
            if loc.invariant != Const(1):
                shape.constraint(sub(loc.invariant), p.name, params, guard=False)
        for e in p.template.edges:
            if not e.urgent:
                shape.constraint(sub(e.guard), p.name, params, guard=True)
    return shape.ceiling
