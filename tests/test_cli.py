"""End-to-end tests of the `tamodel` command line (DESIGN §10).

The commands run in-process (`tamodel.cli.main`, tests/inprocess.py: the same code a
shell runs, without an interpreter start per call); a few run the real program in a
subprocess, to pin what a shell sees (exit codes, a closed stdout). Every test
asserts on the exit code (0 holds, 1 violated, 2 bad input/usage, 3 unknown), the
`--json` keys scripts rely on, and stderr. Bad input must give one clear line naming
the file and key, exit 2, no traceback and no half-written outputs. Expected values
come from the real map files, the nav2 map-server oracle and the scenario comments.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import inprocess
import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"  # vendored public maps, see tests/data/README.md
ROS = DATA / "ros"
MAPF = DATA / "mapf"
SMALL12 = REPO / "maps" / "small12.yaml"
# the bundled scenarios by absolute path, as the other test files name them: a model is
# built once per path and content (tamodel.system.build_system), so the relative
# "scenarios/..." of the commands below that test paths relative to cwd is another build
BUNDLED = REPO / "scenarios"


@dataclass(frozen=True)
class Finished:
    """What a test reads of a finished command, in-process or not."""

    returncode: int
    stdout: str
    stderr: str


def tamodel(*args: str | Path, cwd: Path = REPO, timeout: float = 120) -> Finished:
    """`tamodel ARGS` in this process (from `cwd`); an exception escaping main() fails."""
    with contextlib.chdir(cwd):
        done = inprocess.run(*args, hang_s=int(timeout))
    assert done.traceback is None, done.traceback
    return Finished(done.code, done.stdout, done.stderr)


def tamodel_process(*args: str | Path, cwd: Path = REPO, timeout: float = 120) -> Finished:
    """Run the real program, `python -m tamodel ARGS`, and capture everything."""
    done = subprocess.run([sys.executable, "-m", "tamodel", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, check=False)
    return Finished(done.returncode, done.stdout, done.stderr)


def ok_json(result: Finished, code: int = 0) -> Any:
    """The stdout JSON of a run that must end with `code` and never show a traceback."""
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == code, (result.returncode, result.stdout, result.stderr)
    return json.loads(result.stdout)


def error_line(result: Finished, *names: str | Path) -> str:
    """Assert exit 2, no traceback, exactly one error line on stderr naming every `names`."""
    assert "Traceback" not in result.stderr, result.stderr
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    errors = [ln for ln in result.stderr.splitlines() if "error:" in ln]
    assert len(errors) == 1, result.stderr
    for name in names:
        assert str(name) in errors[0], (name, errors[0])
    return errors[0]


def png_size(path: Path) -> tuple[int, int]:
    with Image.open(path) as img:
        assert img.format == "PNG"
        return img.size


# -- scenario and map files written for the bad-input tests ------------------------------
SCENARIO_HEAD = f"""name: probe
map: {SMALL12}
defaults: {{speed: 0.5, tolerance: 0}}
laser: {{rate: 140, phase: 0}}
robots:
"""
ROBOT_A = "  - {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}}\n"


def write(tmp: Path, name: str, text: str) -> Path:
    path = tmp / name
    path.write_text(text)
    return path


def split_room_pgm(width: int = 14, height: int = 14, keep: int | None = None) -> bytes:
    """A room split in two by a full-height wall at image column 7 (0 = wall, 254 = free).

    Left half: columns 1-6, right half: columns 8-12; with 0.255 m cells the planner
    inflates by one cell, leaving columns 2-5 and 9-11 usable, so the halves never meet.
    `keep` truncates the pixel data to that many bytes.
    """
    pixels = bytearray()
    for row in range(height):
        for col in range(width):
            wall = row in (0, height - 1) or col in (0, width - 1, 7)
            pixels.append(0 if wall else 254)
    body = bytes(pixels if keep is None else pixels[:keep])
    return b"P5\n%d %d\n255\n" % (width, height) + body


MAP_YAML = ("image: {image}\nresolution: 0.255\norigin: [0, 0, 0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\n")


def split_room(tmp: Path, keep: int | None = None) -> Path:
    (tmp / "split.pgm").write_bytes(split_room_pgm(keep=keep))
    return write(tmp, "split.yaml", MAP_YAML.format(image="split.pgm"))


# -- 1. map --------------------------------------------------------------------------------
def expected_counts() -> dict[str, int]:
    """free/occupied/unknown from the nav2 oracle file (0 free, 100 occupied, else unknown)."""
    values = [v for line in (ROS / "nav2_testmap_expected.txt").read_text().splitlines()
              if not line.startswith("#") for v in line.split()]
    assert len(values) == 100
    return {"free": values.count("0"), "occupied": values.count("100"),
            "unknown": len(values) - values.count("0") - values.count("100")}


@pytest.mark.parametrize("yaml_name", ["nav2_testmap_pgm.yaml", "nav2_testmap.yaml"])
def test_map_nav2_testmap_matches_map_server(yaml_name: str) -> None:
    data = ok_json(tamodel("map", ROS / yaml_name, "--json"))
    assert (data["width"], data["height"]) == (10, 10)
    assert data["resolution"] == pytest.approx(0.1)
    assert data["origin"] == pytest.approx([2.0, 3.0, 1.0])
    counts = expected_counts()
    assert counts == {"free": 71, "occupied": 29, "unknown": 0}  # the oracle as read by hand
    assert {k: data[k] for k in counts} == counts


def test_map_png_is_the_map(tmp_path: Path) -> None:
    out = tmp_path / "out.png"
    data = ok_json(tamodel("map", ROS / "nav2_testmap.yaml", "--json", "--png", out))
    assert data["png"] == str(out)
    w, h = png_size(out)
    assert w == h and w % 10 == 0 and 10 <= w <= 4000  # whole pixels per cell, square map
    with Image.open(out) as img:
        rgb = img.convert("RGB")
        # oracle: bottom image row all free; top row starts with an occupied pixel
        assert rgb.getpixel((0, h - 1)) == (255, 255, 255)
        assert rgb.getpixel((0, 0)) == (0, 0, 0)


@pytest.mark.parametrize("args", [
    (ROS / "turtlebot3_world.yaml",),
    (ROS / "nav2_depot.yaml",),
    *[(p, "--resolution", "0.5") for p in sorted(MAPF.glob("*.map"))],
], ids=lambda a: Path(a[0]).name)
def test_map_real_maps_counts_add_up(args: tuple[Any, ...]) -> None:
    data = ok_json(tamodel("map", *args, "--json"))
    assert data["width"] > 0 and data["height"] > 0
    assert data["free"] + data["occupied"] + data["unknown"] == data["width"] * data["height"]
    assert data["free"] > 0
    if args[0].suffix == ".map":
        assert data["resolution"] == pytest.approx(0.5)
        assert data["unknown"] == 0  # MovingAI cells are free or blocked


# -- 2./3. check and plan ------------------------------------------------------------------
@pytest.mark.xdist_group("thesis-working")  # its worker builds it (the same path: one build)
def test_check_thesis_working_json() -> None:
    data = ok_json(tamodel("check", BUNDLED / "thesis-working.yaml", "--json"))
    assert data["errors"] == []
    assert isinstance(data["warnings"], list)
    assert [r["id"] for r in data["robots"]] == ["r1", "r2", "r3", "r4", "r5"]
    for r, speed in zip(data["robots"], [1.5, 0.7, 0.7, 0.8, 1.2], strict=True):
        assert r["route_length"] > 0
        # DESIGN §4: edge_ms = round(1000 * res / speed), res 0.255 m
        assert r["edge_ms"] == math.floor(1000 * 0.255 / speed + 0.5)


@pytest.mark.xdist_group("thesis-nonworking")  # its worker builds it
def test_check_thesis_nonworking_warns_scan_rate() -> None:
    result = tamodel("check", BUNDLED / "thesis-nonworking.yaml")
    assert result.returncode == 0, result.stderr
    warnings = [ln for ln in result.stdout.splitlines() if ln.startswith("warning:")]
    assert warnings and all("1.6 m/s" in w and "scan-rate rule" in w and "0.91 m/s" in w
                            for w in warnings)


@pytest.mark.xdist_group("thesis-working")  # its worker builds it
def test_plan_writes_png(tmp_path: Path) -> None:
    out = tmp_path / "p.png"
    result = tamodel("plan", BUNDLED / "thesis-working.yaml", "--png", out)
    assert result.returncode == 0, result.stderr
    w, h = png_size(out)
    assert w >= 50 and h >= 50  # the 50x50 map at one pixel per cell at least


# -- 4. bad input --------------------------------------------------------------------------
def test_missing_scenario(tmp_path: Path) -> None:
    error_line(tamodel_process("check", tmp_path / "nope.yaml"), tmp_path / "nope.yaml",
               "not found")


def test_unreadable_scenario(tmp_path: Path) -> None:
    """chmod 000 does not stop root, so a directory stands in for an unreadable file."""
    path = tmp_path / "locked.yaml"
    if os.geteuid() == 0:
        path.mkdir()
    else:
        path.write_text(SCENARIO_HEAD + ROBOT_A)
        path.chmod(0)
    error_line(tamodel("check", path), path)


def test_malformed_yaml(tmp_path: Path) -> None:
    path = write(tmp_path, "bad.yaml", "name: x\nrobots: [\n  - {id: a\n")
    error_line(tamodel("check", path), path, "line 3")


def test_truncated_pgm_in_map_yaml(tmp_path: Path) -> None:
    map_yaml = split_room(tmp_path, keep=37)
    error_line(tamodel("map", map_yaml), "split.pgm", "pixel data")
    sc = write(tmp_path, "sc.yaml", SCENARIO_HEAD.replace(str(SMALL12), str(map_yaml)) + ROBOT_A)
    error_line(tamodel("check", sc), "split.pgm", "truncated")


@pytest.mark.parametrize("cmd", ["check", "simulate", "bmc"])  # prove shares bmc's loading
def test_start_in_obstacle(tmp_path: Path, cmd: str) -> None:
    """Pixel (0, 0) is the border wall of small12; every command names robots[1].start."""
    sc = write(tmp_path, "sc.yaml", SCENARIO_HEAD + ROBOT_A
               + "  - {id: b, start: {pixel: [0, 0]}, goal: {cell: [5, 6]}}\n")
    extra: list[str | Path] = ["--out", tmp_path / "out"] if cmd == "bmc" else []
    error_line(tamodel(cmd, sc, *extra), "sc.yaml", "robots[1].start")
    assert not (tmp_path / "out").exists()


def test_check_errors_also_in_json(tmp_path: Path) -> None:
    sc = write(tmp_path, "sc.yaml", SCENARIO_HEAD
               + "  - {id: b, start: {pixel: [0, 0]}, goal: {cell: [5, 6]}}\n")
    result = tamodel("check", sc, "--json")
    error_line(result, "robots[0].start")
    data = json.loads(result.stdout)
    assert len(data["errors"]) == 1 and "robots[0].start" in data["errors"][0]


@pytest.mark.parametrize("cmd", ["check", "plan", "simulate"])
def test_unreachable_goal(tmp_path: Path, cmd: str) -> None:
    map_yaml = split_room(tmp_path)
    ok_json(tamodel("map", map_yaml, "--json"))  # the map itself is fine
    sc = write(tmp_path, "sc.yaml", SCENARIO_HEAD.replace(str(SMALL12), str(map_yaml))
               + "  - {id: a, start: {pixel: [7, 3]}, goal: {pixel: [7, 10]}}\n")
    extra: list[str | Path] = ["--png", tmp_path / "p.png"] if cmd == "plan" else []
    error_line(tamodel(cmd, sc, *extra), "sc.yaml", "robots[0].goal", "unreachable")
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("robot, key, words", [
    ("  - {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}, speed: -1}\n",
     "robots[0].speed", ["> 0"]),
    (ROBOT_A + ROBOT_A.replace("3]}", "6]}"), "robots[1].id", ["duplicate", "'a'"]),
    ("  - {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}, sped: 1}\n",
     "robots[0].sped", ["did you mean 'speed'"]),
], ids=["negative-speed", "duplicate-id", "unknown-key"])
def test_bad_robot_fields(tmp_path: Path, robot: str, key: str, words: list[str]) -> None:
    sc = write(tmp_path, "sc.yaml", SCENARIO_HEAD + robot)
    error_line(tamodel("check", sc), "sc.yaml", key, *words)


def test_unknown_top_level_key_did_you_mean(tmp_path: Path) -> None:
    sc = write(tmp_path, "sc.yaml", SCENARIO_HEAD.replace("laser:", "lazer:") + ROBOT_A)
    error_line(tamodel("check", sc), "sc.yaml", "lazer", "did you mean 'laser'")


def test_bmc_unknown_property_is_usage_error(tmp_path: Path) -> None:
    result = tamodel_process("bmc", "scenarios/small-merge.yaml", "--property", "no_crash",
                     "--out", tmp_path)
    error_line(result, "--property", "no_crash")
    assert result.stderr.startswith("usage:")


@pytest.mark.parametrize("args", [
    ("bmc", "--timeout", "-1"), ("bmc", "--depth", "0"), ("prove", "--timeout", "0"),
    ("simulate", "--horizon", "-5"),
], ids=lambda a: " ".join(a))
def test_bad_numbers_are_usage_errors(args: tuple[str, ...], tmp_path: Path) -> None:
    out: list[str | Path] = [] if args[0] == "simulate" else ["--out", tmp_path]
    result = tamodel(args[0], "scenarios/small-merge.yaml", *args[1:], *out)
    error_line(result, args[1])
    assert result.stderr.startswith("usage:")


def test_replay_of_non_json_file(tmp_path: Path) -> None:
    bad = write(tmp_path, "t.json", "name: not json\n")
    error_line(tamodel("simulate", "scenarios/small-merge.yaml", "--replay", bad),
               "t.json", "not JSON")
    error_line(tamodel("simulate", "scenarios/small-merge.yaml", "--replay", tmp_path / "no.json"),
               "no.json", "not found")


def test_replay_of_wrong_scenario(tmp_path: Path, merge_bmc: dict[str, Any]) -> None:
    trace = merge_bmc["properties"]["no_collision"]["trace"]
    error_line(tamodel("simulate", "scenarios/merge-2.yaml", "--replay", trace), trace, "digest")


def test_map_missing_file(tmp_path: Path) -> None:
    error_line(tamodel("map", tmp_path / "gone.yaml"), "gone.yaml", "not found")
    error_line(tamodel("map", tmp_path / "gone.map"), "gone.map", "not found")


def test_output_paths_checked_before_work(tmp_path: Path) -> None:
    """A directory where a file must go (or the reverse) is bad input and writes nothing."""
    trace = tmp_path / "t.json"
    result = tamodel("simulate", "scenarios/small-merge.yaml", "--trace", trace, "--png", tmp_path)
    error_line(result, "--png", "directory")
    assert not trace.exists()
    error_line(tamodel("simulate", "scenarios/small-merge.yaml", "--trace", tmp_path), "--trace")
    not_dir = write(tmp_path, "file", "x")
    error_line(tamodel("bmc", "scenarios/small-merge.yaml", "--out", not_dir), "--out")
    assert not_dir.read_text() == "x"
    error_line(tamodel("map", SMALL12, "--png", tmp_path), "--png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_closed_stdout_keeps_exit_code() -> None:
    """`tamodel ... | head -1`: the reader leaving must not turn a verdict into a traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "tamodel", "map", str(SMALL12), "--json"],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the program has imported enough to print anything
    stderr = proc.stderr.read()
    assert proc.wait(timeout=60) == 0
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr


