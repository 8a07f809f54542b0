"""Which entries of the model's tables a Promela file prints, and how.

Most tables are small and printed whole. The collision window tables are `LazyValues`:
with timing jitter every crossing time is its own move geometry, and a window table
grows with the square of the geometries (small-merge-any: 16 million entries, each
an exact rational computation of about 0.3 ms). Printing such a table whole is
hours of work and gigabytes of text, so the exporter chooses, per model:

1. **exact**: every lazy table together has at most `FULL_ENTRIES` entries: all are
   computed and printed.
2. **exact where read, conservative elsewhere** (an over-approximation the file's
   header states): an entry is computed when some pair of moves the robots' route
   trees allow (`Body.moves`, with every crossing time in its jitter range) can read
   it — found by substituting the two moves into the pair's own no_collision
   predicate, folding constants, and evaluating the table indices that remain. Every
   other entry holds the value that makes the comparison it sits in true ("the robots
   collide"), found from the polarity of the comparison in the predicate. So a table
   entry the enumeration missed can only give a false alarm, never a false "safe";
   and a false alarm cannot pass unnoticed, because every SPIN counterexample is
   re-run by the interpreter, which reads the exact windows (a disagreement is an
   engine error, reported as `unknown`).
3. **refused** (exit 2) when even the entries that can be read are more than
   `MAX_EXACT_ENTRIES`, with the size and what to change.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from exporters.uppaal_tables import materialize, never_crossing
from tamodel.errors import InputError
from tamodel.model.expr import (
    BinOp,
    Const,
    Expr,
    InLoc,
    Ite,
    Not,
    Rebuild,
    Table,
    Var,
    Walker,
    Window,
    c_div,
    c_mod,
    children,
)
from tamodel.model.model import Body, Model, NoCollision
from tamodel.model.network import ConstTable, LazyValues

FULL_ENTRIES = 60_000  # lazy entries computed in full (an entry is ~3 ms of exact arithmetic)
MAX_EXACT_ENTRIES = 400_000  # lazy entries computed where read, at most


@dataclass(frozen=True)
class PrintedTable:
    """A table as the Promela file holds it: every entry, or the exact entries (index ->
    value) over a conservative default."""

    table: ConstTable
    size: int
    full: list[int] | None
    exact: dict[int, int]
    default: int

    @property
    def lo(self) -> int:
        values = self.full if self.full is not None else [*self.exact.values(), self.default]
        return min(values) if values else 0

    @property
    def hi(self) -> int:
        values = self.full if self.full is not None else [*self.exact.values(), self.default]
        return max(values) if values else 0


@dataclass(frozen=True)
class TablePlan:
    tables: tuple[PrintedTable, ...]
    approximated: tuple[str, ...]  # names of the tables with conservative entries

    @property
    def entries(self) -> int:
        return sum(len(t.full) if t.full is not None else len(t.exact) for t in self.tables)


def plan_tables(model: Model) -> TablePlan:
    tables = model.network.tables
    lazy = [t for t in tables if isinstance(t.values, LazyValues)]
    if sum(len(t.values) for t in lazy) <= FULL_ENTRIES:
        # a crossing entry whose two segments never come close is its "never" value
        # without the per-delta scan (exact: exporters/uppaal_tables.py, which prints the
        # same tables; most entries of a window table are such pairs)
        never = never_crossing(model) if lazy else {}
        return TablePlan(tuple(PrintedTable(t, len(t.values), list(materialize(t, never).values),
                                            {}, 0) for t in tables), ())
    small = {t.name: t for t in tables if not isinstance(t.values, LazyValues)}
    needed = _needed(model, {t.name for t in lazy}, small)
    count = sum(len(v) for v in needed.values())
    if count > MAX_EXACT_ENTRIES:
        biggest = ", ".join(f"{t.name} {len(t.values):,}" for t in
                            sorted(lazy, key=lambda t: -len(t.values))[:2])
        raise InputError(
            model.source, "timing.jitter",
            f"the Promela collision tables need {count:,} exact window entries "
            f"(limit {MAX_EXACT_ENTRIES:,}; tables {biggest})",
            hint="every crossing time within the jitter is its own move geometry, so the "
            "window entries grow with the square of 2*jitter+1: lower timing.jitter, or "
            "check this scenario with tamodel bmc (it reads the windows lazily)")
    polarity = _polarities(model)
    out = []
    for t in tables:
        if not isinstance(t.values, LazyValues):
            out.append(PrintedTable(t, len(t.values), list(t.values), {}, 0))
            continue
        lo, hi = t.value_range()
        sign = polarity.get(t.name)
        if sign is None:
            raise InputError(model.source, "timing.jitter",
                             f"table {t.name} ({len(t.values):,} entries) is too large to print "
                             "and is not read in one direction of a comparison, so no entry "
                             "value is conservative", hint="lower timing.jitter")
        values = t.values
        exact = {j: values[j] for j in sorted(needed.get(t.name, ()))}
        out.append(PrintedTable(t, len(values), None, exact, lo if sign < 0 else hi))
    return TablePlan(tuple(out), tuple(t.table.name for t in out if t.full is None))


# -- which entries a pair of moves can read ------------------------------------------
class _Fold(Rebuild):
    """Substitute known variables and fold constants (`&&`, `||` short-circuit as in C);
    small tables at constant indices are read."""

    def __init__(self, env: dict[Var, int], small: dict[str, ConstTable]) -> None:
        self.env = env
        self.small = small

    def var(self, e: Var) -> Expr:
        hit = self.env.get(e)
        return Const(hit) if hit is not None else super().var(e)

    def table(self, e: Table) -> Expr:
        index = self.walk(e.index)
        t = self.small.get(e.name)
        if t is not None and isinstance(index, Const) and 0 <= index.value < len(t.values):
            return Const(t.values[index.value])
        return Table(e.name, index)

    def binop(self, e: BinOp) -> Expr:
        a = self.walk(e.a)
        if e.op in ("&&", "||") and isinstance(a, Const):
            if (e.op == "&&") == (a.value == 0):
                return Const(0 if e.op == "&&" else 1)
            b = self.walk(e.b)
            return Const(int(b.value != 0)) if isinstance(b, Const) else b
        b = self.walk(e.b)
        if e.op in ("&&", "||") and isinstance(b, Const):
            if (e.op == "&&") == (b.value == 0):
                return BinOp(e.op, a, b)  # a is still evaluated first; keep it
            return a
        if isinstance(a, Const) and isinstance(b, Const):
            return Const(_apply(e.op, a.value, b.value))
        return BinOp(e.op, a, b)

    def not_(self, e: Not) -> Expr:
        a = self.walk(e.a)
        return Const(int(a.value == 0)) if isinstance(a, Const) else Not(a)

    def ite(self, e: Ite) -> Expr:
        c = self.walk(e.cond)
        if isinstance(c, Const):
            return self.walk(e.then if c.value else e.other)
        return Ite(c, self.walk(e.then), self.walk(e.other))


def _apply(op: str, a: int, b: int) -> int:
    if op == "/":
        return c_div(a, b)
    if op == "%":
        return c_mod(a, b)
    ops: dict[str, Callable[[int, int], int]] = {
        "+": lambda x, y: x + y, "-": lambda x, y: x - y, "*": lambda x, y: x * y,
        "==": lambda x, y: int(x == y), "!=": lambda x, y: int(x != y),
        "<": lambda x, y: int(x < y), "<=": lambda x, y: int(x <= y),
        ">": lambda x, y: int(x > y), ">=": lambda x, y: int(x >= y),
    }
    return ops[op](a, b)


def _reads(e: Expr, names: set[str]) -> list[Table]:
    out: list[Table] = []
    if isinstance(e, Table) and e.name in names:
        out.append(e)
    for x in children(e):
        out += _reads(x, names)
    return out


def _conjuncts(e: Expr) -> list[Expr]:
    if isinstance(e, BinOp) and e.op == "&&":
        return _conjuncts(e.a) + _conjuncts(e.b)
    return [e]


def _vars(e: Expr) -> set[Expr]:
    out: set[Expr] = set()
    if isinstance(e, (Var, Table, InLoc, Window)) or type(e).__name__ == "Clock":
        out.add(e)
    for x in children(e):
        out |= _vars(x)
    return out


def _near(pair_bad: Expr, a: Body, b: Body, small: dict[str, ConstTable]
          ) -> Callable[[tuple[int, int], tuple[int, int]], bool]:
    """A fast filter of the pair predicate's top-level conjuncts that read only the two
    robots' source cells (the "within reach" tests): a pair of moves failing it can
    read no table, so the full fold is skipped. Conjuncts reading anything else are left
    to the fold."""
    (ax, ay), (bx, by) = a.source, b.source
    tests = [c for c in _conjuncts(pair_bad) if _vars(c) <= {ax, ay, bx, by}]

    def ok(sa: tuple[int, int], sb: tuple[int, int]) -> bool:
        env = {ax: sa[0], ay: sa[1], bx: sb[0], by: sb[1]}
        for c in tests:
            v = _Fold(env, small).walk(c)
            if isinstance(v, Const) and v.value == 0:
                return False
        return True

    return ok


def _needed(model: Model, lazy: set[str], small: dict[str, ConstTable]) -> dict[str, set[int]]:
    nc = next(p for p in model.properties if isinstance(p, NoCollision))
    sizes = {t.name: len(t.values) for t in model.network.tables}
    out: dict[str, set[int]] = {}
    compiled: dict[Table, Callable[[int, int], int | None]] = {}
    for pair in nc.pairs:
        a, b = nc.bodies[pair.a], nc.bodies[pair.b]
        near = _near(pair.bad, a, b, small)
        close: dict[tuple[tuple[int, int], tuple[int, int]], bool] = {}
        folded: dict[tuple[object, ...], list[Table]] = {}
        for ma in a.moves:
            for mb in b.moves:
                starts = (ma.start, mb.start)
                if starts not in close:
                    close[starts] = near(*starts)
                if not close[starts]:
                    continue
                key = (ma.start, ma.end, mb.start, mb.end)
                reads = folded.get(key)
                if reads is None:
                    env = _env(a, ma.start, ma.end) | _env(b, mb.start, mb.end)
                    reads = folded[key] = _reads(_Fold(env, small).walk(pair.bad), lazy)
                for read in reads:
                    hits = out.setdefault(read.name, set())
                    index = _index_function(read, a.duration, b.duration, small, compiled)
                    size = sizes[read.name]
                    for ta in range(ma.ms_lo, ma.ms_hi + 1):
                        for tb in range(mb.ms_lo, mb.ms_hi + 1):
                            j = index(ta, tb)
                            if j is not None and 0 <= j < size:
                                hits.add(j)
                    if sum(len(v) for v in out.values()) > MAX_EXACT_ENTRIES:
                        return out
    return out


class _IndexSource(Walker[str]):
    """A folded table index as Python source over the two crossing times `ta`, `tb`."""

    def __init__(self, da: Var, db: Var, small: dict[str, ConstTable]) -> None:
        self.da, self.db, self.small = da, db, small
        self.tables: dict[str, object] = {}

    def const(self, e: Const) -> str:
        return str(e.value)

    def var(self, e: Var) -> str:
        if e == self.da:
            return "ta"
        if e == self.db:
            return "tb"
        raise LookupError(e)

    def table(self, e: Table) -> str:
        if e.name not in self.small:
            raise LookupError(e)
        self.tables["t_" + e.name] = self.small[e.name].values
        return f"t_{e.name}[{self.walk(e.index)}]"

    def binop(self, e: BinOp) -> str:
        a, b = self.walk(e.a), self.walk(e.b)
        if e.op == "/":
            return f"c_div({a}, {b})"
        if e.op == "%":
            return f"c_mod({a}, {b})"
        if e.op in ("+", "-", "*"):
            return f"({a} {e.op} {b})"
        raise LookupError(e)


def _index_function(read: Table, da: Var, db: Var, small: dict[str, ConstTable],
                    memo: dict[Table, Callable[[int, int], int | None]]
                    ) -> Callable[[int, int], int | None]:
    """The read's index as a function of the two crossing times (None where it cannot be
    evaluated, e.g. a small table read out of its range: no entry is read there)."""
    hit = memo.get(read)
    if hit is not None:
        return hit
    writer = _IndexSource(da, db, small)
    try:
        body = writer.walk(read.index)
    except LookupError:
        def fold(ta: int, tb: int) -> int | None:
            j = _Fold({da: ta, db: tb}, small).walk(read.index)
            return j.value if isinstance(j, Const) else None
        memo[read] = fold
        return fold
    env: dict[str, object] = {"c_div": c_div, "c_mod": c_mod, **writer.tables}
    raw = eval(f"lambda ta, tb: {body}", env)  # noqa: S307 - our own printed expression

    def safe(ta: int, tb: int) -> int | None:
        try:
            value: int = raw(ta, tb)
        except (IndexError, ArithmeticError):
            return None
        return value

    memo[read] = safe
    return safe


def _env(body: Body, start: tuple[int, int], end: tuple[int, int]) -> dict[Var, int]:
    (fx, fy), (tx, ty) = body.source, body.target
    return {fx: start[0], fy: start[1], tx: end[0], ty: end[1]}


# -- which value of a table entry says "collide" ---------------------------------------
class _Polarity(Walker[None]):
    """For each table, whether a smaller (-1) or a larger (+1) entry makes the predicate
    easier to satisfy (0: both ways, so no value is conservative)."""

    def __init__(self) -> None:
        self.sign: dict[str, int] = {}
        self.positive = True

    def note(self, e: Expr, smaller_is_bad: bool) -> None:
        if isinstance(e, Table):
            s = -1 if smaller_is_bad == self.positive else 1
            if self.sign.get(e.name, s) != s:
                self.sign[e.name] = 0
            else:
                self.sign[e.name] = s
        self.index(e)

    def index(self, e: Expr) -> None:
        for x in children(e):
            self.neutral(x)

    def neutral(self, e: Expr) -> None:
        """A table read outside a one-sided comparison: no value of it is conservative."""
        if isinstance(e, Table):
            self.sign[e.name] = 0
        for x in children(e):
            self.neutral(x)

    def const(self, e: Const) -> None:
        return None

    def var(self, e: Var) -> None:
        return None

    def clock(self, e: Expr) -> None:
        return None

    def param(self, e: Expr) -> None:
        return None

    def sel(self, e: Expr) -> None:
        return None

    def inloc(self, e: InLoc) -> None:
        return None

    def table(self, e: Table) -> None:
        self.neutral(e)

    def binop(self, e: BinOp) -> None:
        if e.op in ("&&", "||"):
            self.walk(e.a)
            self.walk(e.b)
        elif e.op in (">=", ">"):  # x >= T: a smaller T is easier
            self.note(e.b, True)
            self.note(e.a, False)
        elif e.op in ("<=", "<"):
            self.note(e.b, False)
            self.note(e.a, True)
        else:
            self.neutral(e)

    def not_(self, e: Not) -> None:
        self.positive = not self.positive
        self.walk(e.a)
        self.positive = not self.positive

    def ite(self, e: Ite) -> None:
        self.neutral(e)

    def window(self, e: Window) -> None:  # passes through [lo, hi]: smaller lo, larger hi
        self.note(e.lo, True)
        self.note(e.hi, False)


def _polarities(model: Model) -> dict[str, int]:
    nc = next(p for p in model.properties if isinstance(p, NoCollision))
    walker = _Polarity()
    for pair in nc.pairs:
        walker.walk(pair.bad)
    return {name: s for name, s in walker.sign.items() if s != 0}

