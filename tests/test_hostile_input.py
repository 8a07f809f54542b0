"""Hostile input (issue 13): each input that used to end in a traceback or a hang now
gets one `tamodel: error: FILE: KEY: ...` line and exit 2, found while loading, before
any work starts. One test per class of input; the README's Limits table names each
limit these hit.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from inprocess import one_error, run

from tamodel import limits
from tamodel.scenario_loader import load_scenario

REPO = Path(__file__).resolve().parents[1]
SMALL12 = REPO / "maps" / "small12.yaml"
ROBOT_A = "  - {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}}\n"
ROBOT_B = "  - {id: b, start: {cell: [8, 8]}, goal: {cell: [8, 3]}}\n"
BIG = "1" + "0" * 400  # 10**400: an int to YAML, too large for a float


def scenario(tmp: Path, *, defaults: str = "speed: 0.5, tolerance: 0", laser: str = "rate: 140",
             extra: str = "", robots: str = ROBOT_A, map_line: str | None = None) -> Path:
    text = (f"name: probe\n{map_line or f'map: {SMALL12}'}\ndefaults: {{{defaults}}}\n"
            f"laser: {{{laser}}}\n{extra}robots:\n{robots}")
    path = tmp / "s.yaml"
    path.write_text(text)
    return path


def ros_map(tmp: Path, *, origin: str = "[0, 0, 0]", resolution: str = "0.255",
            image: bytes | None = None, image_name: str = "m.pgm") -> Path:
    (tmp / image_name).write_bytes(image if image is not None else
                                   b"P5\n4 4\n255\n" + bytes([254]) * 16)
    path = tmp / "m.yaml"
    path.write_text(f"image: {image_name}\nresolution: {resolution}\norigin: {origin}\n"
                    "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return path


def error(*args: str | Path) -> str:
    return one_error(run(*args))


# ---- numbers too large for a float or a clock ------------------------------------------


@pytest.mark.parametrize(("field", "key"), [
    ("speed", "defaults.speed"), ("stop_zone", "defaults.stop_zone"),
    ("tolerance", "defaults.tolerance"), ("turn_rate", "defaults.turn_rate"),
])
def test_overflowing_robot_numbers(tmp_path: Path, field: str, key: str) -> None:
    line = error("check", scenario(tmp_path, defaults=f"{field}: {BIG}"))
    assert "s.yaml" in line and key in line and "..." in line  # quoted, but cut short


def test_overflowing_map_numbers(tmp_path: Path) -> None:
    line = error("map", ros_map(tmp_path, origin=f"[{BIG}, 0, 0]"), "--json")
    assert "m.yaml: origin" in line
    line = error("map", ros_map(tmp_path, resolution=BIG))
    assert "m.yaml: resolution" in line
    path = scenario(tmp_path, extra=f"planner: {{inflation: {BIG}}}\n")
    assert "planner.inflation" in error("check", path)
    path = scenario(tmp_path, robots=f"  - {{id: a, start: {{world: [{BIG}, 0]}}, "
                    "goal: {cell: [5, 3]}}\n")
    assert "robots[0].start.world" in error("check", path)


def test_clock_sized_numbers(tmp_path: Path) -> None:
    line = error("bmc", scenario(tmp_path, laser="rate: 1000000000000000000000000000000, "
                                 "phase: any"))
    assert "laser.rate" in line and str(limits.MAX_DURATION_MS) in line
    line = error("check", scenario(tmp_path, defaults="tolerance: 1.0e+308"))
    assert "defaults.tolerance" in line and "larger than the map" in line
    path = scenario(tmp_path, extra="check: {horizon: 10000000000000}\n")
    assert "check.horizon" in error("simulate", path)


def test_crossing_that_rounds_to_zero_is_refused_with_the_largest_speed(tmp_path: Path) -> None:
    path = scenario(tmp_path, defaults="speed: 600, tolerance: 0")
    for command in ("simulate", "bmc"):
        line = error(command, path)
        assert "defaults.speed" in line and "0 ms" in line and "at most 510 m/s" in line
    ok = scenario(tmp_path, defaults="speed: 509, tolerance: 0")
    assert run("simulate", ok).code == 0  # the largest allowed speed still runs


def test_robot_own_field_is_named(tmp_path: Path) -> None:
    robot = "  - {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}, speed: 600}\n"
    assert "robots[0].speed" in error("check", scenario(tmp_path, robots=robot))


@pytest.mark.parametrize("rate", ["4.9e-324", "1.0e-300", "0.01"])
def test_tiny_turn_rate(tmp_path: Path, rate: str) -> None:
    line = error("bmc", scenario(tmp_path, defaults=f"turn_rate: {rate}, tolerance: 0"))
    assert "defaults.turn_rate" in line and "at least 0.05 deg/s" in line


def test_tiny_speed(tmp_path: Path) -> None:
    line = error("bmc", scenario(tmp_path, defaults="speed: 1.0e-9, tolerance: 0"))
    assert "defaults.speed" in line and "at least" in line


@pytest.mark.parametrize("field", ["stop_zone", "length"])
def test_huge_lane(tmp_path: Path, field: str) -> None:
    line = error("bmc", scenario(tmp_path, defaults=f"{field}: 50"))
    assert f"defaults.{field}" in line and f"{limits.MAX_LANE_CELLS} cells" in line


def test_far_laser_on_a_fine_map(tmp_path: Path) -> None:
    image = b"P5\n600 600\n255\n" + bytes([254]) * 360000
    path = scenario(tmp_path, laser="rate: 140, max_range: 1000",
                    map_line=f"map: {ros_map(tmp_path, image=image, resolution='0.05')}")
    line = error("check", path)
    assert "laser.max_range" in line and "12.8 m" in line


# ---- malformed files ------------------------------------------------------------------


def test_pgm_superscript_digits(tmp_path: Path) -> None:
    header = "P5\n4 4\n25\u00b2\n".encode("latin-1")
    line = error("map", ros_map(tmp_path, image=header + bytes(16)))
    assert "m.pgm: maxval" in line
    p2 = "P2\n2 1\n255\n5\u00b2 3\n".encode("latin-1")
    line = error("map", ros_map(tmp_path, image=p2))
    assert "m.pgm: pixel data" in line


def test_png_pixel_cap_before_decoding(tmp_path: Path) -> None:
    """A 60-byte PNG that claims 12000 x 12000 pixels is refused from its header."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 12000, 12000, 8, 0, 0,
                                                                  0, 0))
           + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))
    line = error("map", ros_map(tmp_path, image=png, image_name="m.png"))
    assert "m.png" in line and "map too large" in line and "12000 x 12000" in line


