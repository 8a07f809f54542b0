"""Choosing engines for `tamodel bmc` and `tamodel prove` (a small portfolio).

* explicit — exhaustive enumeration of the choice tree; exact, and the fastest
  where choices are few. It decides deterministic scenarios and small ones.
* z3 — Z3 with symbolic time, scan phases and jitter as solver variables. First over
  each robot's timed control graph (tamodel.engines.paths: one path per robot, one
  node per controller state, violations asked up to growing time cuts, complete at the
  horizon); when the graphs grow too wide (their per-state time spans merge every
  path), the step unrolling (tamodel.engines.timestamps: every robot unrolled along its
  own decisions, deepened until every run is covered to the horizon) takes over for
  what is open. "holds" is complete for the horizon either way. Where the timing is
  fixed (one phase, no jitter) the older instant-by-instant unrolling
  (tamodel.engines.bmc, the one timeline folded into constants) decides an uncongested
  fleet in a second or two, so it runs first with a tenth of the budget (at most 5 s;
  under `--depth` a quarter, at most 15 s), and the symbolic-time engines (whose spans
  are exact there) take what it leaves open (docs/performance.md).
  no_livelock is proved from the robots' acyclic control graphs, never by a lasso
  search.
* search — seeded random runs of the interpreter (tamodel.engines.search): it can
  only find violations, never prove.

`auto` runs explicit when the choice tree is small enough to finish, else random
search with half the budget (it finds the noisy thesis collisions in seconds) and the
z3 timestamp engine on what is still open; every verdict names its engine.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from tamodel.engines.bmc import Bmc
from tamodel.engines.explicit import Explorer, default_max_states
from tamodel.engines.paths import PathBmc
from tamodel.engines.results import CheckResult, PropertyVerdict, extend_counterexample
from tamodel.engines.robot_facts import FleetFacts, robot_facts
from tamodel.engines.search import RandomSearch
from tamodel.engines.timestamps import TimestampBmc, trees_free
from tamodel.model.model import Model

ENGINES = ("auto", "explicit", "z3", "search")
EXPLICIT_BRANCHING_LIMIT = 1e5


def check(model: Model, properties: Sequence[str], engine: str = "auto",
          timeout: float = 120.0, depth: int | None = None, horizon: int | None = None,
          progress: Callable[[str], None] | None = None,
          max_states: int | None = None) -> CheckResult:
    """Bounded check of `properties` up to the horizon with the chosen engine(s).

    `max_states` bounds the explicit engine's memory (default: default_max_states);
    `timeout` is shared by everything this runs.
    """
    started = time.monotonic()
    say = progress or (lambda _m: None)
    horizon = model.horizon if horizon is None else horizon
    if engine == "explicit" or (engine == "auto"
                                and model.choice_size <= EXPLICIT_BRANCHING_LIMIT):
        say(f"explicit exploration of every choice up to {horizon} ms")
        bounded = [p for p in properties if p != "no_livelock"]
        budget = default_max_states(model) if max_states is None else max_states
        explorer = Explorer(model, bounded, horizon, progress=say)
        result = explorer.check_until(depth, timeout, max_states=budget)
        if "no_livelock" in properties:
            result.properties["no_livelock"] = _livelock(
                model, explorer, result, horizon, timeout - (time.monotonic() - started),
                budget, say)
            result.properties = {p: result.properties[p] for p in properties}
        return result
    if engine == "z3":
        return _z3(model, properties, timeout, depth, horizon, say)
    if engine == "search":
        return RandomSearch(model, properties, horizon, say).check_until(None, timeout)
    say("choice tree too wide to enumerate: random search, then z3 with symbolic time")
    result = RandomSearch(model, properties, horizon, say).check_until(None, timeout / 2)
    open_props = [p for p, v in result.properties.items() if v.verdict == "unknown"]
    left = timeout - (time.monotonic() - started)
    if open_props and left > 0.5:
        proof = symbolic_time(model, open_props, horizon, say, depth, left)
        for p in open_props:
            v = proof.properties[p]
            if v.verdict != "unknown":
                result.properties[p] = v
            else:
                result.properties[p].detail += (
                    f"; about {model.choice_size:.1g} choice combinations are too many to "
                    f"enumerate, and z3 with symbolic time did not finish ({v.detail})")
        result.engine = "search+z3"
    return result


def _livelock(model: Model, explorer: Explorer, result: CheckResult, horizon: int,
              left: float, budget: int, say: Callable[[str], None]) -> PropertyVerdict:
    """no_livelock after the bounded exploration `explorer` made (`result`), with `left`
    seconds of the one budget both share."""
    if explorer.every_run_ends:
        # no run goes on forever, so none repeats a state forever: the cycle search
        # would find none (6 of the z3 differential test's 9 explicit seconds)
        return PropertyVerdict(
            "no_livelock", "proved", None, "forever", detail="proved: every run ends "
            f"before the horizon {horizon} ms (every robot DONE or STUCK, nothing due), "
            f"so no run repeats a state forever ({result.stats['states']} states)")
    if left <= 0.05:
        return PropertyVerdict("no_livelock", "unknown", None, "", detail="timeout before "
                               "the search for a cycle could start")
    # a lasso is a property of all time: look for a cycle in the whole state graph
    say("no_livelock: exploring the whole (clock-capped) state space for a cycle")
    loops = Explorer(model, ["no_livelock"], None, unbounded=True,
                     progress=say).check_until(None, left, max_states=budget)
    result.stopped = result.stopped or loops.stopped
    return loops.properties["no_livelock"]


def symbolic_time(model: Model, properties: Sequence[str], horizon: int,
                  say: Callable[[str], None], depth: int | None, timeout: float
                  ) -> CheckResult:
    """The path engine, then the step unrolling on what it left open as too wide (with
    `depth`, the step unrolling alone: a depth bound is its notion, the paths have none).

    Measured (docs/performance.md): the paths decide random-32-32-10-n4 in 4 s (the
    steps: 86 s) and the differential seeds in 11 s (25 s); thesis-follow-noisy's
    graphs reach 19,339 states of r2 by 8.7 s, where the steps prove it in 6 s."""
    started = time.monotonic()
    if depth is not None:  # a depth bound is the step unrolling's (the paths have none)
        return TimestampBmc(model, properties, horizon, say).check_until(depth, timeout)
    first = PathBmc(model, properties, horizon, say).check_until(None, timeout)
    open_props = [p for p in properties if first.properties[p].verdict == "unknown"]
    left = timeout - (time.monotonic() - started)
    if first.stopped != "too wide" or not open_props or left <= 0.5:
        return first
    second = TimestampBmc(model, open_props, horizon, say).check_until(depth, left)
    return _then(first, second, properties, horizon, started, ("paths", "timestamps"))


def _symbolic_timing(facts: FleetFacts) -> bool:
    """Scan phases or jitter are choices (the timeline is not one fixed sequence)."""
    return facts.jitter > 0 or any(r.phase is None for r in facts.robots)


def _z3(model: Model, properties: Sequence[str], timeout: float, depth: int | None,
        horizon: int, say: Callable[[str], None]) -> CheckResult:
    """`--engine z3`: the symbolic-time engines, after a short instant unrolling where
    the timing is fixed."""
    started = time.monotonic()
    facts = robot_facts(model)
    if _symbolic_timing(facts) or properties == ["no_livelock"]:
        say(f"z3 with symbolic time up to {horizon} ms")
        return symbolic_time(model, properties, horizon, say, depth, timeout)
    # no_livelock and a provable in_free_space (`trees_free`) go to the paths engine
    bounded = [p for p in properties if p != "no_livelock" and not (
        p == "in_free_space" and trees_free(facts))]
    if not bounded:
        return symbolic_time(model, properties, horizon, say, depth, timeout)
    say(f"z3 BMC up to {horizon} ms (fixed timing: the instant unrolling first)")
    # measured (docs/performance.md, session 2026-12-22, 15 s a row): where the instant
    # unrolling wins it is done in a second or two (thesis-working 1.3 s, the paths 3.0 s;
    # thesis-nonworking 1.0 s, 3.3 s), and where it does not the paths now decide
    # (random-32-32-10-n8 in 9 s, n16 in 12 s), so it gets a tenth of the budget, at most
    # 5 s; with a depth bound (its notion of depth) a quarter, at most 15 s
    share = min(5.0, timeout / 10) if depth is None else min(15.0, timeout / 4)
    first = Bmc(model, bounded, horizon, say, pace=depth is None).check_until(depth, share)
    for p in bounded:  # its counterexamples gone on to the horizon may answer others
        v = first.properties[p]
        wanted = [q for q in bounded if first.properties[q].verdict == "unknown"]
        if v.verdict == "violated" and wanted:
            first.properties.update(extend_counterexample(model, v, wanted, horizon,
                                                          "bmc-z3", started + timeout))
    open_props = [p for p in properties
                  if p not in bounded or first.properties[p].verdict == "unknown"]
    if not open_props:
        return first
    left = max(0.5, timeout - (time.monotonic() - started))
    say("z3 with symbolic time for " + ", ".join(open_props))
    second = symbolic_time(model, open_props, horizon, say, depth, left)
    return _then(first, second, properties, horizon, started,
                 ("instant_unrolling", "timestamps"))


def _then(first: CheckResult, second: CheckResult, properties: Sequence[str], horizon: int,
          started: float, names: tuple[str, str]) -> CheckResult:
    """One z3 result of two engines run one after the other: the second's verdicts for
    the properties it was asked, the first's for the others; `names` label their stats."""
    verdicts = {p: second.properties[p] if p in second.properties else first.properties[p]
                for p in properties}
    return CheckResult(verdicts, max(first.depth, second.depth), horizon,
                       first.covered or second.covered, "z3", first.solver_calls +
                       second.solver_calls, first.solver_s + second.solver_s,
                       time.monotonic() - started, second.stopped,
                       {names[0]: first.stats, names[1]: second.stats})


