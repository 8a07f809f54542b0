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

import operator
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from functools import partial
from typing import Any, TypeAlias

import z3

from tamodel.model.compiled import ModelError, c_div, c_mod, clock_bounds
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
    children,
    substitute,
    substitute_target,
)
from tamodel.model.model import BadState, Deadline, Model, NoCollision, NoCycle
from tamodel.model.network import Edge

Val: TypeAlias = Any  # an int, or a z3.ExprRef (z3 ships no type stubs)
INF = 10**9
DEFAULT_ROUNDS = 8


def is_int(x: Val) -> bool:
    return isinstance(x, int)


def as_bool(x: Val) -> Val:
    """A value as a truth value: Python int 0/1, or a Z3 Bool."""
    if isinstance(x, int):
        return 1 if x else 0
    if z3.is_bool(x):
        return x
    return x != 0


def as_int(x: Val) -> Val:
    if isinstance(x, int):
        return x
    if z3.is_bool(x):
        return z3.If(x, z3.IntVal(1), z3.IntVal(0))
    return x


def z(x: Val) -> z3.ExprRef:
    """A Z3 term for any value (ints become Int constants)."""
    return z3.IntVal(x) if isinstance(x, int) else x


def zb(x: Val) -> z3.BoolRef:
    b = as_bool(x)
    return z3.BoolVal(bool(b)) if isinstance(b, int) else b


def settle(x: Val) -> Val:
    """Simplify a term; a term that simplifies to a value becomes a Python int."""
    if isinstance(x, int):
        return x
    y = z3.simplify(x)
    if z3.is_int_value(y):
        return int(y.as_long())
    if z3.is_true(y):
        return 1
    if z3.is_false(y):
        return 0
    return y


def ite(c: Val, a: Val, b: Val) -> Val:  # noqa: D103
    cb = as_bool(c)
    if isinstance(cb, int):
        return a if cb else b
    if isinstance(a, int) and isinstance(b, int) and a == b:
        return a
    if not isinstance(a, int) and not isinstance(b, int) and a.eq(b):
        return a
    return z3.If(cb, z(as_int(a)), z(as_int(b)))


def _force(b: Val | Callable[[], Val]) -> Val:
    return b() if callable(b) else b


def land(a: Val, b: Val | Callable[[], Val]) -> Val:
    """Short-circuit conjunction (a callable b is only evaluated when a may be true)."""
    x = as_bool(a)
    if isinstance(x, int):
        return as_bool(_force(b)) if x else 0
    y = as_bool(_force(b))
    if isinstance(y, int):
        return x if y else 0
    return z3.And(x, y)


def lor(a: Val, b: Val | Callable[[], Val]) -> Val:
    """Short-circuit disjunction (a callable b is only evaluated when a may be false)."""
    x = as_bool(a)
    if isinstance(x, int):
        return 1 if x else as_bool(_force(b))
    y = as_bool(_force(b))
    if isinstance(y, int):
        return 1 if y else x
    return z3.Or(x, y)


def lnot(a: Val) -> Val:
    x = as_bool(a)
    return (0 if x else 1) if isinstance(x, int) else z3.Not(x)


MAX_LEAVES = 16
# a table read at an index with at most this many possible values becomes a case split
# over them; beyond it, an uninterpreted function with one axiom per entry
MAX_TABLE_CASES = 512


_LEAVES: dict[int, tuple[z3.ExprRef, int]] = {}
_OPS: dict[tuple[str, str, object, object], tuple[Val, Val, Val]] = {}


def reset_caches() -> None:
    """Forget memoized terms (each SymbolicNetwork starts afresh, so memory stays bounded)."""
    _LEAVES.clear()
    _OPS.clear()


def _key(x: Val) -> object:
    return x if isinstance(x, int) else ("t", x.get_id())


def _leaves(x: z3.ExprRef, limit: int = MAX_LEAVES) -> int:
    """Number of constant leaves of an ITE tree of integer constants (0 if it is not one).

    Memoized by term id (the cache holds the term, so the id is not reused): the same
    case splits are asked about again and again while a step is built.
    """
    hit = _LEAVES.get(x.get_id())
    if hit is not None:
        return hit[1]
    n = 0
    if z3.is_int_value(x):
        n = 1
    elif z3.is_app_of(x, z3.Z3_OP_ITE):
        a = _leaves(x.arg(1), limit)
        b = _leaves(x.arg(2), limit) if a else 0
        n = a + b if a and b and a + b <= limit else 0
    _LEAVES[x.get_id()] = (x, n)
    return n


