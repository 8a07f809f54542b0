"""The value sets the symbolic relation computes for its terms (ValueSets.values).

They decide how a table is read at a symbolic index and when two robots are too far
apart for the exact collision test, so they must contain every value a term can
take: for each symbolic state value with a value set, Z3 must find no model of the
unrolling where the value lies outside it.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import z3

from tamodel.engines.bmc import Bmc
from tamodel.engines.exact_collision import apart
from tamodel.engines.symbolic import SymState
from tamodel.scenario_loader import load_scenario
from tamodel.system import build_system

ROOT = Path(__file__).resolve().parent.parent


def symbolic_values(s: SymState) -> list[z3.ExprRef]:
    return [x for x in s.v + s.c + s.loc if not isinstance(x, int)]


@pytest.mark.parametrize(("name", "steps"), [("small-merge-any", 1),
                                             ("small-corridor-yield", 40)])
def test_value_sets_contain_every_value_the_solver_allows(name: str, steps: int) -> None:
    bmc = Bmc(build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml")).model, [])
    sn = bmc.sn
    s = sn.initial()
    checked = 0
    for k in range(steps):
        res = sn.step(s, k)
        s = res.after
        solver = z3.Solver()
        solver.add(*sn.constraints)
        for x in symbolic_values(res.state):
            possible = sn.sets.values(x)
            if possible is None:
                continue
            checked += 1
            outside = z3.And(*[x != v for v in possible])
            assert solver.check(outside) == z3.unsat, (k, x, sorted(possible))
    assert checked > 0


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # the worker that builds it
def test_far_apart_robots_skip_the_exact_collision_test() -> None:
    """thesis-nonworking-noisy's first instant has symbolic phases, and its robots start
    at least ten cells apart: most pairs must be found apart from their value sets (the
    value sets over-approximate, so not necessarily all)."""
    system = build_system(load_scenario(ROOT / "scenarios" / "thesis-nonworking-noisy.yaml"))
    sn = Bmc(system.model, []).sn
    state = sn.step(sn.initial(), 0).state
    assert not state.concrete()
    pairs = [(a, b) for a in range(system.n) for b in range(a + 1, system.n)]
    apart_pairs = [p for p in pairs if apart(sn, state, *p)]
    assert len(apart_pairs) >= 8
    # and never for robots that are close: every robot next to itself, moved one cell
    for a in range(system.n):
        assert not apart(sn, state, a, a)
