"""The linear collision encoding agrees with the exact segment test on real runs.

`LinearCollision` (precomputed windows, DESIGN §7) must flag a run exactly when the
exact test of `tamodel.properties` finds a collision in it, and never later than the
contact: a pass of a standing robot is flagged in the delay that contains the
contact, two crossings from the instant both are under way (the contact is then
inevitable). Runs are stepped instant by instant with seeded random choices, so
phases, jitter and back-off lengths all vary.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from tamodel.engines.bmc import Bmc
from tamodel.engines.linear_collision import LinearCollision
from tamodel.engines.symbolic import INF, SymbolicNetwork, SymState
from tamodel.model.compiled import CompiledNetwork
from tamodel.properties import PropertyChecker
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import RandomChooser
from tamodel.system import RobotSystem, build_system

ROOT = Path(__file__).resolve().parent.parent


@cache
def system(name: str) -> RobotSystem:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))


@cache
def checkers(sys_: RobotSystem) -> tuple[CompiledNetwork, PropertyChecker, LinearCollision]:
    cn = CompiledNetwork(sys_.network)
    model = sys_.model
    return cn, PropertyChecker(model, cn), LinearCollision(model, SymbolicNetwork(model))


def first_flags(sys_: RobotSystem, seed: int, horizon: int) -> tuple[int | None, int | None]:
    """(time of the first linear flag, time of the first exact contact) in one random run."""
    cn, exact, linear = checkers(sys_)
    chooser = RandomChooser(seed)
    names = [p.name for p in sys_.network.processes]
    s = cn.initial()
    flagged: int | None = None
    while s.time <= horizon:
        while (nxt := cn.next_process(s)) is not None:
            k, options = nxt
            j = 0 if len(options) == 1 else chooser.choose(  # as the interpreter picks
                s.time, names[k], options[0][0].edge.label, options[0][0].select_names,
                [v for _, v in options])
            s = cn.fire(s, *options[j])
        d = cn.max_delay(s)
        term = linear.any(SymState(list(s.v), list(s.c), list(s.loc), s.time),
                          INF if d is None else d)
        assert isinstance(term, int), "a concrete state must give a concrete verdict"
        if term and flagged is None:
            flagged = s.time
        hit = exact.exact_collision(s, d or 0)  # the oracle: every pair, no filter
        if hit is not None:
            return flagged, hit.exact_time_ms and int(hit.exact_time_ms)
        if d is None:
            break
        s = cn.delay(s, d)
    return flagged, None


@pytest.mark.parametrize("name,seeds", [
    ("small-merge", range(3)),        # merge collision at 227 ms
    ("small-stale", range(3)),        # stale scan, collision at 638 ms
    ("small-merge-any", range(20, 30)),  # any phase: seeds 25, 26 collide, the rest not
    ("corridor-headon", range(3)),    # head-on, back-off, no collision
    ("merge-2", range(6)),
    ("thesis-nonworking-noisy", range(6)),  # r3/r4 merge in some runs
])
def test_linear_flags_exactly_the_colliding_runs(name: str, seeds: range) -> None:
    sys_ = system(name)
    outcomes = set()
    for seed in seeds:
        flagged, contact = first_flags(sys_, seed, sys_.horizon)
        outcomes.add(contact is not None)
        assert (flagged is not None) == (contact is not None), (name, seed, flagged, contact)
        if contact is not None:
            assert flagged is not None and flagged <= contact, (name, seed, flagged, contact)
    if name in ("small-merge", "small-stale"):
        assert outcomes == {True}
    if name in ("corridor-headon", "merge-2"):
        assert outcomes == {False}
    if name in ("small-merge-any", "thesis-nonworking-noisy"):
        assert outcomes == {True, False}, "the sample must contain both kinds of run"


@pytest.mark.parametrize("name,expected", [
    ("small-merge", "violated"), ("small-stale", "violated"), ("follow-2", "holds"),
    ("cross-3", "holds"), ("wait-pass", "holds"),
])
def test_bmc_with_linear_collision_gives_the_exact_verdict(name: str, expected: str) -> None:
    sys_ = system(name)
    exact = Bmc(sys_.model, ["no_collision"]).check_until(None, 60).properties["no_collision"]
    linear = Bmc(sys_.model, ["no_collision"], collision="linear").check_until(None, 60)
    v = linear.properties["no_collision"]
    assert exact.verdict == v.verdict == expected
    if v.verdict == "violated":
        # the linear encoding may flag two crossings before their contact, never after
        assert v.depth is not None and exact.depth is not None and v.depth <= exact.depth
        assert v.run is not None and v.time_ms == exact.time_ms