def test_deeply_nested_yaml(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("name: " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert "nested more than 64 levels" in error("check", path)


def test_yaml_alias_bomb_refused_quickly(tmp_path: Path) -> None:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 10)]
    bomb = "\n".join(lines) + "\n"
    path = tmp_path / "s.yaml"
    path.write_text(bomb + f"map: {SMALL12}\nrobots:\n{ROBOT_A}")
    assert "alias bomb" in error("check", path)
    # the same bomb as a value: refused before it is quoted in any message
    path.write_text(bomb.replace("a9: &a9", "speed_bomb: &a9")
                    + f"map: {SMALL12}\ndefaults: {{speed: *a9}}\nrobots:\n{ROBOT_A}")
    assert "alias bomb" in error("check", path)


def test_small_alias_as_value_is_quoted_short(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("x: &x [[1, 2, 3, 4, 5, 6, 7, 8], [1, 2, 3, 4, 5, 6, 7, 8]]\n"
                    f"map: {SMALL12}\ndefaults: {{speed: [*x, *x, *x, *x, *x, *x, *x, *x]}}\n"
                    f"robots:\n{ROBOT_A}")
    line = error("check", path)
    assert "unknown key" in line or "defaults.speed" in line


def test_yaml_merge_keys_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        f"map: {SMALL12}\n"
        "defaults: &d {speed: 0.5, tolerance: 0}\n"
        "robots:\n"
        "  - &r {id: a, start: {cell: [2, 3]}, goal: {cell: [5, 3]}, speed: 0.4}\n"
        "  - {<<: *r, id: b, start: {cell: [8, 8]}, goal: {cell: [8, 3]}}\n"
        "  - {<<: [*r, *d], id: c, start: {cell: [2, 8]}, speed: 0.3}\n")
    s = load_scenario(path)
    assert [(r.id, r.speed, r.start, r.goal) for r in s.robots] == [
        ("a", 0.4, (2, 3), (5, 3)), ("b", 0.4, (8, 8), (8, 3)), ("c", 0.3, (2, 8), (5, 3))]
    path.write_text(f"map: {SMALL12}\nrobots:\n  - {{id: a, id: b}}\n")  # still no duplicates
    assert "duplicate key 'id'" in error("check", path)


