"""`tamodel sweep`: the grid, per-point verdicts equal to `bmc`, resuming, crashes,
bisection, and the Ray and Dask backends giving the local results point by point."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from tamodel.errors import InputError
from tamodel.sweep import backends
from tamodel.sweep.grid import apply, parse_vary
from tamodel.sweep.point import Job, run_point
from tests.inprocess import run

ROOT = Path(__file__).resolve().parent.parent
WAIT_PASS = ROOT / "scenarios" / "wait-pass.yaml"
# wait-pass is safe at 1.4 and 1.7 m/s and collides at 2.0 with 140 ms scans, but not
# with 100 ms ones (measured); the grid is speed x scan period
GRID = ("--vary", "defaults.speed=1.4,1.7,2.0", "--vary", "laser.rate=100,140")


def records(out: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def comparable(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A record without what differs between two runs of the same point (times, where)."""
    keep = ("index", "point", "verdicts", "overall", "complete", "engine", "time_ms", "error")
    return [{k: r.get(k) for k in keep} | {"traces": sorted(Path(t).name for t in
                                                            r["traces"].values())}
            for r in recs]


def sweep(out: Path, *extra: str, grid: tuple[str, ...] = GRID) -> Any:
    return run("sweep", WAIT_PASS, *grid, "--engine", "explicit", "--workers", "2",
               "--out", out, "--json", *extra)


def test_ranges_are_exact_decimals_and_lists_keep_yaml_types() -> None:
    speeds = parse_vary("defaults.speed=0.4:2.0:0.1").values
    assert len(speeds) == 17 and speeds[0] == 0.4 and speeds[-1] == 2.0 and 0.7 in speeds
    assert parse_vary("laser.rate=70,100,140").values == (70, 100, 140)
    assert parse_vary("laser.rate=100:200:50").values == (100, 150, 200)
    for bad in ("defaults.speed", "defaults.speed=2:1:0.1", "x=1:2", "x=1,1"):
        with pytest.raises(InputError):
            parse_vary(bad)


def test_a_fleet_default_replaces_what_each_robot_gives_and_a_robot_key_wins() -> None:
    raw = {"defaults": {"speed": 0.5}, "robots": [{"id": "a", "speed": 1.6}, {"id": "b"}]}
    out = apply(raw, {"defaults.speed": 0.9, "robots.b.speed": 0.3})
    assert out["defaults"]["speed"] == 0.9
    assert out["robots"] == [{"id": "a"}, {"id": "b", "speed": 0.3}]
    assert raw["robots"][0]["speed"] == 1.6  # the input is not changed
    with pytest.raises(InputError, match="no robot with this id"):
        apply(raw, {"robots.zz.speed": 1.0})


