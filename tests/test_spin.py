"""SPIN as a second checker: `tamodel spin` gives `tamodel bmc`'s verdicts, and its
counterexamples replay in the interpreter.

Runs the real SPIN (spin -a, gcc, pan); .ci/run installs it. Every small bundled
scenario that SPIN can enumerate in seconds is checked for all five properties against
the explicit engine's verdicts as tests/regression.expect records them (the lines
`SCENARIO PROPERTY explicit VERDICT`, which tests/test_regression.py checks against
`tamodel bmc --engine explicit`, the same command), and every trace `tamodel spin`
writes is re-run by `tamodel simulate --replay`. A seeded differential test compares
SPIN with the explicit engine on no_collision and no_stuck over 30 random small
scenarios. pan is compiled with -O0 here (the fastest compile; the verdicts do not
depend on it), and kept between runs by its input's digest (TAMODEL_PAN_CACHE,
tests/conftest.py).
"""

from __future__ import annotations

import json
import random
import shutil
from pathlib import Path
from typing import Any

import pytest

from tests.inprocess import one_error, run

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
ALL = ["no_collision", "in_free_space", "all_reach", "no_stuck", "no_livelock"]

pytestmark = pytest.mark.skipif(shutil.which("spin") is None or shutil.which("gcc") is None,
                                reason="SPIN is not installed (apt-get install spin)")

# every bundled scenario with at most 3 robots that SPIN decides in seconds: safe and
# unsafe, waiting, back-off, STUCK, `phase: any` (small-merge-phases) and jitter
# (small-follow-jitter). small-merge-any is refused (its tables, below); small-perceive
# (phase any at 1 ms steps, 5 million states) takes minutes and is in the README table.
SMALL = ["small-merge", "small-merge-phases", "small-stale", "corridor-headon",
         "small-corridor-yield", "small-fov", "follow-2", "small-follow-jitter", "merge-2",
         "wait-pass", "small-scanfirst", "cross-3"]


def props_args(props: list[str]) -> list[str]:
    return [x for p in props for x in ("--property", p)]


