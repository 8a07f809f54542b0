"""`tamodel simulate --replay`: a random run's trace re-runs to the same final state.

Through the command line (in-process, tests/inprocess.py: the code a shell runs, with
one shared model build; one replay of each outcome also runs the real program, to pin
the exit code a shell sees): a trace written by `--trace` replays with the original
exit code and says so; a trace from another scenario (one speed changed) is refused as
bad input (exit 2) naming the scenario hash mismatch, never with a traceback; an edited
trace is reported as not reproduced; an impossible recorded choice is bad input.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import inprocess
import pytest

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
MAPS = Path(__file__).resolve().parent.parent / "maps"
SCENARIO = SCENARIOS / "small-merge-any.yaml"  # phase any + jitter: every run has choices


def tamodel(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """`tamodel ARGS` in this process; an exception escaping main() fails the test."""
    done = inprocess.run(*args)
    assert done.traceback is None, done.traceback
    return subprocess.CompletedProcess(list(map(str, args)), done.code, done.stdout,
                                       done.stderr)


def tamodel_process(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """The real program, `python -m tamodel ARGS`."""
    return subprocess.run([sys.executable, "-m", "tamodel", *map(str, args)],
                          capture_output=True, text=True, timeout=120, check=False)


def simulate(scenario: Path, trace: Path, seed: int) -> tuple[int, dict[str, Any]]:
    done = tamodel("simulate", scenario, "--seed", str(seed), "--trace", trace, "--json")
    assert done.returncode in (0, 1), done.stderr
    return done.returncode, json.loads(done.stdout)


def assert_clean_error(done: subprocess.CompletedProcess[str], *words: str) -> None:
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and "Traceback" not in done.stdout
    assert done.stdout == ""
    for word in words:
        assert word in done.stderr


# seed 1: every property holds (exit 0); seed 25: a merge collision (exit 1)
@pytest.mark.parametrize(("seed", "code"), [(1, 0), (25, 1)])
def test_random_run_replays_to_the_same_outcome(tmp_path: Path, seed: int, code: int) -> None:
    trace = tmp_path / "run.json"
    rc, data = simulate(SCENARIO, trace, seed)
    assert rc == code
    assert data["choices"] > 2  # two phases and a jitter per move at least
    saved = json.loads(trace.read_text())
    assert saved["format"] == "tamodel-trace" and saved["choices"]

    text = tamodel_process("simulate", SCENARIO, "--replay", trace)
    assert text.returncode == rc, text.stderr
    assert "replay: reproduced the trace exactly" in text.stdout

    js = tamodel("simulate", SCENARIO, "--replay", trace, "--json")
    assert js.returncode == rc
    replayed = json.loads(js.stdout)
    assert replayed["replay"] == {"reproduced": True, "difference": None}
    assert replayed["end"] == data["end"] and replayed["end_ms"] == data["end_ms"]
    assert replayed["robots"] == data["robots"]
    assert replayed["violations"] == data["violations"]
    verdict = {k: v["verdict"] for k, v in replayed["properties"].items()}
    assert verdict == {k: v["verdict"] for k, v in data["properties"].items()}
    assert (verdict["no_collision"] == "violated") is (code == 1)


def copy_scenario(tmp_path: Path, old: str = "", new: str = "") -> Path:
    """The scenario in tmp_path with an absolute map path (and one edit)."""
    text = SCENARIO.read_text()
    text = text.replace("map: ../maps/small12.yaml", f"map: {MAPS / 'small12.yaml'}")
    assert str(MAPS) in text
    if old:
        assert old in text
        text = text.replace(old, new, 1)
    path = tmp_path / "copy.yaml"
    path.write_text(text)
    return path


def test_changed_scenario_refuses_the_trace(tmp_path: Path) -> None:
    trace = tmp_path / "run.json"
    rc, _ = simulate(SCENARIO, trace, 25)
    # same content elsewhere: the digest ignores where the file lives
    same = tamodel("simulate", copy_scenario(tmp_path), "--replay", trace)
    assert same.returncode == rc and "reproduced the trace exactly" in same.stdout
    # one speed changed: another scenario
    changed = copy_scenario(tmp_path, "  speed: 0.5", "  speed: 0.45")
    done = tamodel("simulate", changed, "--replay", trace)
    assert_clean_error(done, "scenario hash mismatch", str(trace))
    done = tamodel("simulate", changed, "--replay", trace, "--json")
    assert_clean_error(done, "scenario hash mismatch")


def test_edited_trace_is_not_reproduced(tmp_path: Path) -> None:
    trace = tmp_path / "run.json"
    simulate(SCENARIO, trace, 25)
    raw = json.loads(trace.read_text())
    raw["steps"][3]["robots"][0]["pos"] = [0.0, 0.0]
    trace.write_text(json.dumps(raw))
    done = tamodel("simulate", SCENARIO, "--replay", trace, "--json")
    assert done.returncode == 1
    replay = json.loads(done.stdout)["replay"]
    assert replay["reproduced"] is False
    assert replay["difference"].startswith("step 3 ") and "pos" in replay["difference"]
    text = tamodel("simulate", SCENARIO, "--replay", trace)
    assert text.returncode == 1 and "replay: NOT reproduced: step 3" in text.stdout


def test_impossible_choice_is_bad_input(tmp_path: Path) -> None:
    trace = tmp_path / "run.json"
    simulate(SCENARIO, trace, 25)
    raw = json.loads(trace.read_text())
    first = raw["choices"][0]
    assert first["label"] == "phase"
    first["values"]["ph"] = 999  # phases are 0..139
    trace.write_text(json.dumps(raw))
    done = tamodel("simulate", SCENARIO, "--replay", trace)
    assert_clean_error(done, "not possible in this model", "choices")
