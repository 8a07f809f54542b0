"""The path engine (tamodel.engines.paths): its graphs, its cuts, its state limit.

The path engine encodes one path per robot through its timed control graph, one node
per controller state. The differential tests of tests/test_z3_timestamps.py and
tests/test_z3_congest.py compare it with exhaustive enumeration on seeded draws with
symbolic and with fixed timing; these tests check that the time-aware graphs drop
blocking that cannot happen and keep blocking that does, that violations come from a
cut before the horizon and replay, and that a graph past its state limit stops the
engine as "too wide" (the dispatcher then runs the step unrolling).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tamodel.engines.local import FINAL, WAITING, graphs_up_to, rank
from tamodel.engines.paths import PathBmc
from tamodel.engines.robot_facts import robot_facts
from tamodel.scenario_loader import load_scenario
from tamodel.system import build_system

ROOT = Path(__file__).resolve().parent.parent


def scenario(name: str) -> Any:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml")).model


def test_graphs_hold_each_state_once_and_drop_blocking_that_cannot_happen() -> None:
    """random-32-32-10-n4 to its horizon: r1 and r4 never have another robot in a lane
    while they decide, so their graphs are one path each; every step advances `rank`;
    and the whole fleet is a few hundred states (the step unrolling needed 257,903
    constraints for it)."""
    model = scenario("random-32-32-10-n4")
    facts = robot_facts(model)
    graphs = graphs_up_to(facts, model.horizon, 4 * facts.rate)  # as the engine grows them
    for r in facts.robots:
        g = graphs[r.id]
        assert len(g.order) == len(set(g.order)) == len(g.span)
        for x in g.order:
            assert all(rank(y) > rank(x) for _k, y, _b in g.out[x])
        if r.id in ("r1", "r4"):
            assert all(len(g.out[x]) <= 1 for x in g.order), r.id
            assert g.order[-1].mode == FINAL
    assert sum(len(g.order) for g in graphs.values()) < 1000


def test_graphs_keep_blocking_that_happens() -> None:
    """corridor-headon: the robots meet head-on and wait for each other."""
    model = scenario("corridor-headon")
    facts = robot_facts(model)
    graphs = graphs_up_to(facts, model.horizon, 4 * facts.rate)
    for r in facts.robots:
        assert any(x.mode == WAITING for x in graphs[r.id].order), r.id


def test_a_collision_is_found_at_a_cut_before_the_horizon() -> None:
    """small-merge-any (phase any): the merge collides early, so a cut formula finds it;
    the trace replays (inside the engine) and shows the collision before the cut."""
    model = scenario("small-merge-any")
    result = PathBmc(model, ["no_collision"]).check_until(None, 60)
    v = result.properties["no_collision"]
    assert v.verdict == "violated" and v.run is not None
    assert result.stats["cut"] < model.horizon
    assert v.time_ms is not None and v.time_ms <= result.stats["cut"] + 1000


def test_a_graph_past_its_limit_stops_the_engine_as_too_wide() -> None:
    model = scenario("small-merge-any")
    result = PathBmc(model, ["no_stuck"], max_states=3).check_until(None, 30)
    assert result.stopped == "too wide"
    assert result.properties["no_stuck"].verdict == "unknown"


def test_a_robot_does_not_move_where_another_surely_stands() -> None:
    """random-32-32-10-n8 to 11.3 s: r8 waits behind r6, whose graph is one path; with
    "surely blocked" (and exact scan instants) r8's graph is one path too, where it had
    529 states with every record left open (session 2026-12-22)."""
    model = scenario("random-32-32-10-n8")
    facts = robot_facts(model)
    graphs = graphs_up_to(facts, 11340, 4 * facts.rate)
    r8 = graphs["r8"]
    assert any(x.mode == WAITING for x in r8.order)
    assert all(len(r8.out[x]) <= 1 for x in r8.order)
    assert all(lo == hi for lo, hi, _s in r8.span.values())  # exact decision times


@pytest.mark.parametrize("name", ["thesis-working", "warehouse-10", "random-32-32-10-n16"])
def test_a_replan_starts_where_the_robot_stands(name: str) -> None:
    """The tail of a growing cut (`local._tail`) lets a robot reach only cells a king
    move apart per move, which needs every detour to start in the cell the robot backed
    off to (a replan takes no time and does not move it)."""
    f = robot_facts(scenario(name))
    checked = 0
    for r in f.robots:
        for route in r.routes:
            for g in range(f.rbase[route], f.rbase[route] + f.rlen[route]):
                for backed in range(min(max(f.backoff), g - f.rbase[route]) + 1):
                    d = f.detour_of(g, backed)
                    if d >= 0:
                        checked += 1
                        assert f.cell(f.rbase[d]) == f.cell(g - backed), (r.id, g, backed)
    assert checked > 0


def test_in_free_space_from_the_trees_and_all_reach_from_a_stuck_robot() -> None:
    """corridor-headon: the robots meet head-on and one ends STUCK. in_free_space is
    proved from the route trees alone; the no_stuck counterexample, run on to the
    horizon, is the all_reach counterexample (a stuck robot is never DONE)."""
    result = PathBmc(scenario("corridor-headon"),
                     ["in_free_space", "all_reach", "no_stuck"]).check_until(None, 60)
    free = result.properties["in_free_space"]
    assert (free.verdict, free.scope) == ("proved", "forever")
    stuck, reach = result.properties["no_stuck"], result.properties["all_reach"]
    assert stuck.verdict == reach.verdict == "violated"
    assert "no_stuck counterexample" in reach.detail
    assert reach.run is not None
    assert any(v.property == "all_reach" for v in reach.run.violations)