def _int_of(x: z3.ExprRef) -> Val:
    return int(x.as_long()) if z3.is_int_value(x) else x


def _distribute(fn: Callable[[Val, Val], Val], a: Val, b: Val) -> Val | None:
    """fn over an ITE tree of constants, branch by branch (a symbolic union of values).

    Keeping values as small case splits over choice conditions, instead of opaque
    arithmetic terms, lets table lookups and comparisons fold to constants per branch.
    """
    for first in (True, False):
        x = a if first else b
        if isinstance(x, int) or not _leaves(x):
            continue
        if not z3.is_app_of(x, z3.Z3_OP_ITE):
            continue
        c, t, e = x.arg(0), _int_of(x.arg(1)), _int_of(x.arg(2))
        if first:
            return ite(c, fn(t, b), fn(e, b))
        return ite(c, fn(a, t), fn(a, e))
    return None


def _case_split(fn: Callable[[Val, Val], Val], a: Val, b: Val) -> Val | None:
    """fn distributed over small case splits of constants, when a or b is one."""
    if isinstance(a, int) and isinstance(b, int):
        return None
    if (isinstance(a, int) or _leaves(a)) and (isinstance(b, int) or _leaves(b)):
        return _distribute(fn, a, b)
    return None


def _memo(kind: str, op: str, a: Val, b: Val, fn: Callable[[], Val]) -> Val:
    """Symbolic results memoized by operand identity (concrete ones are cheap anyway)."""
    if isinstance(a, int) and isinstance(b, int):
        return fn()
    k = (kind, op, _key(a), _key(b))
    hit = _OPS.get(k)
    if hit is None:
        hit = (a, b, fn())
        _OPS[k] = hit
    return hit[2]


def arith(op: str, a: Val, b: Val) -> Val:
    return _memo("a", op, a, b, lambda: _arith(op, a, b))


def compare(op: str, a: Val, b: Val) -> Val:
    return _memo("c", op, a, b, lambda: _compare(op, a, b))


_RING = {"+": operator.add, "-": operator.sub, "*": operator.mul}
_ORDER = {"==": operator.eq, "!=": operator.ne, "<": operator.lt, "<=": operator.le,
          ">": operator.gt, ">=": operator.ge}


def _arith(op: str, a: Val, b: Val) -> Val:
    d = _case_split(lambda x, y: arith(op, x, y), a, b)
    if d is not None:
        return d
    if isinstance(a, int) and isinstance(b, int):
        if op in _RING:
            return int(_RING[op](a, b))
        return c_div(a, b) if op == "/" else c_mod(a, b)
    x, y = z(as_int(a)), z(as_int(b))
    if op in _RING:
        return _RING[op](x, y)
    # Z3's Int division and modulo floor; every division in the model has operands >= 0
    return x / y if op == "/" else x % y


