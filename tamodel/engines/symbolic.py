"""The model network as a Z3 transition relation, by partial evaluation.

A state is a list of values, each a Python int when it is known and a Z3 term when
it depends on a choice (scan phase, jitter, back-off). Every model expression is
evaluated with that mix: concrete operands are computed in Python, and only what
depends on a choice becomes a Z3 term. This is the "deterministic macro-steps with
concrete values simplified away" lesson of STYLE.md taken to its end: a run without
choices never reaches the solver, and a run with a few choices carries only the
terms those choices touch.

One BMC step is one instant (a macro-step):
  1. the events due now, in rounds over the processes in priority order
     (Mover > Scanner > Controller), each process firing its enabled edge; the
     builder guarantees that equal-priority edges of different processes commute,
     so this order gives the interpreter's state at the end of the instant;
  2. a delay to the nearest invariant bound (INF when nothing is due: quiescent).
Symbolic terms that are not constants are cut into fresh variables at the end of
every step ("name big terms at cut points"), so the formulas of step k only
mention the variables of step k-1.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial

import z3

from tamodel.engines.value_sets import ValueSets, lookup_cases
from tamodel.engines.values import (
    INF,
    MAX_LEAVES,
    Algebra,
    Val,
    as_bool,
    ite,
    land,
    lnot,
    lor,
    settle,
    zb,
)
from tamodel.model.compiled import ModelError, clock_bounds
from tamodel.model.expr import (
    ARITH,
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
    substitute,
    substitute_target,
)
from tamodel.model.model import BadState, Deadline, Model, NoCollision, NoCycle
from tamodel.model.network import Edge

DEFAULT_ROUNDS = 8


@dataclass
class SymState:
    v: list[Val]
    c: list[Val]
    loc: list[Val]
    time: Val

    def copy(self) -> SymState:
        return SymState(list(self.v), list(self.c), list(self.loc), self.time)

    def concrete(self) -> bool:
        return all(isinstance(x, int) for x in (*self.v, *self.c, *self.loc, self.time))


@dataclass(frozen=True)
class SelectRecord:
    """A choice variable: which edge it belongs to and when it is taken."""

    step: int
    process: str
    label: str
    names: tuple[str, ...]
    values: tuple[Val, ...]
    fired: Val
    time: Val

    def chosen(self, model: z3.ModelRef) -> dict[str, int] | None:
        """The values a solver model picks, or None when the edge does not fire in it."""
        if not z3.is_true(model.eval(zb(self.fired), model_completion=True)):
            return None
        return {nm: val if isinstance(val, int) else
                model.eval(val, model_completion=True).as_long()
                for nm, val in zip(self.names, self.values, strict=True)}


@dataclass
class StepResult:
    state: SymState  # after the events of the instant, before the delay
    delay: Val  # to the next instant; INF when quiescent
    after: SymState  # after the delay (the next step's start)
    selects: list[SelectRecord] = field(default_factory=list)
    unstable: Val = 0  # an edge is still enabled after the last round (encoding too short)


class SymbolicNetwork:
    """Evaluates the network's expressions and edges on SymStates."""

    def __init__(self, model: Model, rounds: int = DEFAULT_ROUNDS) -> None:
        self.alg = Algebra()
        self.sets = ValueSets()
        self.model = model
        self.n = len(model.robots)
        self.cn = model.compiled
        self.net = model.network
        self.rounds = rounds
        self.constraints: list[z3.BoolRef] = []
        self.fresh = 0
        self.table_fns: dict[str, z3.FuncDeclRef] = {}
        self.procs = self.net.processes
        self.args = [dict(p.args) for p in self.procs]
        self.edges: list[list[tuple[Edge, Expr, list[tuple[Var | Clock, Expr]]]]] = []
        for k, p in enumerate(self.procs):
            inst = []
            for e in p.template.edges:
                guard = substitute(e.guard, self.args[k])  # reads no select (model.check)
                ups = [(substitute_target(a.target, self.args[k]),
                        substitute(a.value, self.args[k])) for a in e.updates]
                inst.append((e, guard, ups))
            self.edges.append(inst)
        self.bounds = [
            [[(self.cn.clock_index(ck), substitute(b, self.args[k]))
              for ck, b in clock_bounds(substitute(loc.invariant, self.args[k]))]
             for loc in p.template.locations]
            for k, p in enumerate(self.procs)
        ]
        props = {p.name: p for p in model.properties}
        collisions = props["no_collision"]
        assert isinstance(collisions, NoCollision)
        self.bodies = collisions.bodies
        self.distance2 = collisions.distance2
        self.position = [b.position() for b in self.bodies]
        self.bad = {p.name: [c.bad for c in p.cases] for p in model.properties
                    if isinstance(p, BadState)}
        goal = props["all_reach"]
        assert isinstance(goal, Deadline)
        self.goal = goal.goal
        cycle = props["no_livelock"]
        assert isinstance(cycle, NoCycle)
        # absolute time: never reset, so not part of a state's identity (lassos, induction)
        self.now_slot = self.cn.clock_slot[cycle.ignore_clocks[0]][0]
        self.deadline: float | None = None
        # name the state after every firing: on a fully symbolic state (k-induction)
        # the ITE nests of eight rounds would otherwise grow beyond what Z3 can digest
        self.cut_every_firing = False

    # -- values -----------------------------------------------------------------------
    def new_var(self, name: str, lo: int | None = None, hi: int | None = None) -> z3.ArithRef:
        self.fresh += 1
        x = z3.Int(f"{name}!{self.fresh}")
        if lo is not None:
            self.constraints.append(x >= lo)
        if hi is not None:
            self.constraints.append(x <= hi)
        if lo is not None and hi is not None:
            self.sets.declare(x, frozenset(range(lo, hi + 1)))
        return x

    def choice(self, name: str, lo: int, hi: int) -> Val:
        """A select's value: a fresh variable, as a case split over its values when few.

        As an ITE of constants the value keeps every later computation a case split
        over the choice (see _distribute), which the solver handles as finite-domain
        logic instead of arithmetic.
        """
        x = self.new_var(name, lo, hi)
        if hi - lo + 1 > MAX_LEAVES:
            return x
        out: Val = hi
        for value in range(hi - 1, lo - 1, -1):
            out = ite(x == value, value, out)
        return out

    def table(self, name: str, index: Val) -> Val:
        values = self.cn.tables[name]
        if isinstance(index, int):
            if 0 <= index < len(values):
                return values[index]
            return 0  # only ever read under a false guard (short-circuit in the interpreter)
        if self.alg.leaves(index):
            return self._table_cases(name, index)
        self.check_deadline()
        possible = self.sets.values(index)
        if possible is not None:
            return lookup_cases(values, index, possible)
        fn = self.table_fns.get(name)
        if fn is None:
            fn = z3.Function(f"T_{name}", z3.IntSort(), z3.IntSort())
            self.table_fns[name] = fn
            self.constraints.extend(fn(j) == x for j, x in enumerate(values))
        return fn(index)

    def _table_cases(self, name: str, index: z3.ExprRef) -> Val:
        if z3.is_int_value(index):
            return self.table(name, int(index.as_long()))
        return ite(index.arg(0), self._table_cases(name, index.arg(1)),
                   self._table_cases(name, index.arg(2)))

    def slot(self, e: Var | Clock, s: SymState, sels: dict[str, Val]) -> tuple[str, int | Val]:
        """('v'|'c', slot index or symbolic index term)."""
        if isinstance(e, Clock):
            return "c", self.cn.clock_index(e)
        base, size = self.cn.var_slot[e.name]
        if e.index is None:
            return "v", base
        idx = self.eval(e.index, s, sels)
        if isinstance(idx, int):
            if not 0 <= idx < size:
                raise ModelError(f"{e.name}[{idx}] out of range")
            return "v", base + idx
        return "v", (base, size, idx)

    def eval(self, e: Expr, s: SymState, sels: dict[str, Val]) -> Val:
        """The value of e in s, partially evaluated (see the module docstring)."""
        return _SymEval(self, s, sels).walk(e)

    # -- one instant --------------------------------------------------------------------
    def initial(self) -> SymState:
        s = self.cn.initial()
        return SymState(list(s.v), list(s.c), list(s.loc), 0)

    def fire_round(self, s: SymState, k: int, step: int, out: list[SelectRecord]) -> SymState:
        """Process k fires its enabled edge, if any (symbolically: an ITE over its edges)."""
        here = s.loc[k]
        options: list[tuple[Val, SymState]] = []
        for e, guard, ups in self.edges[k]:
            src = self.cn.loc_index[k][e.src]
            at = self.alg.compare("==", here, src)
            if isinstance(at, int) and not at:
                continue
            en = land(at, partial(self.eval, guard, s, {}))
            if isinstance(en, int) and not en:
                continue
            sels: dict[str, Val] = {}
            for sel in e.selects:
                if sel.lo == sel.hi:
                    sels[sel.name] = sel.lo
                else:
                    sels[sel.name] = self.choice(f"{self.procs[k].name}.{e.label}.{sel.name}",
                                                 sel.lo, sel.hi)
            t = s.copy()
            for target, value in ups:
                val = self.eval(value, t, sels)
                kind, where = self.slot(target, t, sels)
                if kind == "c":
                    t.c[where] = val
                elif isinstance(where, tuple):
                    base, size, idx = where
                    for j in range(size):
                        t.v[base + j] = ite(self.alg.compare("==", idx, j), val, t.v[base + j])
                else:
                    t.v[where] = val
            t.loc[k] = self.cn.loc_index[k][e.dst]
            if any(not isinstance(x, int) for x in sels.values()):
                out.append(SelectRecord(step, self.procs[k].name, e.label,
                                        tuple(sels), tuple(sels.values()), en, s.time))
            if isinstance(en, int):
                return t  # the one enabled edge (guards of a process are disjoint)
            options.append((en, t))
        if not options:
            return s
        merged = s
        for en, t in reversed(options):
            merged = merge(en, t, merged)
        return merged

    def enabled_any(self, s: SymState) -> Val:
        out: Val = 0
        for k in range(len(self.procs)):
            for e, guard, _ in self.edges[k]:
                at = self.alg.compare("==", s.loc[k], self.cn.loc_index[k][e.src])
                out = lor(out, land(at, partial(self.eval, guard, s, {})))
        return out

    def delay(self, s: SymState) -> Val:
        best: Val = INF
        for k in range(len(self.procs)):
            bound: Val = INF
            for j in range(len(self.bounds[k]) - 1, -1, -1):
                room: Val = INF
                for ck, b in self.bounds[k][j]:
                    r = self.alg.arith("-", self.eval(b, s, {}), s.c[ck])
                    room = r if isinstance(room, int) and room == INF else self.alg.minimum(room, r)
                at = self.alg.compare("==", s.loc[k], j)
                if isinstance(at, int):
                    if at:
                        bound = room
                        break
                    continue
                bound = ite(at, room, bound)
            best = self.alg.minimum(best, bound)
        return best

    def advance(self, s: SymState, d: Val) -> SymState:
        dd = ite(self.alg.compare("==", d, INF), 0, d)
        t = s.copy()
        t.c = [self.alg.arith("+", x, dd) for x in s.c]
        t.time = self.alg.arith("+", s.time, dd)
        return t

    def check_deadline(self) -> None:
        """Raise OutOfTime past the deadline (between firings and table reads, so a
        step that grows large still stops close to --timeout)."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            from tamodel.engines.results import OutOfTime

            raise OutOfTime

    def step(self, s: SymState, k: int) -> StepResult:
        records: list[SelectRecord] = []
        order = self.cn.priority_order
        for _ in range(self.rounds):
            before = s
            for p in order:
                s = self.fire_round(s, p, k, records)
                if self.cut_every_firing:
                    s = self.cut(s, f"{k}.{p}.{self.fresh}")
                self.check_deadline()
            if s is before or (s.concrete() and before.concrete() and _same(s, before)):
                break
        unstable = self.enabled_any(s)
        d = self.delay(s)
        after = self.advance(s, d)
        return StepResult(s, d, after, records, unstable)

    # -- properties -----------------------------------------------------------------------
    def done(self, s: SymState, k: int) -> Val:
        """Robot k is at its goal (all_reach's goal, no_livelock's progress)."""
        return self.eval(self.goal[k], s, {})

    def bad_state(self, s: SymState, name: str) -> Val:
        """The bad-state property `name` is violated in s (some robot's case holds)."""
        out: Val = 0
        for bad in self.bad[name]:
            out = lor(out, partial(self.eval, bad, s, {}))
        return out

    # -- cut points ------------------------------------------------------------------------
    def cut(self, s: SymState, step: int | str) -> SymState:
        """Replace every symbolic, non-variable value by a fresh variable (equal to it)."""
        t = s.copy()
        for vec, prefix in ((t.v, "v"), (t.c, "c"), (t.loc, "l")):
            for j, x in enumerate(vec):
                vec[j] = self._cut_one(x, f"{prefix}{j}@{step}")
        t.time = self._cut_one(t.time, f"t@{step}")
        return t

    def _cut_one(self, x: Val, name: str) -> Val:
        """Keep constants, variables and small case splits of constants; name the rest.

        A case split over choice conditions (ITE of constants) stays as it is: arithmetic
        and table lookups distribute over its branches and fold to constants, while a
        fresh variable would hide the values and make products nonlinear.
        """
        x = settle(x)
        if isinstance(x, int) or z3.is_const(x):
            return x
        if z3.is_bool(x):
            x = z3.If(x, z3.IntVal(1), z3.IntVal(0))
        if self.alg.leaves(x):
            return x
        fresh = self.new_var(name)
        self.constraints.append(fresh == x)
        possible = self.sets.values(x)
        if possible is not None:
            self.sets.declare(fresh, possible)
        return fresh


def merge(c: Val, a: SymState, b: SymState) -> SymState:
    return SymState(
        [ite(c, x, y) for x, y in zip(a.v, b.v, strict=True)],
        [ite(c, x, y) for x, y in zip(a.c, b.c, strict=True)],
        [ite(c, x, y) for x, y in zip(a.loc, b.loc, strict=True)],
        ite(c, a.time, b.time),
    )


def _same(a: SymState, b: SymState) -> bool:
    return a.v == b.v and a.c == b.c and a.loc == b.loc and a.time == b.time


class _SymEval(Walker[Val]):
    """One expression over a SymState: Python ints where known, Z3 terms where not.

    `&&`/`||` short-circuit (the right operand is built only if the left may let it
    matter), as the interpreter evaluates them; an array read at a symbolic index is a
    case split over the index's possible values.
    """

    def __init__(self, sn: SymbolicNetwork, s: SymState, sels: dict[str, Val]) -> None:
        self.sn, self.s, self.sels = sn, s, sels

    def const(self, e: Const) -> Val:
        return e.value

    def var(self, e: Var) -> Val:
        s = self.s
        _, where = self.sn.slot(e, s, self.sels)
        if not isinstance(where, tuple):
            return s.v[where]
        base, size, idx = where
        possible = self.sn.sets.values(idx) if not self.sn.alg.leaves(idx) else None
        slots = sorted(j for j in possible if 0 <= j < size) if possible else []
        if not slots:
            slots = list(range(size))
        out: Val = s.v[base + slots[-1]]
        for j in reversed(slots[:-1]):
            out = ite(self.sn.alg.compare("==", idx, j), s.v[base + j], out)
        return out

    def clock(self, e: Clock) -> Val:
        return self.s.c[self.sn.cn.clock_index(e)]

    def table(self, e: Table) -> Val:
        return self.sn.table(e.name, self.walk(e.index))

    def sel(self, e: Sel) -> Val:
        return self.sels[e.name]

    def inloc(self, e: InLoc) -> Val:
        cn = self.sn.cn
        k = cn.proc_index[e.process]
        return self.sn.alg.compare("==", self.s.loc[k], cn.loc_index[k][e.location])

    def not_(self, e: Not) -> Val:
        return lnot(self.walk(e.a))

    def ite(self, e: Ite) -> Val:
        c = as_bool(self.walk(e.cond))
        if isinstance(c, int):
            return self.walk(e.then if c else e.other)
        return ite(c, self.walk(e.then), self.walk(e.other))

    def binop(self, e: BinOp) -> Val:
        if e.op == "&&":
            return land(self.walk(e.a), lambda: self.walk(e.b))
        if e.op == "||":
            return lor(self.walk(e.a), lambda: self.walk(e.b))
        a, b = self.walk(e.a), self.walk(e.b)
        if e.op in COMPARE:
            return self.sn.alg.compare(e.op, a, b)
        if e.op in ARITH:
            return self.sn.alg.arith(e.op, a, b)
        raise ModelError(f"cannot evaluate {e!r}")

    def param(self, e: Param) -> Val:
        raise ModelError(f"unsubstituted parameter {e.name}")