# -- 5. simulate ---------------------------------------------------------------------------
@pytest.mark.xdist_group("thesis-working")  # its worker builds it
def test_simulate_thesis_working() -> None:
    data = ok_json(tamodel("simulate", BUNDLED / "thesis-working.yaml", "--json"))
    assert data["properties"]["no_collision"]["verdict"] == "holds"
    assert data["properties"]["all_reach"]["verdict"] == "holds"
    assert [r["id"] for r in data["robots"]] == ["r1", "r2", "r3", "r4", "r5"]
    for r in data["robots"]:
        assert r["final_mode"] == "DONE"
        assert isinstance(r["arrival_ms"], int) and r["arrival_ms"] > 0


# -- 6. bmc and replay ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def merge_bmc(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """`bmc small-merge` once for the module: its JSON plus the paths it wrote."""
    tmp = tmp_path_factory.mktemp("merge")
    picture = tmp / "c.png"
    data = ok_json(tamodel("bmc", "scenarios/small-merge.yaml", "--json", "--out", tmp / "out",
                           "--png", picture), code=1)
    data["_png"] = picture
    return dict(data)


def test_bmc_small_merge_collides(merge_bmc: dict[str, Any]) -> None:
    nc = merge_bmc["properties"]["no_collision"]
    assert nc["verdict"] == "violated"
    assert Path(nc["trace"]).is_file()
    assert json.loads(Path(nc["trace"]).read_text())["format"] == "tamodel-trace"
    # scenario comment: centres below 0.2 m from t = 510 - 200*sqrt(2) = 227.157 ms
    assert nc["time_ms"] == math.floor(510 - 200 * math.sqrt(2))
    w, h = png_size(merge_bmc["_png"])
    assert w >= 12 and h >= 12
    assert {r["id"] for r in merge_bmc["robots"]} == {"east", "north"}


