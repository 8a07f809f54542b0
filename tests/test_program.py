"""The program side (tamodel run / sync): robot code beside the model, and the two compared.

Facts asserted: the thesis case runs through in the program with every robot DONE and
no collision, arriving within the stated tolerance of the model; the noisy thesis
counterexamples replayed in the program collide with the same pair within the stated
tolerance (seed 11 of thesis-nonworking-noisy, seed 4 of thesis-working-noisy); where
they do not (seed 0), sync names the first divergent decision and the laser return
behind it; the recovery rules act (back off, STUCK); trace choices reach the program;
and the program imports nothing of the model.
"""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import inprocess
import pytest

from tamodel.program.choices import RandomChoices, TraceChoices
from tamodel.program.sim import Program
from tamodel.program.sync import compare
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, RandomChooser, verdicts
from tamodel.system import build_system

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"
FORBIDDEN = ("tamodel.model", "tamodel.system", "tamodel.engines", "tamodel.simulate")


def _scenario(name: str):  # type: ignore[no-untyped-def]
    return load_scenario(SCENARIOS / f"{name}.yaml")


def _model_run(name: str, seed: int):  # type: ignore[no-untyped-def]
    sc = _scenario(name)
    system = build_system(sc)
    run = Interpreter(system.model).run(RandomChooser(seed))
    props = list(sc.check.properties) + ["no_livelock"]
    run.trace.properties = verdicts(run, props)
    return sc, run


