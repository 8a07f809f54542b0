"""Unbounded proofs by k-induction in Z3 (`tamodel prove --engine k-induction`).

It uses the transition relation of `tamodel.engines.symbolic` (one instant's
events, then the delay) on a *fully symbolic* first state: every variable, clock
and location is a solver variable in its declared range, satisfying its location's
invariant. Global time is dropped and clocks are capped just above the largest
constant they are compared with, as in the explicit engine's unbounded mode, so
the relation is exact on every reachable state. no_collision uses the linear
precomputed collision windows (tamodel.engines.linear_collision); the exact
polynomial test would make every query nonlinear.

For k = 0, 1, ... (pono's `kinduction.cpp` is the model):
  base — a path of k steps from the initial state to a bad state: a
  counterexample, replayed in the interpreter;
  step — k good steps from any state on a simple path (no state repeated), then
  a bad one. When this is unsat the properties hold for ever.

Status (docs/performance.md): the base case is quick, the step case is not — on
follow-2 (48 reachable states) the k = 1 step query alone takes minutes, so this
engine finds counterexamples but does not yet prove. A Spacer (CHC) encoding of the
same relation fared no better. `prove` by default strengthens the induction with
the explored state space instead (tamodel.engines.invariant).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import z3

from tamodel.engines.explicit import clock_cap
from tamodel.engines.linear_collision import LinearCollision
from tamodel.engines.results import (
    CheckResult,
    EngineError,
    OutOfTime,
    PropertyVerdict,
    replay_counterexample,
)
from tamodel.engines.symbolic import StepResult, SymbolicNetwork, SymState
from tamodel.engines.values import Val, ite, lor, zb
from tamodel.model.model import Model
from tamodel.simulate import Interpreter
from tamodel.trace import Choice

PROVABLE = ("no_collision", "no_stuck", "in_free_space")


@dataclass
class Frame:
    start: SymState  # frame 0: solver variables; later: the previous frame's `after`
    step: StepResult
    after: SymState  # after the delay, clocks capped: the next frame's start


class Unrolling:
    """Frames of the fully symbolic transition relation, and the bad-state terms."""

    def __init__(self, model: Model, properties: Sequence[str]) -> None:
        self.model = model
        self.props = list(properties)
        self.sn = SymbolicNetwork(model)
        self.alg = self.sn.alg
        self.sn.cut_every_firing = True
        self.cn = self.sn.cn
        self.cap = clock_cap(model)
        self.now = self.sn.now_slot
        self.collide = LinearCollision(model, self.sn) if "no_collision" in self.props else None
        self.frames: list[Frame] = []
        self.n_sent = 0

    # -- states ---------------------------------------------------------------------
    def fresh(self, tag: str) -> SymState:
        """A state of solver variables with their ranges and the location invariants."""
        cn, sn = self.cn, self.sn
        names = [name for name, (_, size) in cn.var_slot.items() for _ in range(size)]
        v: list[Val] = [sn.new_var(f"{nm}.{j}@{tag}", lo, hi)
                        for j, (nm, (lo, hi)) in enumerate(zip(names, cn.bounds, strict=True))]
        c: list[Val] = [0 if j == self.now else sn.new_var(f"c{j}@{tag}", 0, self.cap)
                        for j in range(cn.n_clocks)]
        loc: list[Val] = [sn.new_var(f"loc{k}@{tag}", 0, len(cn.loc_index[k]) - 1)
                          for k in range(len(cn.loc_index))]
        s = SymState(v, c, loc, 0)
        for k, per_loc in enumerate(sn.bounds):
            for j, bounds in enumerate(per_loc):
                for ck, bound in bounds:
                    inv = lor(self.alg.compare("!=", loc[k], j),
                              self.alg.compare("<=", c[ck], sn.eval(bound, s, {})))
                    sn.constraints.append(zb(inv))
        return s

    def initial_is(self, s: SymState) -> z3.BoolRef:
        init = self.sn.initial()
        eqs = [x == y for x, y in zip(s.v + s.loc, init.v + init.loc, strict=True)]
        eqs += [x == 0 for j, x in enumerate(s.c) if j != self.now]
        return z3.And(*eqs)

    def capped(self, after: SymState) -> SymState:
        c = [0 if j == self.now else ite(self.alg.compare(">", x, self.cap), self.cap, x)
             for j, x in enumerate(after.c)]
        return SymState(list(after.v), c, list(after.loc), 0)

    def extend(self) -> Frame:
        """Add the frame after the last one (the first frame is an arbitrary state).

        Later frames are not given ranges or invariants of their own: valid, but
        measured on follow-2 they turned a 0.4 s query into one Z3 did not finish.
        """
        k = len(self.frames)
        start = self.frames[-1].after if self.frames else self.fresh("0")
        res = self.sn.step(start, k)
        frame = Frame(start, res, self.capped(res.after))
        self.frames.append(frame)
        return frame

    @staticmethod
    def flat(s: SymState) -> list[Val]:
        return s.v + s.c + s.loc

    def bad(self, frame: Frame, name: str) -> Val:
        s = frame.step.state
        if name == "no_collision":
            assert self.collide is not None
            return self.collide.any(s, frame.step.delay)
        return self.sn.bad_state(s, name)

    def distinct(self, i: int, j: int) -> z3.BoolRef:
        a, b = self.frames[i].start, self.frames[j].start
        return z3.Or(*[zb(self.alg.compare("!=", x, y)) for x, y in
                       zip(self.flat(a), self.flat(b), strict=True)
                       if not (isinstance(x, int) and isinstance(y, int))])

    def new_constraints(self) -> list[z3.BoolRef]:
        out = self.sn.constraints[self.n_sent:]
        self.n_sent = len(self.sn.constraints)
        return out

    def choices(self, model: z3.ModelRef, upto: int) -> list[Choice]:
        """The choices the model makes, in order (frames carry no time: -1)."""
        return [Choice(-1, rec.process, rec.label, values)
                for f in self.frames[:upto + 1] for rec in f.step.selects
                if (values := rec.chosen(model)) is not None]


def counterexample(model: Model, name: str, depth: int, choices: list[Choice],
                   engine: str) -> PropertyVerdict:
    """Replay a solver path: its choices in order, then on until the violation shows.

    The solver's frames carry no absolute time (it is dropped), so the choices are
    matched in order; a collision flagged when two crossings begin is reached a few
    instants later. The interpreter's run is then replayed strictly, as every
    engine's counterexample is.
    """
    queue = list(choices)

    class InOrder:
        def choose(self, t: int, process: str, label: str, names: Sequence[str],
                   options: Sequence[tuple[int, ...]]) -> int:
            if queue and (queue[0].process, queue[0].label) == (process, label):
                c = queue.pop(0)
                wanted = tuple(c.values[nm] for nm in names)
                if wanted in options:
                    return list(options).index(wanted)
            return 0

    horizon = 10**9
    run = Interpreter(model).run(InOrder(), horizon, engine=engine, stop_on={name})
    if not any(v.property == name for v in run.violations):
        raise EngineError(f"{name}: {engine} found a path to a bad state at depth {depth} "
                          "that the interpreter does not reproduce")
    end = max((v.time_ms for v in run.violations if v.property == name), default=0)
    return replay_counterexample(model, name, depth, run.trace.choices,
                                 max(model.horizon, end + 1), engine)


class FreshQueries:
    """Solver queries each given a new solver, counted and timed, under one deadline."""

    calls = 0
    solver_s = 0.0

    def solve(self, solver: z3.Solver, constraints: list[z3.BoolRef],
              deadline: float | None) -> z3.CheckSatResult | None:
        """sat or unsat; None when the deadline has passed or Z3 answers unknown."""
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            solver.set("timeout", max(1, int(left * 1000)))
        solver.add(*constraints)
        self.calls += 1
        t = time.perf_counter()
        r = solver.check()
        self.solver_s += time.perf_counter() - t
        return None if r == z3.unknown else r


class KInduction(FreshQueries):
    def __init__(self, model: Model, properties: Sequence[str],
                 progress: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.props = [p for p in properties if p in PROVABLE]
        self.progress = progress or (lambda _m: None)

    def check_until(self, bound: int | None = None, timeout: float | None = None) -> CheckResult:
        """k-induction for k = 0, 1, ... up to `bound` (None: until the timeout)."""
        max_k = bound if bound is not None else 10**6
        t0 = time.monotonic()
        deadline = t0 + timeout if timeout else None
        verdicts: dict[str, PropertyVerdict] = {}
        open_props = list(self.props)
        k = 0
        stopped = ""
        try:
            while open_props and k < max_k and not stopped:
                got, k, stopped = self._attempt(open_props, deadline, max_k)
                verdicts.update(got)
                open_props = [p for p in open_props if p not in got]
        except KeyboardInterrupt:
            stopped = "interrupted"
        for name in open_props:
            verdicts[name] = PropertyVerdict(name, "unknown", k, "depth",
                                             detail=f"k-induction: not proved, "
                                             f"{stopped or 'k limit'} at k = {k} "
                                             f"(no counterexample up to depth {k})")
        return CheckResult({p: verdicts[p] for p in self.props}, k, self.model.horizon,
                         False, "k-induction", self.calls, self.solver_s,
                         time.monotonic() - t0, stopped, {})

    def _check(self, constraints: list[z3.BoolRef],
               deadline: float | None) -> tuple[z3.CheckSatResult | None, z3.ModelRef | None]:
        """One query, solved from scratch by the `qflia` tactic.

        Z3's incremental solver skips the preprocessing (equation solving, ITE
        elimination) that these fully symbolic frames need: measured on follow-2, an
        arbitrary-state query took over 20 s incrementally and 0.4 s with the tactic.
        """
        solver = z3.Tactic("qflia").solver()
        r = self.solve(solver, constraints, deadline)
        return r, solver.model() if r == z3.sat else None

    def _attempt(self, props: list[str], deadline: float | None,
                 max_k: int) -> tuple[dict[str, PropertyVerdict], int, str]:
        """Induct on the conjunction of `props` until a proof, a counterexample or the end."""
        u = Unrolling(self.model, props)
        cons: list[z3.BoolRef] = []
        good: list[z3.BoolRef] = []
        simple: list[z3.BoolRef] = []
        init: z3.BoolRef | None = None
        k = 0
        u.sn.deadline = deadline
        try:
            while k < max_k:
                frame = u.extend()
                terms = {p: zb(u.bad(frame, p)) for p in props}
                cons += u.new_constraints()
                if init is None:
                    init = u.initial_is(frame.start)
                bad = z3.Or(*terms.values())
                # base: a path from the initial state, good so far, bad now
                r, model = self._check(cons + good + [init, bad], deadline)
                if r is None:
                    return {}, k, "timeout"
                if model is not None:
                    found = {}
                    for p, term in terms.items():
                        if z3.is_true(model.eval(term, model_completion=True)):
                            found[p] = counterexample(self.model, p, k,
                                                      u.choices(model, k), "k-induction")
                    return found, k, ""
                # step: k good frames from any state on a simple path, then a bad one
                simple += [u.distinct(j, k) for j in range(k)]
                r, _ = self._check(cons + good + simple + [bad], deadline)
                if r is None:
                    return {}, k, "timeout"
                if r == z3.unsat:
                    return {p: PropertyVerdict(p, "proved", k, "forever",
                                               detail=f"proved by k-induction, k = {k}")
                            for p in props}, k, ""
                good.append(z3.Not(bad))
                k += 1
                self.progress(f"k-induction: k = {k}, {self.calls} solver calls, "
                              f"{self.solver_s:.1f} s in the solver")
        except OutOfTime:
            return {}, k, "timeout"
        return {}, k, "k limit"


__all__ = ["PROVABLE", "FreshQueries", "KInduction", "Unrolling"]
