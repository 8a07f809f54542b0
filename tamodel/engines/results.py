"""What every engine answers: verdicts per property, and replayed counterexamples."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from tamodel.model.model import Model
from tamodel.simulate import Interpreter, ListChooser, ReplayError, Run
from tamodel.trace import Choice


class EngineError(Exception):
    """The engine disagrees with the interpreter: a bug in tamodel, never bad input."""


class OutOfTime(Exception):
    """The deadline passed inside an engine's own work (building terms, enumerating one
    instant's branches), where no solver timeout applies."""


@dataclass
class PropertyVerdict:
    name: str
    verdict: str  # holds | violated | unknown
    depth: int | None = None
    scope: str = ""  # "horizon" (proof for the horizon) | "depth" (no cex up to depth)
    time_ms: int | None = None
    detail: str = ""
    robots: tuple[str, ...] = ()
    run: Run | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"verdict": self.verdict, "depth": self.depth}
        if self.scope:
            out["scope"] = self.scope
        if self.time_ms is not None:
            out["time_ms"] = self.time_ms
        if self.detail:
            out["detail"] = self.detail
        if self.robots:
            out["robots"] = list(self.robots)
        return out


@dataclass
class CheckResult:
    """What an engine answers for the properties it was asked: a verdict each, and how far
    it got (depth, horizon coverage, time, why it stopped)."""

    properties: dict[str, PropertyVerdict]
    depth: int
    horizon: int
    covered: bool  # every run explored up to the horizon
    engine: str
    solver_calls: int = 0
    solver_s: float = 0.0
    elapsed_s: float = 0.0
    stopped: str = ""  # "", "timeout", "interrupted", "depth"
    stats: dict[str, Any] = field(default_factory=dict)

    def witness(self, name: str) -> Run | None:
        """The replayed counterexample of a violated property (None when it is not violated)."""
        return self.properties[name].run


@runtime_checkable
class Engine(Protocol):
    """The one shape of every engine (in the manner of pono's prover interface): built on
    a model and the properties to decide, asked to check up to a bound (instants; None
    for as far as it goes) within a timeout. Counterexamples come back in the result,
    replayed by the interpreter (`CheckResult.witness`)."""

    def check_until(self, bound: int | None = None,
                    timeout: float | None = None) -> CheckResult: ...



def replay_counterexample(model: Model, name: str, depth: int, choices: Sequence[Choice],
                          horizon: int, engine: str) -> PropertyVerdict:
    """Re-run an engine's choices in the interpreter; the re-run must show the violation.

    The re-run's trace is the counterexample users get, so every counterexample
    replays by construction; a disagreement is an EngineError (a tamodel bug).
    """
    try:
        run = Interpreter(model).run(ListChooser(choices, strict=True), horizon, engine=engine,
                                      stop_on={name})
    except ReplayError as e:
        raise EngineError(f"{name}: the counterexample does not replay: {e}") from None
    hits = [v for v in run.violations if v.property == name]
    if not hits:
        raise EngineError(f"{name}: {engine} found a violation at depth {depth} that the "
                          "interpreter does not reproduce")
    v = hits[0]
    return PropertyVerdict(name, "violated", depth, "", v.time_ms, v.detail, v.robots, run)


def extend_counterexample(model: Model, found: PropertyVerdict, props: Sequence[str],
                          horizon: int, engine: str, deadline: float | None = None
                          ) -> dict[str, PropertyVerdict]:
    """The other properties of `props` that the run of a counterexample violates when it
    goes on to the horizon in the interpreter (the choices it does not record take their
    first option): a real run of the model, so each such violation is a counterexample
    too (a stuck robot is never DONE; a collision run goes on into a deadlock). Each
    comes with its own run, stopped at its violation."""
    assert found.run is not None
    if not props:  # nothing left to answer: no second run (n16's was 1.5 s)
        return {}
    choices = found.run.trace.choices
    interpreter = Interpreter(model)
    whole = interpreter.run(ListChooser(choices, strict=False), horizon, engine=engine,
                            stop_on=(), deadline=deadline)
    out = {}
    for name in props:
        if not any(v.property == name for v in whole.violations):
            continue
        run = interpreter.run(ListChooser(choices, strict=False), horizon, engine=engine,
                              stop_on={name}, deadline=deadline)
        v = next(v for v in run.violations if v.property == name)
        out[name] = PropertyVerdict(name, "violated", found.depth, "", v.time_ms,
                                    f"{v.detail} (the {found.name} counterexample, run on "
                                    "to the horizon)", v.robots, run)
    return out


def record_counterexample(model: Model, found: PropertyVerdict,
                          verdicts: dict[str, PropertyVerdict], open_props: list[str],
                          horizon: int, engine: str, deadline: float | None) -> None:
    """Record `found` and take it off `open_props`, then let its run, gone on to the
    horizon, answer the others it violates (`extend_counterexample`); in place."""
    verdicts[found.name] = found
    open_props.remove(found.name)
    more = extend_counterexample(model, found, open_props, horizon, engine, deadline)
    verdicts.update(more)
    open_props[:] = [p for p in open_props if p not in more]