def _compare(op: str, a: Val, b: Val) -> Val:
    d = _case_split(lambda x, y: compare(op, x, y), a, b)
    if d is not None:
        return d
    if isinstance(a, int) and isinstance(b, int):
        return int(_ORDER[op](a, b))
    return _ORDER[op](z(as_int(a)), z(as_int(b)))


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
        reset_caches()
        self.model = model
        self.n = len(model.robots)
        self.cn = model.compiled
        self.net = model.network
        self.rounds = rounds
        self.constraints: list[z3.BoolRef] = []
        self.fresh = 0
        self.table_fns: dict[str, z3.FuncDeclRef] = {}
        # possible values of solver variables (a declared range, or what a cut names),
        # by term id, the term kept so the id is not reused: see table()
        self.var_values: dict[int, tuple[z3.ExprRef, frozenset[int]]] = {}
        self._values_memo: dict[int, tuple[z3.ExprRef, frozenset[int] | None]] = {}
        self._truth_memo: dict[int, tuple[z3.ExprRef, bool | None]] = {}
        self.procs = self.net.processes
        self.args = [dict(p.args) for p in self.procs]
        self.edges: list[list[tuple[Edge, Expr, list[tuple[Var | Clock, Expr]]]]] = []
        for k, p in enumerate(self.procs):
            inst = []
            for e in p.template.edges:
                guard = substitute(e.guard, self.args[k])
                if _mentions_select(guard):
                    raise ModelError(f"{p.name}: guards must not read select variables")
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
        if lo is not None and hi is not None and hi - lo < MAX_TABLE_CASES:
            self.var_values[x.get_id()] = (x, frozenset(range(lo, hi + 1)))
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
        if _leaves(index):
            return self._table_cases(name, index)
        self.check_deadline()
        possible = self.values(index)
        if possible is not None:
            return _lookup_cases(values, index, possible)
        fn = self.table_fns.get(name)
        if fn is None:
            fn = z3.Function(f"T_{name}", z3.IntSort(), z3.IntSort())
            self.table_fns[name] = fn
            self.constraints.extend(fn(j) == x for j, x in enumerate(values))
        return fn(index)

    def values(self, x: Val) -> frozenset[int] | None:
        """A superset of the values x can take (None: unknown or over MAX_TABLE_CASES).

        Measured on thesis-nonworking-noisy: reading route and visibility tables at
        indices that depend on the scan phases through a full axiomatization (one
        equation per entry, 290,000 in all) took 80 s before the first solver call;
        the indices' possible values are few, so a case split over them replaces it.
        """
        if isinstance(x, int):
            return frozenset((x,))
        hit = self._values_memo.get(x.get_id())
        if hit is not None:
            return hit[1]
        out: frozenset[int] | None = None
        if z3.is_int_value(x):
            out = frozenset((int(x.as_long()),))
        elif z3.is_const(x):
            known = self.var_values.get(x.get_id())
            out = known[1] if known else None
        elif z3.is_app_of(x, z3.Z3_OP_ITE):
            decided = self.truth(x.arg(0))
            if decided is not None:
                out = self.values(x.arg(1) if decided else x.arg(2))
            else:
                a, b = self.values(x.arg(1)), self.values(x.arg(2))
                out = a | b if a is not None and b is not None else None
        elif z3.is_app(x) and x.decl().kind() in _SET_OPS and x.num_args() >= 1:
            parts = [self.values(x.arg(j)) for j in range(x.num_args())]
            if all(p is not None for p in parts):
                op = _SET_OPS[x.decl().kind()]
                acc: frozenset[int] | None = parts[0]
                for p in parts[1:]:
                    assert acc is not None and p is not None
                    if len(acc) * len(p) > MAX_TABLE_CASES * 8:
                        acc = None
                        break
                    acc = frozenset(op(u, w) for u in acc for w in p)
                if acc is not None and x.num_args() == 1:  # unary minus
                    acc = frozenset(-u for u in acc)
                out = acc
        if out is not None and len(out) > MAX_TABLE_CASES:
            out = None
        self._values_memo[x.get_id()] = (x, out)
        return out

    def truth(self, c: z3.ExprRef) -> bool | None:
        """c's value when the value sets decide it (a comparison that every possible
        value satisfies, or none does), else None. Sharpens the sets of ITEs."""
        hit = self._truth_memo.get(c.get_id())
        if hit is not None:
            return hit[1]
        out = self._truth(c)
        self._truth_memo[c.get_id()] = (c, out)
        return out

    def _truth(self, c: z3.ExprRef) -> bool | None:
        if z3.is_true(c) or z3.is_false(c):
            return bool(z3.is_true(c))
        if z3.is_not(c):
            t = self.truth(c.arg(0))
            return None if t is None else not t
        if z3.is_and(c) or z3.is_or(c):
            parts = [self.truth(c.arg(j)) for j in range(c.num_args())]
            decisive = bool(z3.is_or(c))  # a true disjunct decides an Or, a false conjunct an And
            if decisive in parts:
                return decisive
            return None if None in parts else not decisive
        op = _COMPARE_OPS.get(c.decl().kind()) if z3.is_app(c) and c.num_args() == 2 else None
        if op is None or not z3.is_int(c.arg(0)):
            return None
        a, b = self.values(c.arg(0)), self.values(c.arg(1))
        if a is None or b is None or len(a) * len(b) > MAX_TABLE_CASES * 8:
            return None
        seen = {op(u, w) for u in a for w in b}
        return seen.pop() if len(seen) == 1 else None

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
            at = compare("==", here, src)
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
                        t.v[base + j] = ite(compare("==", idx, j), val, t.v[base + j])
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
                at = compare("==", s.loc[k], self.cn.loc_index[k][e.src])
                out = lor(out, land(at, partial(self.eval, guard, s, {})))
        return out

    def delay(self, s: SymState) -> Val:
        best: Val = INF
        for k in range(len(self.procs)):
            bound: Val = INF
            for j in range(len(self.bounds[k]) - 1, -1, -1):
                room: Val = INF
                for ck, b in self.bounds[k][j]:
                    r = arith("-", self.eval(b, s, {}), s.c[ck])
                    room = r if isinstance(room, int) and room == INF else _min(room, r)
                at = compare("==", s.loc[k], j)
                if isinstance(at, int):
                    if at:
                        bound = room
                        break
                    continue
                bound = ite(at, room, bound)
            best = _min(best, bound)
        return best

    def advance(self, s: SymState, d: Val) -> SymState:
        dd = ite(compare("==", d, INF), 0, d)
        t = s.copy()
        t.c = [arith("+", x, dd) for x in s.c]
        t.time = arith("+", s.time, dd)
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
    def point(self, s: SymState, k: int) -> tuple[Val, Val, Val]:
        x, y, d = self.position[k]
        return self.eval(x, s, {}), self.eval(y, s, {}), self.eval(d, s, {})

    def collision(self, a_state: SymState, b_state: SymState, a: int, b: int) -> Val:
        """Robots a and b come closer than the collision distance between the two states.

        Positions are X/D with D constant over the delay; with Q = Da*Db the relative
        positions at the two ends are integer vectors R0, R1 over Q, and the segment
        R0 -> R1 enters the disc |r| < d iff (cases on where the nearest point lies)
        m*|R|^2 < n*Q^2 for an end point, or m*(R0 x W)^2 < n*Q^2*|W|^2 inside.
        """
        d2 = self.distance2[a][b]
        if self.apart(a_state, a, b, d2):
            return 0
        n, m = d2.numerator, d2.denominator
        xa0, ya0, da = self.point(a_state, a)
        xb0, yb0, db = self.point(a_state, b)
        xa1, ya1, _ = self.point(b_state, a)
        xb1, yb1, _ = self.point(b_state, b)
        if all(isinstance(x, int) for x in (xa0, ya0, da, xb0, yb0, db, xa1, ya1, xb1, yb1)):
            return int(_collides_int(xa0, ya0, xb0, yb0, xa1, ya1, xb1, yb1,
                                     da, db, n, m))
        q = arith("*", da, db)
        r0x = arith("-", arith("*", xa0, db), arith("*", xb0, da))
        r0y = arith("-", arith("*", ya0, db), arith("*", yb0, da))
        r1x = arith("-", arith("*", xa1, db), arith("*", xb1, da))
        r1y = arith("-", arith("*", ya1, db), arith("*", yb1, da))
        wx, wy = arith("-", r1x, r0x), arith("-", r1y, r0y)
        lim = arith("*", n, arith("*", q, q))

        def norm2(x: Val, y: Val) -> Val:
            return arith("+", arith("*", x, x), arith("*", y, y))

        dot0 = arith("+", arith("*", r0x, wx), arith("*", r0y, wy))
        dot1 = arith("+", arith("*", r1x, wx), arith("*", r1y, wy))
        cross = arith("-", arith("*", r0x, wy), arith("*", r0y, wx))
        at0 = compare("<", arith("*", m, norm2(r0x, r0y)), lim)
        at1 = compare("<", arith("*", m, norm2(r1x, r1y)), lim)
        inside = compare("<", arith("*", m, arith("*", cross, cross)),
                         arith("*", lim, norm2(wx, wy)))
        return ite(compare(">=", dot0, 0), at0, ite(compare("<=", dot1, 0), at1, inside))

    def apart(self, s: SymState, a: int, b: int, d2: Fraction) -> bool:
        """Robots a and b are too far apart to collide before their next event.

        Over a delay a robot stays in the box of its `from` and `to` cells (it crosses
        between them, or stands at `from`), and those cells do not change; when the
        boxes spanned by every possible value are at least the collision distance
        apart, the exact test (nonlinear once clocks and durations are symbolic) is
        not needed. Measured on thesis-nonworking-noisy: the first step's collision
        query, over ten pairs far apart at the start, got no answer from Z3 in 60 s.
        """
        boxes = []
        for k in (a, b):
            box = []
            body = self.bodies[k]
            for ends in zip(body.source, body.target, strict=True):
                vals: set[int] = set()
                for var in ends:
                    got = self.values(self.eval(var, s, {}))
                    if got is None:
                        return False
                    vals |= got
                box.append((min(vals), max(vals)))
            boxes.append(box)
        gaps = [max(0, lb - ha, la - hb) for (la, ha), (lb, hb) in zip(*boxes, strict=True)]
        return bool(sum(g * g for g in gaps) >= d2)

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
        if _leaves(x):
            return x
        fresh = self.new_var(name)
        self.constraints.append(fresh == x)
        possible = self.values(x)
        if possible is not None:
            self.var_values[fresh.get_id()] = (fresh, possible)
        return fresh