def test_replay_of_bmc_trace_reproduces(merge_bmc: dict[str, Any]) -> None:
    trace = merge_bmc["properties"]["no_collision"]["trace"]
    data = ok_json(tamodel("simulate", "scenarios/small-merge.yaml", "--replay", trace,
                           "--json"), code=1)
    assert data["replay"]["reproduced"] is True
    assert data["properties"]["no_collision"]["verdict"] == "violated"
    assert data["properties"]["no_collision"]["time_ms"] == merge_bmc["properties"][
        "no_collision"]["time_ms"]


def test_bmc_merge2_holds_for_horizon(tmp_path: Path) -> None:
    result = tamodel("bmc", "scenarios/merge-2.yaml", "--property", "no_collision", "--json",
                     "--out", tmp_path)
    data = ok_json(result)
    assert list(data["properties"]) == ["no_collision"]
    assert data["properties"]["no_collision"]["verdict"] == "holds"
    assert data["properties"]["no_collision"]["scope"] == "horizon"
    assert list(tmp_path.iterdir()) == []  # no counterexample, no trace file


def test_bmc_corridor_headon_stuck(tmp_path: Path) -> None:
    data = ok_json(tamodel("bmc", "scenarios/corridor-headon.yaml", "--property", "no_stuck",
                           "--json", "--out", tmp_path), code=1)
    ns = data["properties"]["no_stuck"]
    assert ns["verdict"] == "violated" and isinstance(ns["time_ms"], int)
    assert Path(ns["trace"]).parent == tmp_path and Path(ns["trace"]).is_file()


