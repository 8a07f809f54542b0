"""The verification engines: verdicts on small scenarios, agreement, and replay.

Every counterexample an engine returns must replay: its choices, re-run by the
interpreter, give the same violation — and the written trace must replay through
`--replay` semantics (first_difference) too.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from tamodel.engines.bmc import Bmc
from tamodel.engines.dispatch import check, prove
from tamodel.engines.explicit import Explorer
from tamodel.engines.results import CheckResult
from tamodel.engines.search import RandomSearch
from tamodel.replay import first_difference
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, ListChooser
from tamodel.system import RobotSystem, build_system
from tamodel.trace import load_trace

ROOT = Path(__file__).resolve().parent.parent
ALL = ["no_collision", "in_free_space", "no_stuck", "all_reach"]


@cache
def system(name: str) -> RobotSystem:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))


def assert_replays(sys_: RobotSystem, result: CheckResult, tmp_path: Path) -> None:
    """Each violated property's trace, written and read back, re-runs identically."""
    for name, v in result.properties.items():
        if v.verdict != "violated":
            continue
        assert v.run is not None
        assert any(x.property == name for x in v.run.violations)
        path = tmp_path / f"{name}.json"
        v.run.trace.write(path)
        recorded = load_trace(path)
        rerun = Interpreter(sys_.model).run(ListChooser(recorded.choices), recorded.horizon,
                                      stop_on={name})
        assert first_difference(recorded, rerun.trace) is None


def verdicts(result: CheckResult) -> dict[str, str]:
    return {n: v.verdict for n, v in result.properties.items()}


def test_explicit_proves_merge2_safe_but_late_for_the_horizon(tmp_path: Path) -> None:
    """col waits, backs off and replans: safe, but still moving at the 14256 ms horizon.

    (A run still going at the horizon must count as an all_reach violation, not only a
    run that ends before it: the explicit engine once missed exactly this case.)
    """
    sys_ = system("merge-2")
    r = Explorer(sys_.model, ALL).check_until(None, 60)
    assert verdicts(r) == {"no_collision": "holds", "in_free_space": "holds",
                           "no_stuck": "holds", "all_reach": "violated"}
    assert r.covered and r.properties["no_collision"].scope == "horizon"
    assert r.properties["all_reach"].time_ms == sys_.horizon == 14256
    assert_replays(sys_, r, tmp_path)


def test_explicit_finds_the_merge_collision_at_its_exact_time(tmp_path: Path) -> None:
    r = Explorer(system("small-merge").model, ALL).check_until(None, 60)
    v = r.properties["no_collision"]
    assert v.verdict == "violated" and v.time_ms == 227  # 510 - 200*sqrt(2) = 227.157 ms
    assert verdicts(r)["no_stuck"] == "holds"
    assert_replays(system("small-merge"), r, tmp_path)


def test_explicit_corridor_headon_ends_stuck_and_never_loops(tmp_path: Path) -> None:
    sys_ = system("corridor-headon")
    r = check(sys_.model, ALL + ["no_livelock"], "explicit", timeout=60)
    assert verdicts(r) == {"no_collision": "holds", "in_free_space": "holds",
                           "no_stuck": "violated", "all_reach": "violated",
                           "no_livelock": "proved"}
    assert_replays(sys_, r, tmp_path)


def test_search_finds_the_collision_that_free_timing_allows(tmp_path: Path) -> None:
    """With free phases and +-50 ms jitter the robots of merge-2 can collide."""
    sys_ = system("small-merge-any")
    r = RandomSearch(sys_.model, ["no_collision"]).check_until(None, 20.0)
    assert verdicts(r)["no_collision"] == "violated"
    assert_replays(sys_, r, tmp_path)


@pytest.mark.xdist_group("thesis-working")  # the worker that builds it
def test_z3_decides_a_deterministic_case_without_the_solver() -> None:
    r = Bmc(system("thesis-working").model, ["no_collision", "all_reach"]).check_until(None, 60)
    assert verdicts(r) == {"no_collision": "holds", "all_reach": "holds"}
    assert r.covered and r.solver_calls == 0


def test_z3_and_explicit_agree_on_the_merge_collision(tmp_path: Path) -> None:
    z = Bmc(system("small-merge").model, ["no_collision"]).check_until(None, 60)
    e = Explorer(system("small-merge").model, ["no_collision"]).check_until(None, 60)
    assert z.properties["no_collision"].time_ms == e.properties["no_collision"].time_ms == 227
    assert_replays(system("small-merge"), z, tmp_path)


def test_z3_solves_for_the_backoff_choices_that_strand_a_robot(tmp_path: Path) -> None:
    """The back-off lengths are solver variables; the model the solver picks replays."""
    sys_ = system("corridor-headon")
    r = Bmc(sys_.model, ["no_stuck"]).check_until(None, 60)
    assert verdicts(r) == {"no_stuck": "violated"}
    assert r.solver_calls > 0 and r.stats["choice_vars"] > 0
    assert_replays(sys_, r, tmp_path)


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # the worker that builds it
def test_z3_timeout_is_a_verdict() -> None:
    r = Bmc(system("thesis-nonworking-noisy").model, ["no_stuck"]).check_until(None, 0.5)
    assert verdicts(r) == {"no_stuck": "unknown"} and r.stopped == "timeout"


