"""And and Or straight on Z3's C API, for formula building.

The timestamp engine builds hundreds of thousands of small terms; z3py's `And`/`Or`
spend ~80 µs each on argument coercion and probe checks, ten times the C call
(measured: 30,000 three-argument `And`s in 2.4 s against 0.24 s). These build the
same ASTs (`fast_and(a, b).eq(z3.And(a, b))`) for arguments that are already Z3 terms
of the right sort, which is all the engine passes.
"""

from __future__ import annotations

import z3

_CTX = z3.main_ctx()
_TRUE = z3.BoolVal(True)
_FALSE = z3.BoolVal(False)


def _array(args: tuple[z3.ExprRef, ...]) -> object:
    """A C array of the terms' ASTs, as the Z3_mk_* calls take it."""
    arr = (z3.Ast * len(args))()
    for i, a in enumerate(args):
        arr[i] = a.as_ast()
    return arr


def _nary(mk: object, unit: z3.BoolRef, args: tuple[z3.BoolRef | bool, ...]) -> z3.BoolRef:
    terms = tuple(z3.BoolVal(a) if isinstance(a, bool) else a for a in args)
    if not terms:
        return unit
    if len(terms) == 1:
        return terms[0]
    assert callable(mk)
    return z3.BoolRef(mk(_CTX.ref(), len(terms), _array(terms)), _CTX)


def fast_and(*args: z3.BoolRef | bool) -> z3.BoolRef:
    return _nary(z3.Z3_mk_and, _TRUE, args)


def fast_or(*args: z3.BoolRef | bool) -> z3.BoolRef:
    return _nary(z3.Z3_mk_or, _FALSE, args)