PROVE_ENGINES = ("invariant", "explicit", "k-induction")


def prove(model: Model, properties: Sequence[str], timeout: float = 300.0,
          progress: Callable[[str], None] | None = None, engine: str = "invariant",
          max_states: int | None = None) -> CheckResult:
    """Unbounded proof over the finite (clock-capped) state space.

    invariant (default): exhaustive exploration, then Z3 checks that the explored set
    is an inductive invariant of the symbolic relation (tamodel.engines.invariant);
    explicit: the exploration alone; k-induction: Z3 from an arbitrary state, for
    the safety properties (finds counterexamples, rarely proves).
    """
    say = progress or (lambda _m: None)
    if engine == "k-induction":
        from tamodel.engines.induction import PROVABLE, KInduction

        result = KInduction(model, properties, say).check_until(None, timeout)
        for p in properties:
            if p not in PROVABLE:
                result.properties[p] = PropertyVerdict(
                    p, "unknown", None, "", detail="k-induction handles only "
                    + ", ".join(PROVABLE) + " (use --engine explicit)")
        result.properties = {p: result.properties[p] for p in properties}
        return result
    if model.choice_size > EXPLICIT_BRANCHING_LIMIT:
        say(f"warning: about {model.choice_size:.2g} choice combinations; "
            "the proof will likely run out of time")
    budget = default_max_states(model) if max_states is None else max_states
    if engine == "invariant":
        from tamodel.engines.invariant import InvariantProof

        return InvariantProof(model, properties, say).check_until(None, timeout,
                                                                  max_states=budget)
    return Explorer(model, properties, None, unbounded=True, progress=say).check_until(
        None, timeout, max_states=budget)


__all__ = ["ENGINES", "PROVE_ENGINES", "check", "prove"]