def test_prove_gives_unbounded_proofs_and_counterexamples(tmp_path: Path) -> None:
    ok = prove(system("merge-2").model, ["no_collision", "no_stuck"])
    assert verdicts(ok) == {"no_collision": "proved", "no_stuck": "proved"}
    bad = prove(system("corridor-headon").model, ["no_collision", "no_stuck"])
    assert verdicts(bad) == {"no_collision": "proved", "no_stuck": "violated"}
    assert_replays(system("corridor-headon"), bad, tmp_path)


def test_k_induction_finds_the_merge_collision_in_its_base_case(tmp_path: Path) -> None:
    """The base case is a BMC query from the initial state with the linear windows; the
    collision it finds replays at the exact contact (227 ms, 0.180 m), flagged earlier."""
    sys_ = system("small-merge")
    r = prove(sys_.model, ["no_collision", "all_reach"], 60, engine="k-induction")
    v = r.properties["no_collision"]
    assert v.verdict == "violated" and v.time_ms == 227 and "0.180 m" in v.detail
    assert r.properties["all_reach"].verdict == "unknown"  # not a property it handles
    assert_replays(sys_, r, tmp_path)


@pytest.mark.parametrize("name", ["thesis-working", "thesis-nonworking"])
def test_thesis_cases_as_given_hold_in_both_engines(name: str) -> None:
    props = ["no_collision", "no_stuck", "all_reach"]
    e = Explorer(system(name).model, props).check_until(None, 60)
    z = Bmc(system(name).model, props).check_until(None, 60)
    assert verdicts(e) == verdicts(z) == dict.fromkeys(props, "holds")
    assert e.covered and z.covered


@pytest.mark.parametrize(("name", "pair"), [("thesis-nonworking-noisy", {"r1", "r3"}),
                                            ("thesis-working-noisy", {"r4", "r5"})])
def test_thesis_noisy_cases_collide_and_the_collision_replays(
    name: str, pair: set[str], tmp_path: Path
) -> None:
    sys_ = system(name)
    r = check(sys_.model, ["no_collision"], "auto", timeout=30)
    v = r.properties["no_collision"]
    assert v.verdict == "violated" and set(v.robots) == pair
    assert_replays(sys_, r, tmp_path)


@pytest.mark.xdist_group("nav2-depot-10")  # the worker that builds it
def test_cli_replays_a_counterexample_that_passes_an_earlier_collision(tmp_path: Path) -> None:
    """nav2-depot-10 collides at 6.9 s; the no_stuck trace (17.8 s) must replay past that.

    (warehouse-10 has the same shape, a collision at 15.1 s before the no_stuck
    violation at 27.3 s, and was the case here; its explicit search takes 5x longer.)"""
    import json

    from inprocess import run

    out = tmp_path / "out"
    scenario = ROOT / "scenarios" / "nav2-depot-10.yaml"
    bmc = run("bmc", scenario, "--property", "no_stuck", "--timeout", "60", "--out", out,
              "--json")
    assert bmc.code == 1 and bmc.traceback is None, bmc.stderr
    stuck = json.loads(bmc.stdout)["properties"]["no_stuck"]
    trace = stuck["trace"]
    hits = [v for v in load_trace(Path(trace)).violations if v["property"] == "no_collision"]
    assert hits and all(v["time_ms"] < stuck["time_ms"] for v in hits), (hits, stuck)
    replay = run("simulate", scenario, "--replay", trace, "--json")
    assert json.loads(replay.stdout)["replay"]["reproduced"] is True, replay.stdout[-500:]


@pytest.mark.xdist_group("thesis-working")  # the worker that builds it
def test_bmc_json_reports_every_robot_even_when_everything_holds(tmp_path: Path) -> None:
    import json

    from inprocess import run

    res = run("bmc", ROOT / "scenarios" / "thesis-working.yaml", "--json", "--out", tmp_path)
    assert res.code == 0 and res.traceback is None, res.stderr
    data = json.loads(res.stdout)
    assert {p: v["verdict"] for p, v in data["properties"].items()} == {
        "no_collision": "holds", "in_free_space": "holds", "all_reach": "holds",
        "no_stuck": "holds"}
    assert [(r["id"], r["final_mode"], r["arrival_ms"]) for r in data["robots"]] == [
        ("r1", "DONE", 9120), ("r2", "DONE", 14929), ("r3", "DONE", 16782),
        ("r4", "DONE", 19945), ("r5", "DONE", 12503)]



def test_every_engine_has_one_interface_and_gives_the_same_verdict() -> None:
    """explicit, z3, search, the invariant proof and k-induction: each an Engine, each
    finding small-merge's collision, each witness a replayed run at the same contact."""
    from tamodel.engines.induction import KInduction
    from tamodel.engines.invariant import InvariantProof
    from tamodel.engines.results import Engine

    model = system("small-merge").model
    engines = [Explorer(model, ["no_collision"]), Bmc(model, ["no_collision"]),
               RandomSearch(model, ["no_collision"]), InvariantProof(model, ["no_collision"]),
               KInduction(model, ["no_collision"])]
    contacts = set()
    for engine in engines:
        assert isinstance(engine, Engine)
        result = engine.check_until(None, 60)
        assert result.properties["no_collision"].verdict == "violated", type(engine).__name__
        run = result.witness("no_collision")
        assert run is not None
        contacts.add(next(v.time_ms for v in run.violations if v.property == "no_collision"))
    assert contacts == {227}