@pytest.mark.xdist_group("thesis-working")  # its worker builds it
def test_bmc_z3_deterministic_thesis_working(tmp_path: Path) -> None:
    data = ok_json(tamodel("bmc", BUNDLED / "thesis-working.yaml", "--property", "no_collision",
                           "--engine", "z3", "--json", "--out", tmp_path))
    assert data["engine"] == "z3"
    assert data["properties"]["no_collision"]["verdict"] == "holds"


# -- 7. prove ------------------------------------------------------------------------------
def test_prove_merge2(tmp_path: Path) -> None:
    data = ok_json(tamodel("prove", "scenarios/merge-2.yaml", "--json", "--out", tmp_path))
    assert data["properties"]["no_collision"]["verdict"] == "proved"


# -- 8. timeout ----------------------------------------------------------------------------
@pytest.mark.xdist_group("thesis-working-noisy")  # its worker has the model built
@pytest.mark.xdist_group("thesis-working-noisy")  # its worker has the model built
def test_timeout_is_unknown_verdict(tmp_path: Path) -> None:
    """A run out of time is verdict `unknown`, exit 3, and stops close to the limit (the
    exit code a shell sees for it: tests/test_hostile_input.py, in a subprocess)."""
    result = tamodel("bmc", BUNDLED / "thesis-working-noisy.yaml", "--engine", "z3",
                     "--timeout", "0.5", "--property", "no_stuck", "--json", "--out", tmp_path)
    data = ok_json(result, code=3)
    assert data["properties"]["no_stuck"]["verdict"] == "unknown"
    assert data["stopped"] == "timeout"
    assert data["elapsed_s"] < 0.5 + 5  # the engine's own clock: the deadline is honoured


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # its worker has the model built
def test_prove_stops_at_the_timeout_inside_one_wide_instant(tmp_path: Path) -> None:
    """The noisy case's first instant alone has every phase vector as a branch: the
    exploration must stop inside it (it ran on for over 10 minutes before)."""
    started = time.monotonic()
    result = tamodel("prove", BUNDLED / "thesis-nonworking-noisy.yaml", "--timeout", "0.5",
                     "--max-states", "100000000", "--json", "--out", tmp_path)
    data = ok_json(result, code=3)
    assert data["stopped"] == "timeout"
    assert {v["verdict"] for v in data["properties"].values()} == {"unknown"}
    assert data["elapsed_s"] < 0.5 + 5  # the engine's own clock: the deadline is honoured
    assert time.monotonic() - started < 0.5 + 60  # a hang detector (model build under load)


def test_simulate_does_not_claim_no_livelock_for_a_run_cut_at_the_horizon() -> None:
    """merge-2's one run reaches the horizon with col still moving: no_livelock is
    unknown for it (as `tamodel run` says), while a run that ends decides it."""
    cut = ok_json(tamodel("simulate", "scenarios/merge-2.yaml", "--json"), code=1)
    assert cut["end"] == "horizon"
    assert cut["properties"]["no_livelock"]["verdict"] == "unknown"
    ended = ok_json(tamodel("simulate", "scenarios/follow-2.yaml", "--json"))
    assert ended["end"] == "finished"
    assert ended["properties"]["no_livelock"]["verdict"] == "holds"
