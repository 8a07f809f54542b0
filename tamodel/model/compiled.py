"""The network compiled to Python closures over a flat integer state.

This is the executable form of the model used by the interpreter (`tamodel
simulate`, trace replay) and by engines that need to evaluate concrete states.
Each expression is translated once to Python source and `eval`-ed into a
function, so a run of thousands of events takes milliseconds, not seconds.
The semantics are those stated in `tamodel.model.network`.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

from tamodel.model.expr import (
    COMPARE,
    BinOp,
    Clock,
    Const,
    Expr,
    InLoc,
    Ite,
    Not,
    Param,
    Sel,
    Table,
    Var,
    Walker,
    Window,
    c_div,
    c_mod,
    substituter,
)
from tamodel.model.network import Edge, Network, Process


class ModelError(Exception):
    """The model itself is wrong (an internal error, not bad user input)."""


@dataclass
class State:
    """A concrete state: variables, clock values, one location per process, time."""

    v: list[int]
    c: list[int]
    loc: list[int]
    time: int

    def copy(self) -> State:
        return State(list(self.v), list(self.c), list(self.loc), self.time)

    def key(self, clocks: bool = True) -> tuple[object, ...]:
        """Hashable identity of the discrete state (and clocks): for cycle detection."""
        return (tuple(self.v), tuple(self.c) if clocks else (), tuple(self.loc))


def _ix(i: int, n: int) -> int:
    if 0 <= i < n:
        return i
    raise ModelError(f"array index {i} out of range 0..{n - 1}")


MAX_EVENTS_PER_INSTANT = 10_000


@dataclass(frozen=True)
class CompiledEdge:
    process: int
    index: int
    edge: Edge
    src: int
    dst: int
    guard: Callable[..., int]
    update: Callable[..., None]
    select_names: tuple[str, ...]
    select_ranges: tuple[range, ...]


Options = list[tuple[CompiledEdge, tuple[int, ...]]]
# which of an edge's select bindings to follow: (state, process, options) -> indices
Chooser = Callable[[State, int, Options], Sequence[int]]


@dataclass(frozen=True, slots=True)
class Fired:
    """One edge fired in an instant; `prev` links to the one before (shared by branches)."""

    process: int
    edge: CompiledEdge
    values: tuple[int, ...]
    chosen: bool  # the edge had several select bindings and this one was chosen
    prev: Fired | None

    def history(self) -> list[Fired]:
        """Every firing of the instant up to this one, oldest first."""
        out: list[Fired] = []
        node: Fired | None = self
        while node is not None:
            out.append(node)
            node = node.prev
        return out[::-1]

    def select_values(self) -> dict[str, int]:
        return dict(zip(self.edge.select_names, self.values, strict=True))


class CompiledNetwork:
    """Slots for every variable and clock, and compiled guards/updates/invariants."""

    def __init__(self, net: Network) -> None:
        self.net = net
        self.var_slot: dict[str, tuple[int, int]] = {}
        init: list[int] = []
        self.bounds: list[tuple[int, int]] = []
        for var in net.variables:
            self.var_slot[var.name] = (len(init), var.size)
            init.extend(var.init)
            self.bounds.extend([(var.lo, var.hi)] * var.size)
        self.init_v = init
        self.clock_slot: dict[str, tuple[int, int]] = {}
        n = 0
        for ck in net.clocks:
            self.clock_slot[ck.name] = (n, ck.size)
            n += ck.size
        self.n_clocks = n
        self.tables = {t.name: t.values for t in net.tables}
        self.proc_index = {p.name: k for k, p in enumerate(net.processes)}
        self.loc_index: list[dict[str, int]] = [
            {loc.name: j for j, loc in enumerate(p.template.locations)} for p in net.processes
        ]
        self.loc_names = [[loc.name for loc in p.template.locations] for p in net.processes]
        self.env: dict[str, object] = {"_ix": _ix, "c_div": c_div, "c_mod": c_mod}
        for name, values in self.tables.items():
            self.env["T_" + name] = values
        self.edges: list[list[CompiledEdge]] = []
        self.invariants: list[list[Callable[..., int] | None]] = []
        self.inv_bounds: list[list[list[tuple[int, Callable[..., int]]]]] = []
        for k, proc in enumerate(net.processes):
            sub = substituter(dict(proc.args))
            self.edges.append(
                [self._edge(k, j, proc, e, sub) for j, e in enumerate(proc.template.edges)]
            )
            invs: list[Callable[..., int] | None] = []
            bounds: list[list[tuple[int, Callable[..., int]]]] = []
            for loc in proc.template.locations:
                inv = sub(loc.invariant)
                invs.append(None if inv == Const(1) else self.function(inv))
                bounds.append(
                    [(self.clock_index(ck), self.function(e)) for ck, e in clock_bounds(inv)]
                )
            self.invariants.append(invs)
            self.inv_bounds.append(bounds)
        # the edges of process k leaving location j, in declaration order: an instant asks
        # every process for its enabled edges after every event (2.1 million times in the
        # z3 differential test's explicit runs), and most edges leave other locations
        self.edges_from: list[list[list[CompiledEdge]]] = [
            [[ce for ce in edges if ce.src == j] for j in range(len(self.loc_names[k]))]
            for k, edges in enumerate(self.edges)]
        self._evaluators: dict[Expr, Callable[..., int]] = {}
        self.priority_order = sorted(
            range(len(net.processes)), key=lambda k: (-net.processes[k].priority, k)
        )

    # -- compilation -----------------------------------------------------------------
    def clock_index(self, ck: Clock) -> int:
        base, size = self.clock_slot[ck.name]
        if ck.index is None:
            return base
        if not isinstance(ck.index, Const):
            raise ModelError(f"clock {ck.name} indexed by a non-constant")
        return base + _ix(ck.index.value, size)

    def source(self, e: Expr) -> str:
        """Python source for an expression over `v` (variables), `c` (clocks), `L` (locations)."""
        return _PythonSource(self).walk(e)

    def function(self, e: Expr, sels: Sequence[str] = (),
                 delay: bool = False) -> Callable[..., int]:
        """e as a function of (v, c, L, *selects), and of the delay `d` that follows when
        `delay` (a Window atom reads it; without it a window is read in the state alone)."""
        args = ", ".join(["v", "c", "L"] + ["s_" + s for s in sels] + (["d"] if delay else []))
        writer = _PythonSource(self)
        body = writer.walk(e)
        if not delay and writer.reads_delay:
            body = f"(lambda d: {body})(0)"
        fn: Callable[..., int] = eval(f"lambda {args}: {body}", self.env)
        return fn

    def evaluator(self, e: Expr) -> Callable[..., int]:
        """e as a function of (v, c, L), compiled on first use, then reused (a caller that
        evaluates e often keeps the function: the lookup hashes e's whole tree)."""
        fn = self._evaluators.get(e)
        if fn is None:
            fn = self._evaluators[e] = self.function(e)
        return fn

    def _edge(self, k: int, j: int, proc: Process, edge: Edge,
              sub: Callable[[Expr], Expr]) -> CompiledEdge:
        sels = tuple(s.name for s in edge.selects)
        guard = sub(edge.guard)
        lines = []
        for a in edge.updates:
            target = sub(a.target)
            assert isinstance(target, (Var, Clock))
            value = self.source(sub(a.value))
            if isinstance(target, Clock):
                lines.append(f"    c[{self.clock_index(target)}] = {value}")
                continue
            base, size = self.var_slot[target.name]
            if target.index is None:
                slot = str(base)
            elif isinstance(target.index, Const):
                slot = str(base + _ix(target.index.value, size))
            else:
                slot = f"{base}+_ix({self.source(target.index)},{size})"
            lines.append(f"    _k = {slot}")
            lines.append(f"    v[_k] = {value}")
            lines.append("    _chk(v, _k)")
        params = ", ".join(["v", "c", "L"] + ["s_" + s for s in sels])
        src = f"def _upd({params}):\n" + ("\n".join(lines) if lines else "    pass") + "\n"
        env = dict(self.env)
        env["_chk"] = self._checker(proc.name, edge)
        exec(src, env)
        update: Callable[..., None] = env["_upd"]  # type: ignore[assignment]
        return CompiledEdge(
            process=k,
            index=j,
            edge=edge,
            src=self.loc_index[k][edge.src],
            dst=self.loc_index[k][edge.dst],
            guard=self.function(guard, sels),
            update=update,
            select_names=sels,
            select_ranges=tuple(range(s.lo, s.hi + 1) for s in edge.selects),
        )

    def _checker(self, proc: str, edge: Edge) -> Callable[[list[int], int], None]:
        """A bounds check for assignments: a bounded variable leaving its range is a model bug."""
        bounds = self.bounds
        names = [name for name, (_, size) in self.var_slot.items() for _ in range(size)]

        def check(v: list[int], k: int) -> None:
            lo, hi = bounds[k]
            if not lo <= v[k] <= hi:
                raise ModelError(
                    f"{proc} edge {edge.label or edge.src + '->' + edge.dst}: "
                    f"{names[k]} = {v[k]} outside {lo}..{hi}"
                )

        return check

    # -- execution -------------------------------------------------------------------
    def initial(self) -> State:
        loc = [self.loc_index[k][p.template.initial] for k, p in enumerate(self.net.processes)]
        return State(list(self.init_v), [0] * self.n_clocks, loc, 0)

    def enabled_edges(self, s: State, k: int) -> list[tuple[CompiledEdge, tuple[int, ...]]]:
        """Edges of process k enabled in s, each with every select binding that enables it."""
        out: list[tuple[CompiledEdge, tuple[int, ...]]] = []
        for ce in self.edges_from[k][s.loc[k]]:
            if not ce.select_names:
                if ce.guard(s.v, s.c, s.loc):
                    out.append((ce, ()))
                continue
            for values in itertools.product(*ce.select_ranges):
                if ce.guard(s.v, s.c, s.loc, *values):
                    out.append((ce, values))
        return out

    def next_process(
        self, s: State
    ) -> tuple[int, list[tuple[CompiledEdge, tuple[int, ...]]]] | None:
        """The process that fires next (highest priority, then declaration order)."""
        loc, leaving = s.loc, self.edges_from
        for k in self.priority_order:
            if not leaving[k][loc[k]]:  # no edge leaves its location (no call needed)
                continue
            options = self.enabled_edges(s, k)
            if options:
                edges = {id(ce) for ce, _ in options}
                if len(edges) > 1:
                    names = sorted({ce.edge.label for ce, _ in options})
                    raise ModelError(
                        f"{self.net.processes[k].name}: several edges enabled at once {names}"
                    )
                return k, options
        return None

    def instant(self, s: State, choose: Chooser) -> Iterator[tuple[State, Fired | None]]:
        """Every way the events due now can fire: the one instant loop of every backend.

        Fires the highest-priority enabled process again and again until none is
        enabled (the network semantics above). Where an edge has several select
        bindings, `choose` names the option indices to follow: one for a run (the
        interpreter), all of them for an exhaustive search (the explicit engine),
        which then gets one end state per branch, depth-first, the first option last
        (so a search and a run that takes option 0 see the same first branch).
        Each end state comes with the edges fired to reach it, newest first.
        """
        work: list[tuple[State, Fired | None]] = [(s, None)]
        while work:
            st, log = work.pop()
            for _ in range(MAX_EVENTS_PER_INSTANT):
                nxt = self.next_process(st)
                if nxt is None:
                    yield st, log
                    break
                k, options = nxt
                if len(options) == 1:
                    ce, values = options[0]
                    log = Fired(k, ce, values, False, log)
                    st = self.fire(st, ce, values)
                    continue
                picks = choose(st, k, options)
                for j in picks[1:]:
                    ce, values = options[j]
                    work.append((self.fire(st, ce, values), Fired(k, ce, values, True, log)))
                ce, values = options[picks[0]]
                log = Fired(k, ce, values, True, log)
                st = self.fire(st, ce, values)
            else:
                raise ModelError(f"more than {MAX_EVENTS_PER_INSTANT} events at {st.time} ms")

    def fire(self, s: State, ce: CompiledEdge, values: tuple[int, ...]) -> State:
        t = s.copy()
        ce.update(t.v, t.c, t.loc, *values)
        t.loc[ce.process] = ce.dst
        return t

    def max_delay(self, s: State) -> int | None:
        """How long time may pass before some invariant `clock <= bound` would break."""
        best: int | None = None
        for k, locs in enumerate(self.inv_bounds):
            for ck, bound in locs[s.loc[k]]:
                room = bound(s.v, s.c, s.loc) - s.c[ck]
                if best is None or room < best:
                    best = room
        return best

    def delay(self, s: State, d: int) -> State:
        t = s.copy()
        t.c = [x + d for x in t.c]
        t.time += d
        return t

    def read(self, s: State, name: str, index: int | None = None) -> int:
        base, size = self.var_slot[name]
        return s.v[base + (_ix(index, size) if index is not None else 0)]


def clock_bounds(inv: Expr) -> list[tuple[Clock, Expr]]:
    """Split an invariant (a conjunction of `clock <= expr`) into its bounds."""
    if inv == Const(1):
        return []
    if isinstance(inv, BinOp) and inv.op == "&&":
        return clock_bounds(inv.a) + clock_bounds(inv.b)
    if isinstance(inv, BinOp) and inv.op == "<=" and isinstance(inv.a, Clock):
        return [(inv.a, inv.b)]
    raise ModelError(f"invariant must be a conjunction of clock <= expr, got {inv!r}")


class _PythonSource(Walker[str]):
    """An expression as Python source over the flat state of a CompiledNetwork.

    `&&`/`||` short-circuit left to right, as in UPPAAL and C; a read out of an array's
    or table's range raises ModelError (a guard can protect a read by testing first).
    """

    def __init__(self, cn: CompiledNetwork) -> None:
        self.cn = cn
        self.reads_delay = False  # a Window atom was written: the source reads `d`
        self.done: dict[int, tuple[Expr, str]] = {}  # by node identity, as _Substitute

    def walk(self, e: Expr) -> str:
        hit = self.done.get(id(e))
        if hit is not None and hit[0] is e:
            return hit[1]
        out = super().walk(e)
        self.done[id(e)] = (e, out)
        return out

    def const(self, e: Const) -> str:
        return str(e.value)

    def var(self, e: Var) -> str:
        base, size = self.cn.var_slot[e.name]
        if e.index is None:
            return f"v[{base}]"
        if isinstance(e.index, Const):
            return f"v[{base + _ix(e.index.value, size)}]"
        return f"v[{base}+_ix({self.walk(e.index)},{size})]"

    def clock(self, e: Clock) -> str:
        return f"c[{self.cn.clock_index(e)}]"

    def table(self, e: Table) -> str:
        values = self.cn.tables[e.name]
        if isinstance(e.index, Const):
            return str(values[_ix(e.index.value, len(values))])
        return f"T_{e.name}[_ix({self.walk(e.index)},{len(values)})]"

    def sel(self, e: Sel) -> str:
        return "s_" + e.name

    def param(self, e: Param) -> str:
        raise ModelError(f"unsubstituted parameter {e.name}")

    def inloc(self, e: InLoc) -> str:
        k = self.cn.proc_index[e.process]
        return f"(1 if L[{k}]=={self.cn.loc_index[k][e.location]} else 0)"

    def not_(self, e: Not) -> str:
        return f"(0 if {self.walk(e.a)} else 1)"

    def ite(self, e: Ite) -> str:
        return f"({self.walk(e.then)} if {self.walk(e.cond)} else {self.walk(e.other)})"

    def window(self, e: Window) -> str:
        self.reads_delay = True
        x = self.walk(e.clock)
        return f"(1 if {x} <= {self.walk(e.hi)} and {x} + d >= {self.walk(e.lo)} else 0)"

    def binop(self, e: BinOp) -> str:
        a, b = self.walk(e.a), self.walk(e.b)
        if e.op in COMPARE:
            return f"(1 if {a}{e.op}{b} else 0)"
        if e.op == "&&":
            return f"(1 if {a} and {b} else 0)"
        if e.op == "||":
            return f"(1 if {a} or {b} else 0)"
        if e.op == "/":
            return f"c_div({a},{b})"
        if e.op == "%":
            return f"c_mod({a},{b})"
        return f"({a}{e.op}{b})"