_COMPARE_OPS: dict[int, Callable[[int, int], bool]] = {
    z3.Z3_OP_EQ: operator.eq, z3.Z3_OP_LE: operator.le, z3.Z3_OP_LT: operator.lt,
    z3.Z3_OP_GE: operator.ge, z3.Z3_OP_GT: operator.gt,
}
_SET_OPS: dict[int, Callable[[int, int], int]] = {
    z3.Z3_OP_ADD: operator.add, z3.Z3_OP_SUB: operator.sub, z3.Z3_OP_MUL: operator.mul,
    z3.Z3_OP_UMINUS: operator.add,  # one argument: negated after the fold
}


def _lookup_cases(values: list[int] | tuple[int, ...], index: z3.ExprRef,
                  possible: frozenset[int]) -> Val:
    """values[index] as a case split over the possible indices, grouped by result.

    An index outside the table reads 0, as the interpreter's short-circuit guarantees
    it is only read under a false guard.
    """
    groups: dict[int, list[int]] = {}
    for j in sorted(possible):
        groups.setdefault(values[j] if 0 <= j < len(values) else 0, []).append(j)
    if len(groups) == 1:
        return next(iter(groups))
    ordered = sorted(groups.items(), key=lambda kv: len(kv[1]))
    out: Val = ordered[-1][0]  # the most common result is the default
    for result, where in ordered[:-1]:
        out = ite(z3.Or(*[index == j for j in where]), result, out)
    return out


