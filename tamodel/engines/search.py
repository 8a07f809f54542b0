"""Random search: seeded runs of the interpreter, for violations only (`--engine search`).

It can never prove: every violation it finds is a real run of the model (replayed
like any other counterexample), and what it did not find stays unknown. It is the
falsification pass for choice trees far too wide to enumerate (5 robots with "any"
scan phase and +-50 ms jitter).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from tamodel.engines.results import CheckResult, PropertyVerdict, replay_counterexample
from tamodel.model.model import Model
from tamodel.simulate import Interpreter, RandomChooser


class RandomSearch:
    """Seeded runs (seed 0, 1, ...) until every property is violated or the time is up."""

    def __init__(self, model: Model, properties: Sequence[str], horizon: int | None = None,
                 progress: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.props = list(properties)
        self.horizon = model.horizon if horizon is None else horizon
        self.progress = progress or (lambda _m: None)

    def check_until(self, bound: int | None = None, timeout: float | None = None) -> CheckResult:
        """Runs to the horizon (`bound` does not apply) until `timeout` (None: 120 s)."""
        return _search(self.model, self.props, self.horizon,
                       120.0 if timeout is None else timeout, self.progress)


def _search(model: Model, properties: Sequence[str], horizon: int,
            budget_s: float, progress: Callable[[str], None]) -> CheckResult:
    t0 = time.monotonic()
    interp = Interpreter(model)
    found: dict[str, PropertyVerdict] = {}
    seed = 0
    stopped = ""
    try:
        while time.monotonic() - t0 < budget_s and len(found) < len(properties):
            run = interp.run(RandomChooser(seed), horizon, record_steps=False,
                             stop_on=[p for p in properties if p not in found])
            for v in run.violations:
                if v.property in properties and v.property not in found:
                    verdict = replay_counterexample(model, v.property, len(run.trace.choices),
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
    return CheckResult({p: verdicts[p] for p in properties}, 0, horizon, False, "search",
                       elapsed_s=time.monotonic() - t0, stopped=stopped, stats={"runs": seed})