def verdicts(out: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(out)["properties"]
    return data


def spin(scenario: Path, props: list[str], out: Path) -> tuple[int, dict[str, Any]]:
    r = run("spin", scenario, *props_args(props), "--json", "--cc-opt", "O0", "--out", out,
            hang_s=600)
    assert r.traceback is None, r.traceback
    assert r.code in (0, 1), (r.code, r.stderr[-2000:])
    return r.code, json.loads(r.stdout)


def bmc(scenario: Path, props: list[str], out: Path) -> dict[str, Any]:
    r = run("bmc", scenario, *props_args(props), "--engine", "explicit", "--json", "--out", out,
            hang_s=600)
    assert r.code in (0, 1), (r.code, r.stderr[-2000:])
    return verdicts(r.stdout)


def explicit_verdicts(name: str) -> dict[str, str]:
    """The explicit engine's verdicts of a bundled scenario, from tests/regression.expect."""
    out: dict[str, str] = {}
    for line in (ROOT / "tests" / "regression.expect").read_text().splitlines():
        parts = line.split("#", 1)[0].split()
        if len(parts) == 4 and parts[0] == name and parts[2] == "explicit":
            out[parts[1]] = parts[3]
    return out


# the SPIN results of the SMALL runs, by scenario, for the tests below that read them
# (the same worker runs them: the scenario's xdist group); one compile and search less
TRAILS: dict[str, dict[str, Any]] = {}


@pytest.mark.parametrize("name", SMALL)
def test_spin_verdicts_equal_bmc_and_every_trail_replays(name: str, tmp_path: Path) -> None:
    scenario = SCENARIOS / f"{name}.yaml"
    expected = explicit_verdicts(name)
    assert sorted(expected) == sorted(ALL), expected  # every property has its line
    code, data = spin(scenario, ALL, tmp_path / "spin")
    got = data["properties"]
    assert {p: got[p]["verdict"] for p in ALL} == expected
    assert code == (1 if any(v["verdict"] == "violated" for v in got.values()) else 0)
    assert data["engine"] == "spin" and data["stats"]["states"] > 0
    assert [r["id"] for r in data["robots"]]  # the usual per-robot block
    for prop, v in got.items():
        if v["verdict"] != "violated":
            continue
        # the interpreter's re-run of the SPIN trail shows the same violation, at the
        # same time as the explicit engine's first one need not be (another run may
        # violate first), but the trace must replay exactly
        trace = Path(v["trace"])
        saved = json.loads(trace.read_text())
        assert saved["engine"] == "spin"
        assert any(x["property"] == prop for x in saved["violations"])
        replay = run("simulate", scenario, "--replay", trace, "--json")
        assert replay.code == 1, replay.stderr
        again = json.loads(replay.stdout)
        assert again["properties"][prop]["verdict"] == "violated"
        assert again["properties"][prop]["time_ms"] == v["time_ms"]
        # the interpreter's own step-by-step comparison with the trace (the text report's
        # "replay: reproduced the trace exactly" is this field: tests/test_replay.py)
        assert again["replay"] == {"reproduced": True, "difference": None}
    TRAILS[name] = data


@pytest.mark.xdist_group("small-merge-phases")  # after its SMALL run, on its worker
def test_a_trail_with_choices_names_them(tmp_path: Path) -> None:
    """small-merge-phases collides for every phase pair: the trace records the two
    phases SPIN chose, and the replay takes exactly those (the SMALL test replayed it)."""
    data = TRAILS.get("small-merge-phases")
    if data is None:  # run on its own: check it here
        code, data = spin(SCENARIOS / "small-merge-phases.yaml", ["no_collision"], tmp_path)
        assert code == 1
    saved = json.loads(Path(data["properties"]["no_collision"]["trace"]).read_text())
    phases = [c for c in saved["choices"] if c["label"] == "phase"]
    assert sorted(c["process"] for c in phases) == ["Scanner_east", "Scanner_north"]
    assert all(c["values"]["ph"] in range(4) for c in phases), phases  # phase_step 35


def test_jitter_tables_too_large_are_refused_with_size_and_hint(tmp_path: Path) -> None:
    """small-merge-any (50 ms jitter): 808 move geometries, 16 million entries per
    window table; the exact entries that moves can read are still too many."""
    r = run("export", "promela", SCENARIOS / "small-merge-any.yaml", "-o", tmp_path / "m.pml",
            hang_s=600)
    line = one_error(r)
    assert "small-merge-any.yaml: timing.jitter:" in line
    assert "exact window entries" in line and "lower timing.jitter" in line
    assert not (tmp_path / "m.pml").exists()


def test_a_cached_verifier_is_the_one_gcc_builds_from_the_same_input(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """TAMODEL_PAN_CACHE: the same spin -a output and flags reuse the pan compiled
    before, byte for byte, without gcc; other flags or another model compile anew."""
    from exporters import promela_run
    from exporters.promela import export_promela
    from tamodel.scenario_loader import load_scenario
    from tamodel.system import build_system

    def model(name: str) -> Any:
        return build_system(load_scenario(SCENARIOS / f"{name}.yaml")).model

    monkeypatch.setenv(promela_run.PAN_CACHE_ENV, str(tmp_path / "cache"))
    compiles: list[list[str]] = []
    real_run = promela_run._run

    def counted(cmd: list[str], cwd: Path, timeout: float, what: str) -> str:
        """The first gcc is real; later ones (only counted: a miss is what is asked)
        leave a stand-in pan, 0.7 s of gcc each saved."""
        if what != "gcc":
            return real_run(cmd, cwd, timeout, what)
        compiles.append(cmd)
        if len(compiles) == 1:
            return real_run(cmd, cwd, timeout, what)
        (cwd / "pan").write_bytes(b"stand-in %d" % len(compiles))
        return ""

    monkeypatch.setattr(promela_run, "_run", counted)
    merge = export_promela(model("small-merge"))
    first, _ = promela_run.build_pan(merge, tmp_path / "a", False, False, 120, "-O0")
    again, _ = promela_run.build_pan(merge, tmp_path / "b", False, False, 120, "-O0")
    assert len(compiles) == 1 and again.read_bytes() == first.read_bytes()
    assert len(list((tmp_path / "cache").iterdir())) == 1
    # the cached pan searches like the compiled one
    assert promela_run.run_pan(again, "no_collision", False, 120).errors == \
        promela_run.run_pan(first, "no_collision", False, 120).errors == 1
    promela_run.build_pan(merge, tmp_path / "c", True, False, 120, "-O0")  # -DUNBOUNDED
    promela_run.build_pan(export_promela(model("small-stale")), tmp_path / "d", False, False,
                          120, "-O0")
    assert len(compiles) == 3 and len(list((tmp_path / "cache").iterdir())) == 3
    monkeypatch.setenv(promela_run.PAN_CACHE_ENV, "")  # empty: off
    promela_run.build_pan(merge, tmp_path / "e", False, False, 120, "-O0")
    assert len(compiles) == 4


def test_missing_spin_is_one_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", "/nonexistent")
    r = run("spin", SCENARIOS / "small-merge.yaml")
    assert r.code == 2 and r.traceback is None
    assert "apt-get install spin" in r.stderr and "Traceback" not in r.stderr


# -- the differential test -------------------------------------------------------------
# small12: free cells of the planning grid (one cell of inflation: x, y in 2..9, minus
# the pillar's cells x 5..8, y 5..8)
FREE = [(x, y) for x in range(2, 10) for y in range(2, 10)
        if not (5 <= x <= 8 and 5 <= y <= 8)]
RANDOM_SEED = 9
RANDOM_COUNT = 30


def random_scenario(rng: random.Random, k: int, directory: Path) -> Path:
    """A small random scenario: 2 or 3 robots on small12, one speed, random stop zones
    and waiting times (so some wait, back off, get STUCK or collide)."""
    n = rng.choice([2, 2, 3])
    cells = rng.sample(FREE, 2 * n)
    speed = rng.choice([0.8, 1.0])
    robots = "\n".join(
        f"  - {{id: r{j}, start: {{cell: [{cells[2 * j][0]}, {cells[2 * j][1]}]}}, "
        f"goal: {{cell: [{cells[2 * j + 1][0]}, {cells[2 * j + 1][1]}]}}, "
        f"stop_zone: {rng.choice([0.0, 0.1, 0.4])}}}" for j in range(n))
    text = f"""name: random-{k}
map: {ROOT / 'maps' / 'small12.yaml'}
defaults: {{length: 0.2, width: 0.2, safe_margin: 0.02, speed: {speed}, tolerance: 0,
           max_waiting_time: {rng.choice([280, 700])}}}
laser: {{rate: 140, phase: 0}}
recovery: {{backoff_steps: [1, 2], max_replans: 1}}
robots:
{robots}
check: {{properties: [no_collision, no_stuck]}}
"""
    path = directory / f"random-{k}.yaml"
    path.write_text(text)
    return path


def test_spin_equals_explicit_on_30_random_scenarios(tmp_path: Path) -> None:
    rng = random.Random(RANDOM_SEED)
    props = ["no_collision", "no_stuck"]
    compared = 0
    tally: dict[tuple[str, str], int] = {}
    k = 0
    while compared < RANDOM_COUNT:
        k += 1
        path = random_scenario(rng, k, tmp_path)
        check = run("check", path, "--json")
        if check.code != 0 or json.loads(check.stdout)["errors"]:
            continue  # an unreachable goal: draw again (the seed fixes the sequence)
        expected = bmc(path, props, tmp_path / "bmc")
        _, data = spin(path, props, tmp_path / "spin")
        got = {p: data["properties"][p]["verdict"] for p in props}
        assert got == {p: expected[p]["verdict"] for p in props}, path.read_text()
        for p in props:
            tally[(p, got[p])] = tally.get((p, got[p]), 0) + 1
        compared += 1
    # the sample must exercise both verdicts of no_collision and of no_stuck, or the
    # test would pass on a checker that always says "holds"
    print("differential tally:", sorted(tally.items()))
    for p in props:
        assert tally.get((p, "violated"), 0) > 0 and tally.get((p, "holds"), 0) > 0, tally
