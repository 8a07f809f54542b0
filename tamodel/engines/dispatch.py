"""Choosing engines for `tamodel bmc` and `tamodel prove` (a small portfolio).

* explicit — exhaustive enumeration of the choice tree; exact, and the fastest
  where choices are few. It decides deterministic scenarios and small ones.
* z3 — the symbolic unrolling (tamodel.engines.bmc); choices become solver
  variables instead of branches. Exact and fast while the run is deterministic;
  with symbolic scan phases it does not get past a few steps on the thesis case
  (docs/performance.md), so `auto` does not pick it for wide choice trees.
* search — seeded random runs of the interpreter: it can only find violations, never
  prove; every violation it finds is a real run of the model (replayed like any
  other counterexample). It is the falsification pass for choice trees far too wide
  to enumerate (5 robots with "any" scan phase and +-50 ms jitter).

`auto` runs explicit when the choice tree is small enough to finish, else search
(which can only answer "violated" or "unknown"); every verdict names its engine.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from tamodel.engines.bmc import Bmc
from tamodel.engines.explicit import Explorer, default_max_states
from tamodel.engines.results import BmcResult, PropertyVerdict, replay_counterexample
from tamodel.simulate import Interpreter, RandomChooser
from tamodel.system import RobotSystem

ENGINES = ("auto", "explicit", "z3", "search")
EXPLICIT_BRANCHING_LIMIT = 1e5


def initial_branching(system: RobotSystem) -> float:
    """A rough size of the choice tree: phase vectors times jitter per move."""
    sc = system.scenario
    size = 1.0
    if sc.laser.phase is None:
        size *= ((sc.laser.rate - 1) // sc.laser.phase_step + 1) ** system.n
    if sc.timing.jitter:
        size *= (2 * sc.timing.jitter + 1) ** min(10, system.n * 2)
    return size


def random_search(system: RobotSystem, properties: Sequence[str], horizon: int,
                  budget_s: float, progress: Callable[[str], None]) -> BmcResult:
    t0 = time.monotonic()
    interp = Interpreter(system)
    found: dict[str, PropertyVerdict] = {}
    seed = 0
    stopped = ""
    try:
        while time.monotonic() - t0 < budget_s and len(found) < len(properties):
            run = interp.run(RandomChooser(seed), horizon, record_steps=False,
                             stop_on=[p for p in properties if p not in found])
            for v in run.violations:
                if v.property in properties and v.property not in found:
                    verdict = replay_counterexample(system, v.property, len(run.trace.choices),
                                                    run.trace.choices, horizon, "search")
                    verdict.detail += f" (random search, seed {seed})"
                    found[v.property] = verdict
                    progress(f"search: {v.property} violated in the run of seed {seed}")
            seed += 1
    except KeyboardInterrupt:  # Ctrl-C: keep what was found, the rest is unknown
        stopped = "interrupted"
    open_props = {p: PropertyVerdict(p, "unknown", None, "",
                                     detail=f"{stopped + ': ' if stopped else ''}"
                                     f"no violation in {seed} random runs")
                  for p in properties if p not in found}
    verdicts = {**open_props, **found}
    return BmcResult({p: verdicts[p] for p in properties}, 0, horizon, False, "search",
                     elapsed_s=time.monotonic() - t0, stopped=stopped, stats={"runs": seed})


def check(system: RobotSystem, properties: Sequence[str], engine: str = "auto",
          timeout: float = 120.0, depth: int | None = None, horizon: int | None = None,
          progress: Callable[[str], None] | None = None,
          max_states: int | None = None) -> BmcResult:
    """Bounded check of `properties` up to the horizon with the chosen engine(s).

    `max_states` bounds the explicit engine's memory (default: default_max_states);
    `timeout` is shared by everything this runs.
    """
    started = time.monotonic()
    say = progress or (lambda _m: None)
    horizon = system.horizon if horizon is None else horizon
    if engine == "explicit" or (engine == "auto"
                                and initial_branching(system) <= EXPLICIT_BRANCHING_LIMIT):
        say(f"explicit exploration of every choice up to {horizon} ms")
        bounded = [p for p in properties if p != "no_livelock"]
        budget = default_max_states(system) if max_states is None else max_states
        result = Explorer(system, bounded, horizon, progress=say).run(
            timeout, max_states=budget, max_depth=depth)
        if "no_livelock" in properties:
            # a lasso is a property of all time: look for a cycle in the whole state graph
            left = timeout - (time.monotonic() - started)  # one budget for both explorations
            if left <= 0.05:
                result.properties["no_livelock"] = PropertyVerdict(
                    "no_livelock", "unknown", None, "", detail="timeout before the search "
                    "for a cycle could start")
            else:
                say("no_livelock: exploring the whole (clock-capped) state space for a cycle")
                loops = Explorer(system, ["no_livelock"], None, unbounded=True,
                                 progress=say).run(left, max_states=budget)
                result.properties["no_livelock"] = loops.properties["no_livelock"]
                result.stopped = result.stopped or loops.stopped
            result.properties = {p: result.properties[p] for p in properties}
        return result
    if engine == "z3":
        say(f"z3 BMC up to {horizon} ms")
        return Bmc(system, properties, horizon, say).run(depth, timeout)
    if engine == "search":
        return random_search(system, properties, horizon, timeout, say)
    say("choice tree too wide to enumerate: random search for violations")
    result = random_search(system, properties, horizon, timeout, say)
    for verdict in result.properties.values():
        if verdict.verdict == "unknown":
            verdict.detail += (f"; about {initial_branching(system):.1g} choice combinations are "
                               "too many to enumerate, and the z3 unrolling does not finish on "
                               "symbolic phases and jitter at this size (--engine z3 to try)")
    return result


PROVE_ENGINES = ("invariant", "explicit", "k-induction")


def prove(system: RobotSystem, properties: Sequence[str], timeout: float = 300.0,
          progress: Callable[[str], None] | None = None, engine: str = "invariant",
          max_states: int | None = None) -> BmcResult:
    """Unbounded proof over the finite (clock-capped) state space.

    invariant (default): exhaustive exploration, then Z3 checks that the explored set
    is an inductive invariant of the symbolic relation (tamodel.engines.invariant);
    explicit: the exploration alone; k-induction: Z3 from an arbitrary state, for
    the safety properties (finds counterexamples, rarely proves).
    """
    say = progress or (lambda _m: None)
    if engine == "k-induction":
        from tamodel.engines.induction import PROVABLE, KInduction

        result = KInduction(system, properties, say).run(timeout)
        for p in properties:
            if p not in PROVABLE:
                result.properties[p] = PropertyVerdict(
                    p, "unknown", None, "", detail="k-induction handles only "
                    + ", ".join(PROVABLE) + " (use --engine explicit)")
        result.properties = {p: result.properties[p] for p in properties}
        return result
    if initial_branching(system) > EXPLICIT_BRANCHING_LIMIT:
        say(f"warning: about {initial_branching(system):.2g} choice combinations; "
            "the proof will likely run out of time")
    budget = default_max_states(system) if max_states is None else max_states
    if engine == "invariant":
        from tamodel.engines.invariant import InvariantProof

        return InvariantProof(system, properties, say).run(timeout, max_states=budget)
    return Explorer(system, properties, None, unbounded=True, progress=say).run(
        timeout, max_states=budget)


__all__ = ["ENGINES", "PROVE_ENGINES", "check", "initial_branching", "prove"]
