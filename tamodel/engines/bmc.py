"""Bounded model checking in Z3 (`tamodel bmc`), one instant per step.

The network is unrolled step by step (tamodel.engines.symbolic). At each step every
property still open is asked: can it be violated here? A question whose answer is
already a constant (no choice involved) is answered without the solver. A
violation becomes a counterexample: the solver's model gives the choices (phases,
jitter, back-off lengths), the interpreter re-runs them, and the re-run must show
the same violation — the trace we print is that re-run, so every counterexample
replays by construction (and a disagreement is reported as an engine error).

Coverage: after each step the engine asks whether any run can still be before the
horizon and not finished. When none can, every run up to the horizon has been
explored, and a property that held is *proved for the horizon*; otherwise the
verdict is "no counterexample up to depth N".
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial

import z3

from tamodel.engines.exact_collision import ExactCollision
from tamodel.engines.linear_collision import LinearCollision
from tamodel.engines.results import (
    CheckResult,
    EngineError,
    OutOfTime,
    PropertyVerdict,
    replay_counterexample,
)
from tamodel.engines.symbolic import SelectRecord, SymbolicNetwork, SymState
from tamodel.engines.values import INF, Val, as_bool, land, lnot, lor, settle, zb
from tamodel.model.model import Model
from tamodel.trace import Choice


class Bmc:
    """Incremental BMC of one model; `run` answers the requested properties."""

    def __init__(self, model: Model, properties: Sequence[str],
                 horizon: int | None = None,
                 progress: Callable[[str], None] | None = None,
                 collision: str = "exact", pace: bool = False) -> None:
        self.model = model
        # pace: stop early (stopped "pace") once the model time reached so far says the
        # horizon is out of reach in three times the time given (dispatch's short first
        # try)
        self.pace = pace
        self.props = list(properties)
        self.horizon = model.horizon if horizon is None else horizon
        self.sn = SymbolicNetwork(model)
        self.alg = self.sn.alg
        self.solver = z3.Solver()
        self.n_constraints = 0
        self.selects: list[SelectRecord] = []
        self.progress = progress or (lambda _msg: None)
        self.calls = 0
        self.solver_s = 0.0
        self.history: list[SymState] = []
        # "exact": the polynomial segment test; "linear": precomputed windows (DESIGN §7)
        self.linear = LinearCollision(model, self.sn) if collision == "linear" else None
        self.exact = ExactCollision(self.sn)

    # -- solver -----------------------------------------------------------------------
    def _sync(self) -> None:
        new = self.sn.constraints[self.n_constraints:]
        if new:
            self.solver.add(*new)
            self.n_constraints = len(self.sn.constraints)

    def _check(self, term: Val, deadline: float | None) -> z3.CheckSatResult | None:
        """sat/unsat for `term` under the unrolling; None when the time ran out."""
        t = settle(as_bool(term))
        if isinstance(t, int):
            if not t:
                return z3.unsat
            if not self.selects_in_use():
                return z3.sat
        self._sync()
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.solver.set("timeout", max(1, int(left * 1000)))
        self.calls += 1
        t0 = time.perf_counter()
        r = self.solver.check(zb(t))
        self.solver_s += time.perf_counter() - t0
        return None if r == z3.unknown else r

    def selects_in_use(self) -> bool:
        return bool(self.selects) or bool(self.sn.constraints)

    # -- properties at one step ---------------------------------------------------------
    def _violations(self, state: SymState, delay: Val, after: SymState,
                    k: int) -> dict[str, Val]:
        sn, n = self.sn, self.sn.n
        out: dict[str, Val] = {}
        if "no_collision" in self.props and self.linear is not None:
            out["no_collision"] = self.linear.any(state, delay)
        elif "no_collision" in self.props:
            out["no_collision"] = self.exact.any(state, after)
        for name in sn.bad:
            if name in self.props:
                out[name] = sn.bad_state(state, name)
        if "all_reach" in self.props:
            all_done: Val = 1
            for r in range(n):
                all_done = land(all_done, partial(sn.done, state, r))
            alg = self.alg
            crosses = land(alg.compare("<=", state.time, self.horizon),
                           alg.compare(">", alg.arith("+", state.time, delay), self.horizon))
            out["all_reach"] = land(crosses, lnot(all_done))
        if "no_livelock" in self.props:
            # a quiescent state (every robot DONE or STUCK, nothing due) stutters: the next
            # step repeats it at the same instant, which is the end of the run, not a cycle
            out["no_livelock"] = land(self._lasso(state, k),
                                      lnot(self.alg.compare("==", delay, INF)))
        return out

    def _lasso(self, state: SymState, k: int) -> Val:
        """The state at the end of instant k equals an earlier one (clocks but `now`)."""
        now = self.sn.now_slot
        some_not_done: Val = 0
        for r in range(self.sn.n):
            some_not_done = lor(some_not_done, lnot(self.sn.done(state, r)))
        term: Val = 0
        for old in self.history:
            same: Val = 1
            for x, y in zip(old.v + old.loc, state.v + state.loc, strict=True):
                same = land(same, partial(self.alg.compare, "==", x, y))
            for j, (x, y) in enumerate(zip(old.c, state.c, strict=True)):
                if j != now:
                    same = land(same, partial(self.alg.compare, "==", x, y))
            term = lor(term, same)
        self.history.append(state)
        return land(some_not_done, term)

    # -- the loop -------------------------------------------------------------------------
    def check_until(self, bound: int | None = None, timeout: float | None = None) -> CheckResult:
        """Unroll up to `bound` instants (None: until the horizon is covered)."""
        t_start = time.monotonic()
        deadline = t_start + timeout if timeout else None
        open_props = list(self.props)
        verdicts: dict[str, PropertyVerdict] = {}
        s = self.sn.initial()
        k = 0
        covered = False
        stopped = ""
        last_report = t_start
        limit = bound if bound is not None else 10**7
        try:
            while k < limit and open_props:
                self.sn.deadline = deadline
                res = self.sn.step(s, k)
                self.selects.extend(res.selects)
                unstable = settle(as_bool(res.unstable))
                if not (isinstance(unstable, int) and unstable == 0):
                    r = self._check(unstable, deadline)
                    if r == z3.sat:
                        raise EngineError(f"step {k}: an edge is still enabled after "
                                          f"{self.sn.rounds} rounds; raise the round bound")
                terms = self._violations(res.state, res.delay, res.after, k)
                for name in list(open_props):
                    r = self._check(terms[name], deadline)
                    if r is None:
                        stopped = "timeout"
                        break
                    if r == z3.sat:
                        verdicts[name] = self._counterexample(name, k)
                        open_props.remove(name)
                if stopped:
                    break
                quiescent = self.alg.compare("==", res.delay, INF)
                before_horizon = self.alg.compare("<=", res.after.time, self.horizon)
                live = land(lnot(quiescent), before_horizon)
                r = self._check(live, deadline)
                if r is None:
                    stopped = "timeout"
                    break
                k += 1
                if r == z3.unsat:
                    covered = True
                    break
                s = self.sn.cut(res.after, k)
                now = time.monotonic()
                if now - last_report > 2.0:
                    last_report = now
                    shown = s.time if isinstance(s.time, int) else "symbolic"
                    self.progress(f"depth {k}, model time {shown} ms, {self.calls} solver calls, "
                                  f"{now - t_start:.1f} s")
                if deadline is not None and now > deadline:
                    stopped = "timeout"
                    break
                if self._out_of_pace(s.time, now - t_start, deadline and deadline - t_start):
                    stopped = "pace"
                    break
            else:
                if open_props:
                    stopped = "depth"
        except KeyboardInterrupt:
            stopped = "interrupted"
        except OutOfTime:
            stopped = "timeout"
        elapsed_at_stop = time.monotonic() - t_start
        for name in open_props:
            if stopped in ("timeout", "interrupted"):
                verdicts[name] = PropertyVerdict(name, "unknown", k, "depth",
                                                 detail=f"{stopped} at depth {k}")
            elif stopped == "pace":
                verdicts[name] = PropertyVerdict(
                    name, "unknown", k, "depth", detail=f"model time {s.time} ms after "
                    f"{elapsed_at_stop:.1f} s: too slow to reach the horizon in time")
            elif covered:
                verdicts[name] = PropertyVerdict(name, "holds", k, "horizon",
                                                 detail=f"proved for the horizon {self.horizon} ms "
                                                 f"(every run explored, depth {k})")
            elif name == "all_reach":
                verdicts[name] = PropertyVerdict(name, "unknown", k, "depth",
                                                 detail=f"the horizon lies beyond depth {k}")
            else:
                verdicts[name] = PropertyVerdict(name, "holds", k, "depth",
                                                 detail=f"no counterexample up to depth {k}")
        elapsed = time.monotonic() - t_start
        ordered = {p: verdicts[p] for p in self.props}
        return CheckResult(ordered, k, self.horizon, covered, "z3", self.calls, self.solver_s,
                         elapsed, stopped, {"constraints": len(self.sn.constraints),
                                            "choice_vars": len(self.selects)})

    def _out_of_pace(self, reached: Val, spent: float, budget: float | None) -> bool:
        """With `pace`: after a second, the horizon lies beyond three times the budget at
        the pace so far (solver calls only get slower with depth, so this is generous).
        random-32-32-10-n16: 5.2 of 63.5 s of model time in 2 s, 25 s at that pace, so
        5 s could not finish; warehouse-10-aisles covers its horizon in 1.5 s and
        thesis-working in 1.3 s, which a machine three times slower still keeps."""
        if not self.pace or not budget or not isinstance(reached, int) or reached <= 0:
            return False
        return spent > 1.0 and spent * self.horizon / reached > 3 * budget

    def _counterexample(self, name: str, k: int) -> PropertyVerdict:
        """Read the choices off the model, re-run them, and check the re-run agrees."""
        choices: list[Choice] = []
        if self.selects_in_use():
            model = self.solver.model()
            for rec in self.selects:
                values = rec.chosen(model)
                if values is None:
                    continue
                when = model.eval(z3.IntVal(rec.time) if isinstance(rec.time, int) else rec.time,
                                  model_completion=True).as_long()
                choices.append(Choice(int(when), rec.process, rec.label, values))
        return replay_counterexample(self.model, name, k, choices, self.horizon, "bmc-z3")