def test_nested_and_non_utf8_traces(tmp_path: Path) -> None:
    path = scenario(tmp_path)
    trace = tmp_path / "t.json"
    trace.write_text("[" * 100_000 + "]" * 100_000)
    assert "t.json" in error("simulate", path, "--replay", trace)
    trace.write_bytes(b'{"format": "tamodel-trace", "name": "\xff\xfe"}')
    assert "t.json" in error("simulate", path, "--replay", trace) and "UTF-8" in error(
        "simulate", path, "--replay", trace)


def test_trace_with_huge_or_wrong_numbers(tmp_path: Path) -> None:
    path = scenario(tmp_path)
    trace = tmp_path / "t.json"
    assert run("simulate", path, "--trace", trace).code == 0
    text = trace.read_text()
    for bad, key in (('"horizon": 1e400', "horizon"), ('"horizon": 10000000000000', "horizon"),
                     ('"horizon": true', "horizon"), ('"horizon": NaN', None)):
        import re

        trace.write_text(re.sub(r'"horizon": \d+', bad, text))
        line = error("simulate", path, "--replay", trace)
        assert "t.json" in line and (key is None or f"t.json: {key}" in line), line


# ---- command-line values and outputs ------------------------------------------------------


@pytest.mark.parametrize("engine", ["z3", "search", "explicit"])
def test_timeout_inf_is_a_usage_error(tmp_path: Path, engine: str) -> None:
    r = run("bmc", scenario(tmp_path, laser="rate: 140, phase: any"), "--engine", engine,
            "--timeout", "inf")
    assert r.code == 2 and r.traceback is None and "--timeout" in r.stderr


def test_timeout_inf_for_prove(tmp_path: Path) -> None:
    r = run("prove", scenario(tmp_path), "--engine", "k-induction", "--timeout", "inf")
    assert r.code == 2 and r.traceback is None and "--timeout" in r.stderr


def test_route_tree_limit_names_the_file_and_exits_2(tmp_path: Path) -> None:
    path = scenario(tmp_path, extra="recovery: {route_tree_limit: 1}\n",
                    robots=ROBOT_A + ROBOT_B)
    line = error("bmc", path)
    assert f"{path}: recovery.route_tree_limit" in line and "<input>" not in line


