"""`tamodel prove` (default engine): the explored state space, checked inductive in Z3.

The certificate check must be able to fail: a set missing one successor, or holding a
bad state, is rejected with the reason; only a closed, safe set gives "proved".
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from tamodel.engines.dispatch import prove
from tamodel.engines.explicit import Explorer
from tamodel.engines.invariant import InvariantProof
from tamodel.model.compiled import State
from tamodel.scenario_loader import load_scenario
from tamodel.system import RobotSystem, build_system

ROOT = Path(__file__).resolve().parent.parent
SAFETY = ["no_collision", "no_stuck", "in_free_space"]


@cache
def system(name: str) -> RobotSystem:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))


def explored(name: str, props: list[str]) -> tuple[Explorer, set[tuple[int, ...]]]:
    e = Explorer(system(name).model, props, None, unbounded=True)
    e.collect_states = True
    e.check_until(None, 60)
    return e, set(e.states)


def successors(e: Explorer, key: tuple[int, ...]) -> set[tuple[int, ...]]:
    """The explorer's successors of a flat state (every choice), as flat states."""
    nv, nc = len(e.cn.bounds), e.cn.n_clocks
    s = State(list(key[:nv]), list(key[nv:nv + nc]), list(key[nv + nc:]), 0)
    out = set()
    for end, _ in e.instant(s, None):
        d = e.cn.max_delay(end)
        out.add(e._flat(end if d is None else e.cn.delay(end, d)))
    return out


@pytest.mark.parametrize("name", ["thesis-working", "thesis-nonworking"])
def test_thesis_cases_as_given_are_proved_safe_for_ever(name: str) -> None:
    r = prove(system(name).model, SAFETY)
    assert r.engine == "invariant"
    assert {p: v.verdict for p, v in r.properties.items()} == dict.fromkeys(SAFETY, "proved")
    assert r.stats["states"] > 400
    assert "inductive invariant" in r.properties["no_collision"].detail


def test_counterexamples_come_from_the_exploration_and_other_properties_still_get_proofs() -> None:
    r = prove(system("corridor-headon").model, ["no_collision", "no_stuck", "no_livelock"])
    assert {p: v.verdict for p, v in r.properties.items()} == {
        "no_collision": "proved", "no_stuck": "violated", "no_livelock": "proved"}
    assert r.properties["no_stuck"].run is not None


def test_a_set_missing_a_successor_is_rejected() -> None:
    sys_ = system("follow-2")
    e, states = explored("follow-2", ["in_free_space"])
    proof = InvariantProof(sys_.model, ["no_collision"])
    assert proof.certify(["no_collision"], states, None) == {}
    initial = e._flat(e.cn.initial())
    for dropped in sorted(states - {initial})[::10]:
        failed = proof.certify(["no_collision"], states - {dropped}, None)
        assert "not among the explored states" in failed["no_collision"]


def test_a_successor_reached_only_by_a_choice_is_checked_by_the_solver() -> None:
    """small-corridor-yield backs off by a chosen number of cells: the step from that
    state is symbolic, and a set without one of its successors must fail in z3."""
    sys_ = system("small-corridor-yield")
    e, states = explored("small-corridor-yield", ["in_free_space"])
    branching = [s for s in sorted(states) if len(successors(e, s)) > 1]
    assert branching
    succ = successors(e, branching[0])
    others = set().union(*(successors(e, s) for s in states if s != branching[0]))
    only_here = sorted(succ - others)
    assert only_here
    proof = InvariantProof(sys_.model, ["no_collision"])
    failed = proof.certify(["no_collision"], states - {only_here[0]}, None)
    assert "not among the explored states" in failed["no_collision"]
    assert proof.calls > 0


def test_a_bad_state_in_the_set_is_found_by_the_symbolic_check() -> None:
    """small-merge collides: its state space (explored for another property) holds the
    colliding state, and the z3 check flags it without the explorer's verdict."""
    _, states = explored("small-merge", ["in_free_space"])
    failed = InvariantProof(system("small-merge").model, ["no_collision"]).certify(
        ["no_collision"], states, None)
    assert "a bad state for no_collision" in failed["no_collision"]
