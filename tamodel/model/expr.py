"""The model's expression language: a small typed AST, printable and encodable.

Expressions are plain frozen data so that every backend can walk them: the
interpreter compiles them to Python, the BMC engine to Z3 terms, the exporters print
them in UPPAAL's or Promela's syntax. Values are integers; booleans are the
integers 0/1 as in UPPAAL and Promela. Python operators build nodes (``a + b``);
comparisons use methods (``a.eq(b)``, ``a.le(b)``) so that ``==`` stays structural
equality and nodes remain hashable.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Union

ExprLike = Union["Expr", int, bool]

ARITH = ("+", "-", "*", "/", "%")
COMPARE = ("==", "!=", "<", "<=", ">", ">=")
LOGIC = ("&&", "||")


def lift(x: ExprLike) -> Expr:
    """Turn a Python int/bool into a constant node; leave nodes alone."""
    if isinstance(x, Expr):
        return x
    if isinstance(x, bool):
        return Const(int(x))
    if isinstance(x, int):
        return Const(x)
    raise TypeError(f"not an expression: {x!r}")


class Expr:
    """Base class of expression nodes (operators build new nodes)."""

    __slots__ = ()

    def __add__(self, o: ExprLike) -> Expr:
        return BinOp("+", self, lift(o))

    def __radd__(self, o: ExprLike) -> Expr:
        return BinOp("+", lift(o), self)

    def __sub__(self, o: ExprLike) -> Expr:
        return BinOp("-", self, lift(o))

    def __rsub__(self, o: ExprLike) -> Expr:
        return BinOp("-", lift(o), self)

    def __mul__(self, o: ExprLike) -> Expr:
        return BinOp("*", self, lift(o))

    def __rmul__(self, o: ExprLike) -> Expr:
        return BinOp("*", lift(o), self)

    def __floordiv__(self, o: ExprLike) -> Expr:
        """Integer division of non-negative operands (UPPAAL/C truncate; we only divide >= 0)."""
        return BinOp("/", self, lift(o))

    def __mod__(self, o: ExprLike) -> Expr:
        return BinOp("%", self, lift(o))

    def __neg__(self) -> Expr:
        return BinOp("-", Const(0), self)

    def eq(self, o: ExprLike) -> Expr:
        return BinOp("==", self, lift(o))

    def ne(self, o: ExprLike) -> Expr:
        return BinOp("!=", self, lift(o))

    def lt(self, o: ExprLike) -> Expr:
        return BinOp("<", self, lift(o))

    def le(self, o: ExprLike) -> Expr:
        return BinOp("<=", self, lift(o))

    def gt(self, o: ExprLike) -> Expr:
        return BinOp(">", self, lift(o))

    def ge(self, o: ExprLike) -> Expr:
        return BinOp(">=", self, lift(o))


@dataclass(frozen=True, slots=True)
class Const(Expr):
    value: int


@dataclass(frozen=True, slots=True)
class Var(Expr):
    """A scalar integer variable, or element `index` of an integer array variable."""

    name: str
    index: Expr | None = None


@dataclass(frozen=True, slots=True)
class Clock(Expr):
    """A clock (element `index` of a clock array when given); reads as elapsed ms."""

    name: str
    index: Expr | None = None


@dataclass(frozen=True, slots=True)
class Table(Expr):
    """Element `index` of a constant integer table."""

    name: str
    index: Expr


@dataclass(frozen=True, slots=True)
class Param(Expr):
    """A template parameter (the robot index a process was instantiated for)."""

    name: str


@dataclass(frozen=True, slots=True)
class Sel(Expr):
    """A value chosen by an edge's `select` (bound only on that edge)."""

    name: str


@dataclass(frozen=True, slots=True)
class BinOp(Expr):
    op: str
    a: Expr
    b: Expr


@dataclass(frozen=True, slots=True)
class Not(Expr):
    a: Expr


@dataclass(frozen=True, slots=True)
class Ite(Expr):
    cond: Expr
    then: Expr
    other: Expr


@dataclass(frozen=True, slots=True)
class InLoc(Expr):
    """True while process `process` is in location `location` (for properties)."""

    process: str
    location: str


TRUE = Const(1)
FALSE = Const(0)


def And(*xs: ExprLike) -> Expr:
    """Conjunction; constant-folds TRUE/FALSE so builders can write it freely."""
    items = [lift(x) for x in xs]
    if any(x == FALSE for x in items):
        return FALSE
    items = [x for x in items if x != TRUE]
    if not items:
        return TRUE
    out = items[0]
    for x in items[1:]:
        out = BinOp("&&", out, x)
    return out


def Or(*xs: ExprLike) -> Expr:
    """Disjunction with the same constant folding as And."""
    items = [lift(x) for x in xs]
    if any(x == TRUE for x in items):
        return TRUE
    items = [x for x in items if x != FALSE]
    if not items:
        return FALSE
    out = items[0]
    for x in items[1:]:
        out = BinOp("||", out, x)
    return out


def ite(c: ExprLike, a: ExprLike, b: ExprLike) -> Expr:
    return Ite(lift(c), lift(a), lift(b))


def neg(a: ExprLike) -> Expr:
    x = lift(a)
    if x == TRUE:
        return FALSE
    if x == FALSE:
        return TRUE
    return Not(x)


def any_of(xs: Iterable[ExprLike]) -> Expr:
    return Or(*xs)


def all_of(xs: Iterable[ExprLike]) -> Expr:
    return And(*xs)


def children(e: Expr) -> tuple[Expr, ...]:
    """Direct sub-expressions, for generic walks (free variables, printers)."""
    if isinstance(e, BinOp):
        return (e.a, e.b)
    if isinstance(e, Not):
        return (e.a,)
    if isinstance(e, Ite):
        return (e.cond, e.then, e.other)
    if isinstance(e, (Var, Clock)):
        return (e.index,) if e.index is not None else ()
    if isinstance(e, Table):
        return (e.index,)
    return ()


def substitute_target(t: Var | Clock, params: dict[str, int]) -> Var | Clock:
    """substitute() for an assignment target, keeping its type."""
    index = substitute(t.index, params) if t.index is not None else None
    return Var(t.name, index) if isinstance(t, Var) else Clock(t.name, index)


def substitute(e: Expr, params: dict[str, int]) -> Expr:
    """Replace template parameters by constants (instantiating a template)."""
    if isinstance(e, Param):
        return Const(params[e.name]) if e.name in params else e
    if isinstance(e, BinOp):
        return BinOp(e.op, substitute(e.a, params), substitute(e.b, params))
    if isinstance(e, Not):
        return Not(substitute(e.a, params))
    if isinstance(e, Ite):
        return Ite(
            substitute(e.cond, params), substitute(e.then, params), substitute(e.other, params)
        )
    if isinstance(e, Var):
        return Var(e.name, substitute(e.index, params) if e.index is not None else None)
    if isinstance(e, Clock):
        return Clock(e.name, substitute(e.index, params) if e.index is not None else None)
    if isinstance(e, Table):
        return Table(e.name, substitute(e.index, params))
    return e