def test_every_point_has_the_verdicts_bmc_gives_its_scenario_file(tmp_path: Path) -> None:
    r = sweep(tmp_path / "sw")
    assert r.code == 0, r.stderr
    data = json.loads(r.stdout)
    assert data["counts"] == {"safe": 5, "violated": 1}
    raw = yaml.safe_load(WAIT_PASS.read_text())
    raw["map"] = str(ROOT / "maps" / "small12.yaml")
    for rec in data["records"]:
        point_file = tmp_path / f"point{rec['index']}.yaml"
        point_file.write_text(yaml.safe_dump(apply(raw, rec["point"])))
        bmc = run("bmc", point_file, "--engine", "explicit", "--json", "--out", tmp_path / "b")
        expected = {n: v["verdict"] for n, v in json.loads(bmc.stdout)["properties"].items()}
        assert rec["verdicts"] == expected, rec["point"]
    # the table and the picture are there, one row per point
    rows = list(csv.DictReader((tmp_path / "sw" / "summary.csv").open()))
    assert [row["overall"] for row in rows] == [rec["overall"] for rec in data["records"]]
    assert (tmp_path / "sw" / "verdicts.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a violated point's trace replays in the interpreter (it is the point's scenario)
    hit = next(rec for rec in data["records"] if rec["overall"] == "violated")
    point_file = tmp_path / f"point{hit['index']}.yaml"
    replay = run("simulate", point_file, "--replay", hit["traces"]["no_collision"], "--json")
    assert replay.code == 1 and json.loads(replay.stdout)["properties"]["no_collision"][
        "verdict"] == "violated"


def test_a_bad_key_is_one_error_before_anything_is_written(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    r = run("sweep", WAIT_PASS, "--vary", "laser.rat=100,140", "--out", out)
    assert r.code == 2 and r.traceback is None
    assert "laser" in r.stderr and "rat" in r.stderr and "sweep point" in r.stderr
    r = run("sweep", WAIT_PASS, "--vary", "defaults.speed=0.5,-1", "--out", out)
    assert r.code == 2 and "defaults.speed" in r.stderr
    assert not out.exists()
    one = ("--vary", "defaults.speed=1.4")  # one point: the refusal reads the directory
    assert sweep(out, grid=one).code == 0
    again = sweep(out, grid=one)  # a second sweep into the same directory is refused, not mixed in
    assert again.code == 2 and "--resume" in again.stderr


def test_an_interrupted_sweep_resumes_to_the_same_results(tmp_path: Path) -> None:
    whole = tmp_path / "whole"
    assert sweep(whole).code == 0
    cut = tmp_path / "cut"
    cmd = [sys.executable, "-m", "tamodel", "sweep", str(WAIT_PASS), *GRID, "--engine",
           "explicit", "--workers", "1", "--out", str(cut)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        for _ in range(600):
            if (cut / "results.jsonl").exists() and len(records(cut)) >= 2:
                break
            time.sleep(0.1)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and its worker, mid-sweep
        proc.wait()
    done = len(records(cut))
    assert 2 <= done < 6
    resumed = sweep(cut, "--resume")
    assert resumed.code == 0, resumed.stderr
    assert f"{done} already done" in resumed.stderr
    assert comparable(records(cut)) == comparable(records(whole))


def test_a_dying_worker_costs_its_point_one_retry_not_the_sweep(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = tmp_path / "calls"
    calls.mkdir()

    def flaky(job: Job) -> dict[str, Any]:
        (calls / f"{job.index}-{time.monotonic_ns()}").touch()
        if job.point["defaults.speed"] == 1.7 and job.point["laser.rate"] == 100:
            os._exit(9)  # the forked worker dies without a word
        return run_point(job)

    monkeypatch.setattr(backends, "run_point", flaky)  # forked workers inherit it
    r = sweep(tmp_path / "sw")
    assert r.code == 3  # the envelope has a gap
    data = json.loads(r.stdout)
    bad = [rec for rec in data["records"] if rec["overall"] == "error"]
    assert len(bad) == 1 and "exit code 9" in bad[0]["error"] and bad[0]["attempts"] == 2
    assert data["counts"] == {"safe": 4, "violated": 1, "error": 1}
    assert len(list(calls.glob("2-*"))) == 2  # index 2 is (1.7, 100): run twice


def test_bisection_finds_the_boundary_with_fewer_points(tmp_path: Path) -> None:
    speeds = ("--vary", "defaults.speed=0.2:2.0:0.1")
    full = run("sweep", WAIT_PASS, *speeds, "--engine", "explicit", "--out", tmp_path / "g",
               "--json")
    grid = {rec["point"]["defaults.speed"]: rec["overall"]
            for rec in json.loads(full.stdout)["records"]}
    r = run("sweep", WAIT_PASS, *speeds, "--monotone", "defaults.speed", "--engine",
            "explicit", "--out", tmp_path / "b", "--json")
    data = json.loads(r.stdout)
    (b,) = data["boundary"]
    assert b["found"] and b["below_verdict"] != b["above_verdict"]
    values = sorted(grid)
    assert values.index(b["above"]) == values.index(b["below"]) + 1
    assert grid[b["below"]] == b["below_verdict"] and grid[b["above"]] == b["above_verdict"]
    assert data["verified"] <= 8 < len(grid) == 19


@pytest.mark.parametrize("name", ["ray", "dask"])
def test_cluster_backends_give_the_local_results_point_by_point(
        tmp_path: Path, name: str) -> None:
    grid = ("--vary", "defaults.speed=1.7,2.0")  # one safe point, one collision
    local = sweep(tmp_path / "local", grid=grid)
    remote = sweep(tmp_path / name, "--backend", name, grid=grid)
    assert remote.code == local.code == 0, remote.stderr
    assert comparable(records(tmp_path / name)) == comparable(records(tmp_path / "local"))


def test_a_missing_extra_is_one_clear_error(tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    r = sweep(tmp_path / "sw", "--backend", "ray")
    assert r.code == 2 and r.traceback is None
    assert "pip install 'tamodel[ray]'" in r.stderr
