"""Unbounded proofs checked by Z3: the explored state space as an inductive invariant.

Plain k-induction (tamodel.engines.induction) stalls on its step case: from an
arbitrary state the eight rounds of one instant leave Z3 too much to explore. What
makes a step query easy is a strong invariant for its first state, and the explicit
engine knows the reachable states. So a proof is a certificate, checked by Z3:

1. explore the clock-capped state space (tamodel.engines.explicit, unbounded mode);
   a violation found there is a counterexample, replayed as usual;
2. the invariant is "the state is one of the explored ones" (a run's last state
   included: the symbolic relation stays in it);
3. Z3 checks, state by state, over the symbolic transition relation BMC uses
   (tamodel.engines.symbolic, with every choice a solver variable), that no
   successor leaves the set and no bad-state term holds: the initial state is in
   the set, so the set is an inductive invariant (1-induction) and the properties
   hold for ever.

The symbolic relation is an encoding independent of the explorer (which fires the
interpreter's events), so a successor the explorer missed, or a bad state it did
not flag, shows up as a failed check naming the state — never as a wrong proof.
Checking one state at a time keeps every query almost concrete: a step from a
state without choices folds to constants and needs no solver call at all, one
with choices (a back-off length) is a small query. The first version put the
whole set into one query (Houdini over the projections of the set on each pair of
robots, the first frame a disjunction of states): 30 s on follow-2 against 0.19 s
this way, 149 s on corridor-headon, no answer on merge-2 in 300 s.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import z3

from tamodel.engines.explicit import Explorer
from tamodel.engines.induction import PROVABLE, Frame, FreshQueries, Unrolling
from tamodel.engines.results import CheckResult, OutOfTime, PropertyVerdict
from tamodel.engines.symbolic import SymState
from tamodel.engines.values import Val, as_bool, settle, zb
from tamodel.model.model import Model

StateKey = tuple[int, ...]


class InvariantProof(FreshQueries):
    """Explore every state, then have Z3 check that the set is closed and safe."""

    def __init__(self, model: Model, properties: Sequence[str],
                 progress: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.props = list(properties)
        self.progress = progress or (lambda _m: None)

    def check_until(self, bound: int | None = None, timeout: float | None = None,
                    max_states: int | None = None) -> CheckResult:
        """Explore every reachable state (`bound` does not apply); certify the safety
        properties in z3; the others keep the explorer's verdict.

        (no_livelock and all_reach are not safety properties: the explorer decides them
        on the same finite graph — a cycle, a run ending early.)
        """
        t0 = time.monotonic()
        deadline = t0 + timeout if timeout else None
        explorer = Explorer(self.model, self.props, None, unbounded=True,
                            progress=self.progress)
        explorer.collect_states = True
        explored = explorer.check_until(None, timeout, max_states=max_states)
        states = explorer.states
        verdicts = dict(explored.properties)
        todo = [p for p in self.props if p in PROVABLE and verdicts[p].verdict == "proved"]
        stopped = explored.stopped
        if todo:
            self.progress(f"invariant: checking the {len(states)} explored states in z3")
            try:
                failed = self.certify(todo, states, deadline)
            except OutOfTime:
                failed = dict.fromkeys(todo, "z3 ran out of time checking the invariant")
                stopped = "timeout"
            except KeyboardInterrupt:
                failed = dict.fromkeys(todo, "interrupted while checking the invariant")
                stopped = "interrupted"
            for p in todo:
                if p in failed:
                    verdicts[p] = PropertyVerdict(p, "unknown", None, "",
                                                  detail=f"not proved: {failed[p]}")
                else:
                    verdicts[p] = PropertyVerdict(
                        p, "proved", 1, "forever",
                        detail=f"proved: the {len(states)} explored states are an inductive "
                        "invariant of the symbolic relation")
        return CheckResult(verdicts, explored.depth, self.model.horizon, False, "invariant",
                         self.calls, self.solver_s, time.monotonic() - t0, stopped,
                         {"states": len(states)})

    def certify(self, props: list[str], states: set[StateKey],
                 deadline: float | None) -> dict[str, str]:
        """Check every state's successors; return, per property, why it is not proved."""
        u = Unrolling(self.model, props)
        u.sn.cut_every_firing = False  # the states are concrete: terms fold as in BMC
        u.sn.deadline = deadline
        nv, nc = len(u.cn.bounds), u.cn.n_clocks
        if tuple(u.flat(u.capped(u.sn.initial()))) not in states:
            return dict.fromkeys(props, "the initial state is not among the explored ones")
        failed: dict[str, str] = {}
        last = time.monotonic()
        for n, key in enumerate(sorted(states)):
            start = SymState(list(key[:nv]), list(key[nv:nv + nc]), list(key[nv + nc:]), 0)
            res = u.sn.step(start, n)
            frame = Frame(start, res, u.capped(res.after))
            cons = u.new_constraints()
            terms: dict[str, Val] = {p: settle(as_bool(u.bad(frame, p))) for p in props}
            terms["unstable"] = settle(as_bool(res.unstable))
            terms["leaves the set"] = _outside(u.flat(frame.after), states)
            symbolic = [zb(t) for t in terms.values() if not isinstance(t, int)]
            if any(isinstance(t, int) and t for t in terms.values()) or (
                    symbolic and self._sat(cons + [z3.Or(*symbolic)], deadline)):
                for what, term in terms.items():  # something failed: which check
                    if self._holds(term, cons, deadline):
                        why = f"explored state {n}: {_describe(what)}"
                        for p in props if what in ("unstable", "leaves the set") else [what]:
                            failed.setdefault(p, why)
            if time.monotonic() - last > 2.0:
                last = time.monotonic()
                self.progress(f"invariant: {n + 1}/{len(states)} states checked, "
                              f"{self.calls} solver calls")
        return failed

    def _holds(self, term: Val, cons: list[z3.BoolRef], deadline: float | None) -> bool:
        """A bad-state term can be true (a constant, or satisfiable with the step)."""
        return bool(term) if isinstance(term, int) else self._sat(cons + [zb(term)], deadline)

    def _sat(self, constraints: list[z3.BoolRef], deadline: float | None) -> bool:
        r = self.solve(z3.Solver(), constraints, deadline)
        if r is None:
            raise OutOfTime
        return bool(r == z3.sat)


def _outside(flat: Sequence[Val], states: set[StateKey]) -> Val:
    """A term true iff the (partly symbolic) state `flat` is none of `states`."""
    free = [(j, x) for j, x in enumerate(flat) if not isinstance(x, int)]
    if not free:
        return int(tuple(flat) not in states)
    fixed = [(j, x) for j, x in enumerate(flat) if isinstance(x, int)]
    candidates = [s for s in states if all(s[j] == x for j, x in fixed)]
    if not candidates:
        return 1
    return z3.Not(z3.Or(*[z3.And(*[x == s[j] for j, x in free]) for s in candidates]))


def _describe(what: str) -> str:
    if what == "unstable":
        return "an edge is still enabled after the last round of the encoding"
    if what == "leaves the set":
        return ("a successor in the symbolic relation is not among the explored states "
                "(the explorer and the z3 encoding disagree)")
    return f"a bad state for {what} in the symbolic relation that the explorer did not flag"


__all__ = ["InvariantProof"]
