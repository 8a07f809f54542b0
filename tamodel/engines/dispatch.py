"""Choosing engines for `tamodel bmc` and `tamodel prove` (a small portfolio).

* explicit — exhaustive enumeration of the choice tree; exact, and the fastest
  where choices are few. It decides deterministic scenarios and small ones.
* z3 — the symbolic unrolling (tamodel.engines.bmc); choices become solver
  variables instead of branches. Exact and fast while the run is deterministic;
  with symbolic scan phases it does not get past a few steps on the thesis case
  (docs/performance.md), so `auto` does not pick it for wide choice trees.
* search — seeded random runs of the interpreter (tamodel.engines.search): it can
  only find violations, never prove.

`auto` runs explicit when the choice tree is small enough to finish, else search
(which can only answer "violated" or "unknown"); every verdict names its engine.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from tamodel.engines.bmc import Bmc
from tamodel.engines.explicit import Explorer, default_max_states
from tamodel.engines.results import CheckResult, PropertyVerdict
from tamodel.engines.search import RandomSearch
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
        result = Explorer(model, bounded, horizon, progress=say).check_until(
            depth, timeout, max_states=budget)
        if "no_livelock" in properties:
            # a lasso is a property of all time: look for a cycle in the whole state graph
            left = timeout - (time.monotonic() - started)  # one budget for both explorations
            if left <= 0.05:
                result.properties["no_livelock"] = PropertyVerdict(
                    "no_livelock", "unknown", None, "", detail="timeout before the search "
                    "for a cycle could start")
            else:
                say("no_livelock: exploring the whole (clock-capped) state space for a cycle")
                loops = Explorer(model, ["no_livelock"], None, unbounded=True,
                                 progress=say).check_until(None, left, max_states=budget)
                result.properties["no_livelock"] = loops.properties["no_livelock"]
                result.stopped = result.stopped or loops.stopped
            result.properties = {p: result.properties[p] for p in properties}
        return result
    if engine == "z3":
        say(f"z3 BMC up to {horizon} ms")
        return Bmc(model, properties, horizon, say).check_until(depth, timeout)
    if engine == "search":
        return RandomSearch(model, properties, horizon, say).check_until(None, timeout)
    say("choice tree too wide to enumerate: random search for violations")
    result = RandomSearch(model, properties, horizon, say).check_until(None, timeout)
    for verdict in result.properties.values():
        if verdict.verdict == "unknown":
            verdict.detail += (f"; about {model.choice_size:.1g} choice combinations are "
                               "too many to enumerate, and the z3 unrolling does not finish on "
                               "symbolic phases and jitter at this size (--engine z3 to try)")
    return result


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