def test_unwritable_out_found_before_any_work(tmp_path: Path) -> None:
    path = scenario(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out in (blocker / "sub", Path("/proc/tamodel-out")):
        r = run("bmc", path, "--out", out)
        assert "--out" in one_error(r)
        assert "building" not in r.stderr  # refused before the model build
    r = run("simulate", path, "--png", tmp_path / "missing" / "x.png")
    assert "--png" in one_error(r) and "running" not in r.stderr


def test_scenario_name_cannot_leave_the_output_directory(tmp_path: Path) -> None:
    path = scenario(tmp_path)
    path.write_text(path.read_text().replace("name: probe", "name: ../../escape"))
    assert "s.yaml: name" in error("check", path)


# ---- the real program: exit codes a shell sees ----------------------------------------------


def test_subprocess_exit_codes(tmp_path: Path) -> None:
    path = scenario(tmp_path, defaults="speed: 600, tolerance: 0")

    def shell(*args: str | Path) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "tamodel", *map(str, args)], cwd=REPO,
                              capture_output=True, text=True, timeout=120, check=False)

    r = shell("bmc", path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count("tamodel: error:") == 1
    r = shell("bmc", path, "--timeout", "inf")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    # a budget that runs out: verdict unknown, exit 3 (the cheapest way to it: 50 states)
    r = shell("bmc", REPO / "scenarios" / "small-merge-any.yaml", "--engine", "explicit",
              "--max-states", "50", "--property", "in_free_space", "--out", tmp_path)
    assert r.returncode == 3 and "Traceback" not in r.stderr, (r.returncode, r.stderr)
    assert "in_free_space  UNKNOWN" in r.stdout, r.stdout


# ---- budgets: time, states, Ctrl-C ---------------------------------------------------------


def test_state_budget_ends_in_unknown_with_the_numbers(tmp_path: Path) -> None:
    """A tree far too wide to enumerate (every phase vector) stops at --max-states: exit 3."""
    r = run("bmc", REPO / "scenarios" / "small-merge-any.yaml", "--engine", "explicit",
            "--max-states", "50", "--property", "in_free_space", "--json",
            "--out", tmp_path)
    assert r.traceback is None and r.code == 3, (r.code, r.stderr[-2000:])
    data = json.loads(r.stdout)
    verdict = data["properties"]["in_free_space"]
    assert verdict["verdict"] == "unknown"
    assert "state budget (--max-states 50)" in verdict["detail"]
    assert data["stats"]["states"] > 50  # the count at which it stopped, in the report


def test_default_state_budget_scales_with_the_state() -> None:
    from tamodel.engines.explicit import default_max_states
    from tamodel.system import build_system

    small = build_system(load_scenario(REPO / "scenarios" / "merge-2.yaml"))
    net = small.network
    entries = (sum(v.size for v in net.variables) + sum(c.size for c in net.clocks)
               + len(net.processes) + 1)
    budget = default_max_states(small)
    assert budget * (32 * entries + 400) <= limits.STATE_MEMORY_BYTES
    assert budget > 100_000  # two robots: a large budget, far above merge-2's state space


def test_interpreter_run_stops_at_its_deadline() -> None:
    """The report's extra run keeps to --timeout: past the deadline it ends at once."""
    import time

    from tamodel.simulate import Interpreter, RandomChooser
    from tamodel.system import build_system

    system = build_system(load_scenario(REPO / "scenarios" / "merge-2.yaml"))
    cut = Interpreter(system.model).run(RandomChooser(0), deadline=time.monotonic() - 1)
    assert cut.trace.end == "timeout" and cut.trace.steps == []
    whole = Interpreter(system.model).run(RandomChooser(0), deadline=time.monotonic() + 3600)
    assert whole.trace.end != "timeout" and whole.trace.steps


def test_ctrl_c_in_search_keeps_the_collision_found(tmp_path: Path) -> None:
    """SIGINT after the search reported a violation: the trace is kept, the rest unknown."""
    import os
    import signal
    import time

    # Start the program as a shell does, with Ctrl-C delivered: an ignored SIGINT is
    # inherited through exec, and in loaded full-suite runs the xdist worker had SIGINT
    # ignored (SIG_IGN, with SIGQUIT: the child's SigIgn 0x1001006), so the search never
    # saw it and ran to its 300 s budget. A handled SIGINT is reset to the default in the
    # child, whose Python then turns it into KeyboardInterrupt.
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "tamodel", "bmc", "scenarios/small-merge-any.yaml",
             "--engine", "search", "--timeout", "300", "--out", str(tmp_path)],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert proc.stderr is not None
    seen = []
    for line in proc.stderr:  # progress lines arrive as the search finds things
        seen.append(line)
        if "search: no_collision violated" in line:
            break
    time.sleep(0.5)
    # the child's signal masks (SigBlk/SigIgn/SigCgt), for the message should it not
    # stop: SIGINT is bit 2 (0x2)
    masks = [ln.strip() for ln in Path(f"/proc/{proc.pid}/status").read_text().splitlines()
             if ln.startswith(("SigBlk", "SigIgn", "SigCgt"))]
    os.kill(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"no stop 120 s after SIGINT; child {masks}; this process: "
                             f"SIGINT {signal.getsignal(signal.SIGINT)}, blocked "
                             f"{signal.pthread_sigmask(signal.SIG_BLOCK, [])}; "
                             f"stderr {''.join(seen)[-500:]} {err[-1500:]}") from None
    assert "Traceback" not in err, err
    assert proc.returncode == 1, (proc.returncode, out, "".join(seen) + err)
    assert "no_collision   VIOLATED" in out and "stopped: interrupted" in out
    assert (tmp_path / "small-merge-any.no_collision.trace.json").is_file()
    assert "in_free_space  UNKNOWN   interrupted" in out
