"""Value sets: a superset of the values a symbolic term can take.

A table or array read at a symbolic index becomes a case split over the index's
possible values, and two robots whose possible cells are far apart skip the collision
test. The sets only ever over-approximate (tests/test_symbolic_values.py asks Z3 for a
value outside them); None means unknown or more than MAX_TABLE_CASES values.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence

import z3

from tamodel.engines.values import Val, ite

# a table read at an index with at most this many possible values becomes a case split
# over them; beyond it, an uninterpreted function with one axiom per entry
MAX_TABLE_CASES = 512


class ValueSets:
    """Possible values of terms, memoized by term id (the term kept, so the id is not reused)."""

    def __init__(self) -> None:
        # declared ranges of solver variables, and what a cut names
        self.var_values: dict[int, tuple[z3.ExprRef, frozenset[int]]] = {}
        self._values_memo: dict[int, tuple[z3.ExprRef, frozenset[int] | None]] = {}
        self._truth_memo: dict[int, tuple[z3.ExprRef, bool | None]] = {}

    def declare(self, x: z3.ExprRef, possible: frozenset[int]) -> None:
        """x (a solver variable) only takes values in `possible`."""
        if len(possible) <= MAX_TABLE_CASES:
            self.var_values[x.get_id()] = (x, possible)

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


_COMPARE_OPS: dict[int, Callable[[int, int], bool]] = {
    z3.Z3_OP_EQ: operator.eq, z3.Z3_OP_LE: operator.le, z3.Z3_OP_LT: operator.lt,
    z3.Z3_OP_GE: operator.ge, z3.Z3_OP_GT: operator.gt,
}
_SET_OPS: dict[int, Callable[[int, int], int]] = {
    z3.Z3_OP_ADD: operator.add, z3.Z3_OP_SUB: operator.sub, z3.Z3_OP_MUL: operator.mul,
    z3.Z3_OP_UMINUS: operator.add,  # one argument: negated after the fold
}


def lookup_cases(values: Sequence[int], index: z3.ExprRef,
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
