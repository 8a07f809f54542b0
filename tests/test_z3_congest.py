"""The timestamp engine on fixed timing and congestion (issue 14's back-off targets).

With fixed phases and no jitter the only choices are back-off lengths and route-tree
branches; there the engine prunes by the control graphs' per-state time spans and by
the fleet's time-aware exploration (tamodel.engines.local.explore_fleet: a record can
block only when another robot can be in the lane at that time). These tests check that
pruning against the explicit engine on seeded random fixed-timing scenarios, and that
the exploration drops the blocking that cannot happen and keeps the blocking that does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from test_z3_timestamps import PROPS, load, random_doc, room  # noqa: F401  (room: fixture)

from tamodel.engines.dispatch import check
from tamodel.engines.local import (
    FINAL,
    WAITING,
    depth_to_cover,
    explore,
    explore_fleet,
)
from tamodel.engines.paths import PathBmc
from tamodel.engines.robot_facts import robot_facts
from tamodel.engines.timestamps import TimestampBmc
from tamodel.errors import InputError
from tamodel.scenario_loader import load_scenario
from tamodel.system import build_system

ROOT = Path(__file__).resolve().parent.parent


def scenario(name: str) -> Any:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml")).model


# seeds 100..109 less the two slowest (6-14 s): the suite must stay fast
@pytest.mark.parametrize("seed", [101, 103, 104, 105, 106, 107, 108, 109])
def test_fixed_timing_z3_equals_explicit(seed: int, room: Path, tmp_path: Path) -> None:  # noqa: F811
    """Fixed phase, no jitter: both z3 engines = explicit wherever both decide;
    violations replay."""
    doc = random_doc(seed, room / "room.yaml")
    doc["laser"]["phase"] = (seed * 37) % 140
    doc["timing"]["jitter"] = 0
    doc["recovery"]["backoff_steps"] = [1, 2]
    try:
        model = load(doc, tmp_path).model
    except InputError:
        pytest.skip("invalid draw")
    explicit = check(model, PROPS, "explicit", timeout=30)
    for engine in (TimestampBmc, PathBmc):  # both z3 engines, one explicit answer
        z3 = engine(model, PROPS).check_until(None, 15)
        for p in PROPS:
            e, z = explicit.properties[p].verdict, z3.properties[p].verdict
            if e != "unknown" and z != "unknown":
                assert z == e or {z, e} == {"holds", "proved"}, (engine, seed, p, z, e, doc)
            if z == "violated":
                run = z3.properties[p].run
                assert run is not None and any(v.property == p for v in run.violations)


def test_fleet_exploration_drops_blocking_that_cannot_happen_in_time() -> None:
    """random-32-32-10-n4: r1 and r4 never have another robot in a lane while they
    decide, so their time-aware control graphs are one path each (the static ones,
    where any robot whose route tree reaches a lane may block it, branch)."""
    model = scenario("random-32-32-10-n4")
    facts = robot_facts(model)
    bmc = TimestampBmc(model, ["no_collision"])
    depths = {r.id: bmc._start_depth(r) + 1 for r in facts.robots}  # as the engine starts
    fleet = explore_fleet(facts, depths)
    for r in facts.robots:
        static = explore(facts, r, depths[r.id])
        assert all(a >= b for a, b in zip(static.states, fleet[r.id].states, strict=True))
        if r.id in ("r1", "r4"):
            assert max(len(x) for x in static.states) > 1
            assert all(len(x) == 1 for x in fleet[r.id].states), r.id
    r4 = next(r for r in facts.robots if r.id == "r4")
    # one path that ends: covered once every state of the last layer is final
    k = depth_to_cover(facts, r4, fleet, 49896, 200)
    lay = explore_fleet(facts, {**depths, "r4": k})["r4"]
    assert all(x.mode == FINAL for x in lay.states[k])
    assert not all(x.mode == FINAL for x in lay.states[k - 1])


def test_fleet_exploration_keeps_blocking_that_happens() -> None:
    """corridor-headon: the two robots meet head-on and wait for each other (all_reach
    is violated): the refined graphs must still let both wait."""
    facts = robot_facts(scenario("corridor-headon"))
    fleet = explore_fleet(facts, {r.id: 12 for r in facts.robots})
    for r in facts.robots:
        assert any(x.mode == WAITING for layer in fleet[r.id].states for x in layer), r.id