def merge(c: Val, a: SymState, b: SymState) -> SymState:
    return SymState(
        [ite(c, x, y) for x, y in zip(a.v, b.v, strict=True)],
        [ite(c, x, y) for x, y in zip(a.c, b.c, strict=True)],
        [ite(c, x, y) for x, y in zip(a.loc, b.loc, strict=True)],
        ite(c, a.time, b.time),
    )


def _same(a: SymState, b: SymState) -> bool:
    return a.v == b.v and a.c == b.c and a.loc == b.loc and a.time == b.time


def _min(a: Val, b: Val) -> Val:
    if isinstance(a, int) and isinstance(b, int):
        return min(a, b)
    return ite(compare("<=", a, b), a, b)


def _mentions_select(e: Expr) -> bool:
    return isinstance(e, Sel) or any(_mentions_select(x) for x in children(e))


def _collides_int(xa0: int, ya0: int, xb0: int, yb0: int, xa1: int, ya1: int, xb1: int,
                  yb1: int, da: int, db: int, n: int, m: int) -> bool:
    """Exact integer version of SymbolicNetwork.collision for concrete positions."""
    q = da * db
    r0x, r0y = xa0 * db - xb0 * da, ya0 * db - yb0 * da
    r1x, r1y = xa1 * db - xb1 * da, ya1 * db - yb1 * da
    wx, wy = r1x - r0x, r1y - r0y
    lim = n * q * q
    if r0x * wx + r0y * wy >= 0:
        return m * (r0x * r0x + r0y * r0y) < lim
    if r1x * wx + r1y * wy <= 0:
        return m * (r1x * r1x + r1y * r1y) < lim
    cross = r0x * wy - r0y * wx
    return m * cross * cross < lim * (wx * wx + wy * wy)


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
        possible = self.sn.values(idx) if not _leaves(idx) else None
        slots = sorted(j for j in possible if 0 <= j < size) if possible else []
        if not slots:
            slots = list(range(size))
        out: Val = s.v[base + slots[-1]]
        for j in reversed(slots[:-1]):
            out = ite(compare("==", idx, j), s.v[base + j], out)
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
        return compare("==", self.s.loc[k], cn.loc_index[k][e.location])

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
            return compare(e.op, a, b)
        if e.op in ARITH:
            return arith(e.op, a, b)
        raise ModelError(f"cannot evaluate {e!r}")

    def param(self, e: Param) -> Val:
        raise ModelError(f"unsubstituted parameter {e.name}")