def test_program_imports_nothing_of_the_model() -> None:
    for path in sorted((REPO / "tamodel/program").glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            for name in names:
                assert not name.startswith(FORBIDDEN), f"{path.name} imports {name}"
    code = ("import sys, tamodel.program.sim, tamodel.program.sync, tamodel.program.rosbag, "
            "tamodel.program.picture, tamodel.program.choices\n"
            f"bad = [m for m in sys.modules if m.startswith({FORBIDDEN!r})]\n"
            "print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.xdist_group("thesis-working")  # the worker that builds it
def test_thesis_working_program_arrives_without_collision() -> None:
    sc, model = _model_run("thesis-working", 0)
    program = Program(sc)
    run = program.run(TraceChoices(sc, model.trace))
    assert run.end == "finished" and run.collision is None
    assert [r.final_mode for r in run.robots] == ["DONE"] * 5
    assert all(p["verdict"] == "holds" for p in run.properties.values())
    result = compare(sc, model.trace, model.trace.properties,
                     [r.to_json() for r in model.robots], run, counterexample=False)
    assert result.agree
    for r in result.robots:
        # tolerance = each crossing's rounding in the model's tables (+ a scan period per
        # wait spell); the deltas are real, not zero: the program does not round
        assert r["within_tolerance"], r
        assert r["arrival_delta_ms"] != 0
    # r4 waits for r5 in both, 8 scans each
    assert result.robots[3]["model"]["waits"] == 8 == result.robots[3]["program"]["waits"]


@pytest.mark.parametrize("name, seed, pair", [
    ("thesis-nonworking-noisy", 11, ["r1", "r3"]),
    ("thesis-working-noisy", 4, ["r4", "r5"]),
])
def test_noisy_counterexample_collides_in_the_program(name: str, seed: int,
                                                      pair: list[str]) -> None:
    sc, model = _model_run(name, seed)
    assert [v.property for v in model.violations][:1] == ["no_collision"]
    assert sorted(model.violations[0].robots) == pair
    program = Program(sc)
    run = program.run(TraceChoices(sc, model.trace), model.trace.horizon)
    assert run.collision is not None and sorted(run.collision.robots) == pair
    result = compare(sc, model.trace, model.trace.properties,
                     [r.to_json() for r in model.robots], run, counterexample=True)
    event = result.event
    assert event is not None and event["same"], event
    assert abs(event["delta_ms"]) <= event["tolerance_ms"]
    # the footprints touch before the model's discs (a corner reaches further than a side)
    assert event["delta_ms"] < 0
    assert result.agree


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # the worker that builds it
def test_sync_cli_replays_a_trace(tmp_path: Path) -> None:
    trace = tmp_path / "cex.json"
    sim = inprocess.run("simulate", SCENARIOS / "thesis-nonworking-noisy.yaml", "--seed", "11",
                        "--trace", trace)
    assert sim.code == 1, sim.stderr
    res = inprocess.run("sync", SCENARIOS / "thesis-nonworking-noisy.yaml", "--trace", trace,
                        "--json")
    assert res.code == 0, res.stderr
    data = json.loads(res.stdout)
    assert data["agree"] is True
    for side in ("model", "program"):
        assert set(data[side]) == {"properties", "robots"}
        assert data[side]["properties"]["no_collision"]["verdict"] == "violated"
        assert [r["id"] for r in data[side]["robots"]] == ["r1", "r2", "r3", "r4", "r5"]
    assert data["comparison"]["event"]["same"] is True


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # the worker that builds it
def test_sync_names_the_divergence_when_the_program_avoids_it() -> None:
    """Seed 0's model collision (r1 & r3 at 4562.9 ms) does not happen in the program: its
    laser hits r3's body in (25,15), a cell of r1's lane, while the model records r3 in the
    cell it is leaving, (25,16): the program robot waits where the model robot drives."""
    res = inprocess.run("sync", SCENARIOS / "thesis-nonworking-noisy.yaml", "--json",
                        "--no-bmc")
    assert res.code == 1, res.stderr
    data = json.loads(res.stdout)
    assert data["agree"] is False
    assert data["model"]["properties"]["no_collision"]["verdict"] == "violated"
    assert data["program"]["properties"]["no_collision"]["verdict"] == "holds"
    d = data["comparison"]["divergence"]
    assert d["robot"] == "r1"
    assert d["model"].startswith("move (24,15)->(25,14)")
    assert d["program"].startswith("wait at (24,15)")
    assert "(25,15) in the lane, from r3" in d["why"] and "(25,16)" in d["why"]
    assert data["comparison"]["event"]["same"] is False


@pytest.mark.xdist_group("thesis-working-noisy")  # the worker that builds it
def test_trace_choices_reach_the_program() -> None:
    sc, model = _model_run("thesis-working-noisy", 2)
    choices = TraceChoices(sc, model.trace)
    run = Program(sc).run(choices, model.trace.horizon)
    phases = {c.process.split("_")[1]: c.values["ph"] for c in model.trace.choices
              if c.label == "phase"}
    for r in run.robots:
        assert r.records[0].time == phases[r.id] * sc.laser.phase_step
    jitters = [c.values["j"] for c in model.trace.choices
               if c.process == "Controller_r1" and c.label == "decide-move"]
    crossings = [m for m in run.robots[0].motions if m.kind == "cross"]
    res = sc.map.resolution
    for m, j in zip(crossings[:5], jitters[:5], strict=True):
        exact = 1000.0 * math.hypot(m.x1 - m.x0, m.y1 - m.y0) / sc.robots[0].speed
        assert m.t1 - m.t0 == pytest.approx(exact + j)
        assert math.hypot(m.x1 - m.x0, m.y1 - m.y0) in (pytest.approx(res),
                                                          pytest.approx(res * math.sqrt(2)))


def test_recovery_rules_act_in_the_program() -> None:
    """corridor-headon: two robots meet in a corridor; each waits max_waiting_time, backs
    off and finds no detour with the lane blocked: STUCK, as in the model."""
    sc = _scenario("corridor-headon")
    run = Program(sc).run(RandomChoices(sc, 0))
    assert run.collision is None
    assert [r.final_mode for r in run.robots] == ["STUCK", "STUCK"]
    assert [r.backoffs for r in run.robots] == [1, 1]
    west = [e for e in run.events if e.robot == "west"]
    kinds = [e.kind for e in west]
    # blocked for max_waiting_time: the first blocked decision, then one wait per scan
    # until waits * rate >= 1500 ms, then recovery with the chosen back-off
    assert kinds.count("wait") == -(-sc.robots[0].max_waiting_time // sc.laser.rate)
    recover = kinds.index("recover")
    back = int(west[recover].detail.split()[-1])
    assert kinds[recover:] == ["recover"] + ["back"] * back + ["stuck"]
    assert west[-1].detail == "no route"  # the lane blocked closes the corridor
    # each back step drives one cell back along the route, without turning
    for e in west[recover + 1:recover + 1 + back]:
        assert e.to is not None and max(abs(e.to[0] - e.cell[0]), abs(e.to[1] - e.cell[1])) == 1
    assert run.properties["no_stuck"]["verdict"] == "violated"
    assert run.properties["all_reach"]["verdict"] == "violated"


def test_follower_waits_then_arrives() -> None:
    sc = _scenario("follow-2")
    run = Program(sc).run(RandomChoices(sc, 0))
    leader, follower = run.robots
    assert leader.final_mode == follower.final_mode == "DONE"
    assert leader.waits == 0 and follower.waits > 0
    assert follower.arrival_ms is not None and leader.arrival_ms is not None
    assert follower.arrival_ms > leader.arrival_ms


def test_run_cli_json_png_and_errors(tmp_path: Path) -> None:
    png = tmp_path / "run.png"
    res = inprocess.run("run", SCENARIOS / "small-merge.yaml", "--json", "--png", png)
    assert res.code == 1, res.stderr  # the merge collides
    data = json.loads(res.stdout)
    assert data["properties"]["no_collision"]["verdict"] == "violated"
    assert data["properties"]["no_collision"]["robots"] == ["east", "north"]
    assert {r["id"] for r in data["robots"]} == {"east", "north"}
    assert png.stat().st_size > 1000
    bad = inprocess.run("run", SCENARIOS / "small-merge.yaml", "--phase", "nobody=3")
    assert bad.code == 2 and bad.traceback is None
    assert bad.stderr.strip().splitlines() == [
        "tamodel: error: <input>: --phase: unknown robot (expected east | north, "
        "found 'nobody')"]
    late = inprocess.run("run", SCENARIOS / "small-merge.yaml", "--phase", "9999")
    assert late.code == 2 and "--phase" in late.stderr and late.stderr.count("\n") == 1


def test_run_phase_option_sets_the_first_scan() -> None:
    res = inprocess.run("run", SCENARIOS / "small-merge.yaml", "--json", "--phase", "east=30")
    data = json.loads(res.stdout)
    assert data["phases_ms"] == {"east": 30, "north": 0}


def test_sync_recovery_and_replan_agree_decision_by_decision() -> None:
    """merge-2: col waits 11 scans, backs off, replans and runs into the horizon, in the
    model and in the program alike, with every decision the same."""
    res = inprocess.run("sync", SCENARIOS / "merge-2.yaml", "--json", "--no-bmc")
    data = json.loads(res.stdout)
    assert res.code == 0 and data["agree"] is True
    comp = data["comparison"]
    assert comp["divergence"] is None
    col = next(r for r in comp["robots"] if r["id"] == "col")
    assert col["model"]["replans"] == col["program"]["replans"] == 1
    assert col["model"]["waits"] == col["program"]["waits"] == 11
    assert comp["event"]["property"] == "all_reach" and comp["event"]["same"] is True


def test_sync_runs_count_the_model_runs_simulate_makes() -> None:
    res = inprocess.run("sync", SCENARIOS / "small-merge-any.yaml", "--runs", "6", "--json",
                        "--no-bmc")
    runs = json.loads(res.stdout)["runs"]
    sc, _ = _model_run("small-merge-any", 0)
    expected = 0
    for seed in range(6):
        _, model = _model_run("small-merge-any", seed)
        expected += any(v.property == "no_collision" for v in model.violations)
    assert runs["runs"] == len(runs["per_run"]) == 6
    assert runs["model_collisions"] == expected
    assert runs["model_collisions"] == sum(r["model"] is not None for r in runs["per_run"])
    assert runs["program_collisions"] == sum(r["program"] is not None for r in runs["per_run"])
    assert runs["collision_agrees"] == sum((r["model"] is None) == (r["program"] is None)
                                           for r in runs["per_run"])
