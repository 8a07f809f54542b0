"""A fuzz suite (issue 13): hostile variants of valid files, and engines against each other.

1. Mutations of a valid scenario, map (ROS YAML, PGM, PNG, MovingAI .map, .scen) and
   trace file: wrong types, extreme numbers, missing and extra keys, truncated and
   corrupted bytes. Every one must end with an exit code (0/1/2/3), never a
   traceback, and a bad one with exactly one `tamodel: error:` line.
2. Random small valid scenarios: the interpreter's run, the explicit engine and the
   z3 engine must agree wherever they decide (a deterministic scenario has one run,
   so there all three must give the same verdicts; with choices, a violating run
   must be one the explicit engine reports).

Hypothesis runs derandomized (a fixed seed) with a small example budget so the file
stays fast; the CLI runs in-process (tests/inprocess.py). Failures it found while it
was written are pinned as plain tests in test_hostile_input.py.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from inprocess import Result, run
from PIL import Image

# TAMODEL_FUZZ_EXAMPLES=500 for a longer hunt; the default keeps the file well under 30 s
EXAMPLES = int(os.environ.get("TAMODEL_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))
WORK = Path(tempfile.mkdtemp(prefix="tamodel-fuzz-"))
TRIED: dict[str, int] = {}
CODES: dict[str, int] = {}  # exit codes seen, per target: how deep the mutations get
_target = [""]


def count(target: str) -> None:
    TRIED[target] = TRIED.get(target, 0) + 1
    _target[0] = target


def settled(r: Result, codes: tuple[int, ...]) -> None:
    """An exit code from `codes`, no traceback, and one error line when it is bad input."""
    key = f"{_target[0]}: exit {r.code}"
    CODES[key] = CODES.get(key, 0) + 1
    assert r.traceback is None, r.traceback
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    assert r.code in codes, (r.code, r.stdout[-1000:], r.stderr[-2000:])
    errors = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    if r.code == 2:
        assert len(errors) == 1, r.stderr[-3000:]
        assert len(errors[0]) <= 700
    else:
        assert not errors, r.stderr[-3000:]


# ---- the valid files the mutations start from ------------------------------------------

ROOM = (
    "@@@@@@@@",
    "@......@",
    "@..@@..@",
    "@......@",
    "@......@",
    "@@@@@@@@",
)


def write_pgm(path: Path, rows: tuple[str, ...]) -> None:
    pixels = bytes(0 if ch == "@" else 254 for row in rows for ch in row)
    path.write_bytes(b"P5\n%d %d\n255\n" % (len(rows[0]), len(rows)) + pixels)


def map_yaml(image: str) -> dict[str, Any]:
    return {"image": image, "resolution": 0.255, "origin": [0.0, 0.0, 0.0], "negate": 0,
            "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}


def base_files() -> dict[str, Path]:
    d = WORK / "base"
    d.mkdir(exist_ok=True)
    write_pgm(d / "room.pgm", ROOM)
    (d / "room.yaml").write_text(yaml.safe_dump(map_yaml("room.pgm")))
    img = Image.new("L", (8, 6), 254)
    for r, row in enumerate(ROOM):
        for c, ch in enumerate(row):
            if ch == "@":
                img.putpixel((c, r), 0)
    img.save(d / "room.png")
    (d / "room-png.yaml").write_text(yaml.safe_dump(map_yaml("room.png")))
    (d / "room.map").write_text("type octile\nheight 6\nwidth 8\nmap\n"
                                + "\n".join(ROOM).replace("@", "@") + "\n")
    (d / "room.scen").write_text("version 1\n0\troom.map\t8\t6\t1\t1\t6\t4\t5.8\n"
                                 "0\troom.map\t8\t6\t6\t1\t1\t4\t5.8\n")
    return {"dir": d, "yaml": d / "room.yaml", "png_yaml": d / "room-png.yaml",
            "pgm": d / "room.pgm", "png": d / "room.png", "map": d / "room.map",
            "scen": d / "room.scen"}


BASE = base_files()


def scenario_doc(map_path: Path = BASE["yaml"]) -> dict[str, Any]:
    return {
        "name": "fz",
        "map": str(map_path),
        "defaults": {"length": 0.2, "width": 0.2, "safe_margin": 0.02, "stop_zone": 0.1,
                     "collision_margin": 0.0, "speed": 0.5, "turn_rate": 360,
                     "max_waiting_time": 600, "scan_first": False, "tolerance": 0},
        "laser": {"rate": 140, "fov": 180, "angle_increment": 2, "max_range": 3.0,
                  "phase": 0, "phase_step": 1},
        "timing": {"jitter": 0},
        "planner": {"inflation": 0, "combine_zigzag": True},
        "recovery": {"backoff_steps": [1], "max_replans": 1, "route_tree_limit": 200},
        "robots": [
            {"id": "a", "start": {"cell": [1, 1]}, "goal": {"cell": [6, 1]}, "speed": 0.6},
            {"id": "b", "start": {"pixel": [1, 6]}, "goal": {"world": [0.4, 0.4]}},
        ],
        "check": {"properties": ["no_collision", "no_stuck", "all_reach"], "horizon": 6000},
    }


# ---- hostile values and mutations ---------------------------------------------------------

HUGE = [10**k for k in (9, 18, 19, 30, 308, 400)]
FLOATS = [math.nan, math.inf, -math.inf, 5e-324, 1e-300, 1e308, -0.0, 0.5, -1.0, 2.5e9]
TEXTS = ["", "any", "auto", "5\u00b2", "\u0665", "1e3", "x" * 5000, "../../etc/passwd",
         "a\x00b", "trinary", "no_collision", "\u202e", "0x10"]

hostile = st.recursive(
    st.one_of(
        st.none(), st.booleans(), st.sampled_from(HUGE), st.sampled_from([-h for h in HUGE]),
        st.integers(-3, 300), st.sampled_from(FLOATS), st.floats(allow_nan=True),
        st.sampled_from(TEXTS), st.text(max_size=12),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(["id", "cell", "x", "speed", "map"]),
                                            inner, max_size=3)),
    max_leaves=6,
)


def paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path in a nested dict/list (the root excluded)."""
    out: list[tuple[Any, ...]] = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) \
        if isinstance(doc, list) else []
    for k, v in items:
        out.append((*prefix, k))
        out += paths(v, (*prefix, k))
    return out


@st.composite
def mutated(draw: st.DrawFn, doc: dict[str, Any]) -> dict[str, Any]:
    """`doc` with one to three edits: a hostile value, a key removed, or an extra key."""
    doc = json.loads(json.dumps(doc))
    for _ in range(draw(st.integers(1, 3))):
        where = paths(doc)
        path = draw(st.sampled_from(where))
        parent: Any = doc
        for k in path[:-1]:
            parent = parent[k]
        op = draw(st.sampled_from(["value", "value", "value", "delete", "extra"]))
        if op == "value":
            parent[path[-1]] = draw(hostile)
        elif op == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.sampled_from(["speeed", "res", "extra", "<<", "phase"]))] = \
                draw(hostile)
        else:
            parent.append(draw(hostile))
    return doc


def dump(doc: object) -> str:
    try:
        return yaml.safe_dump(doc, allow_unicode=True, sort_keys=False)
    except yaml.YAMLError:
        return json.dumps(doc, default=str)


@st.composite
def corrupted(draw: st.DrawFn, data: bytes) -> bytes:
    """Truncated, flipped, inserted or deleted bytes of a valid file."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["truncate", "flip", "insert", "delete"]))
        i = draw(st.integers(0, max(0, len(out) - 1)))
        if op == "truncate":
            del out[i:]
        elif op == "flip" and out:
            out[i] = draw(st.integers(0, 255))
        elif op == "insert":
            out[i:i] = draw(st.sampled_from([b"\xff\xfe", b"\x00", "\u00b2".encode(),
                                             b"[" * 200, b"&a *a", b"9" * 400, b"\n- ",
                                             b": :", b"#", b"-1 "]))
        elif out:
            del out[i : i + draw(st.integers(1, 16))]
    return bytes(out)


def fresh(name: str) -> Path:
    d = Path(tempfile.mkdtemp(dir=WORK, prefix=name + "-"))
    for f in ("room.pgm", "room.png", "room.map", "room.scen"):
        (d / f).write_bytes((BASE["dir"] / f).read_bytes())
    return d


# ---- 1. mutations ---------------------------------------------------------------------------

SIMULATE = ("simulate", "--horizon", "4000")


@FUZZ
@given(mutated(scenario_doc()))
def test_mutated_scenario(doc: dict[str, Any]) -> None:
    count("scenario, keys and values")
    path = fresh("sc") / "s.yaml"
    path.write_text(dump(doc), encoding="utf-8")
    settled(run(*SIMULATE, path), (0, 1, 2))


@FUZZ
@given(corrupted(dump(scenario_doc()).encode()))
def test_corrupted_scenario_bytes(data: bytes) -> None:
    count("scenario, bytes")
    path = fresh("sb") / "s.yaml"
    path.write_bytes(data)
    settled(run(*SIMULATE, path), (0, 1, 2))


@FUZZ
@given(st.sampled_from(["yaml", "png_yaml"]).flatmap(
    lambda k: st.tuples(st.just(k), mutated(map_yaml("room.pgm" if k == "yaml" else "room.png")))))
def test_mutated_map_yaml(case: tuple[str, dict[str, Any]]) -> None:
    count("map YAML, keys and values")
    d = fresh("my")
    (d / "m.yaml").write_text(dump(case[1]), encoding="utf-8")
    settled(run("map", d / "m.yaml", "--json"), (0, 2))


IMAGES: dict[str, tuple[str, Callable[[Path], bytes]]] = {
    "pgm": ("room.pgm", lambda d: (d / "room.pgm").read_bytes()),
    "png": ("room.png", lambda d: (d / "room.png").read_bytes()),
    "p2": ("room.pgm", lambda d: ("P2\n# plain\n8 6\n255\n" + " ".join(
        "0" if ch == "@" else "254" for row in ROOM for ch in row) + "\n").encode()),
}


@FUZZ
@given(st.sampled_from(sorted(IMAGES)).flatmap(
    lambda k: st.tuples(st.just(k), corrupted(IMAGES[k][1](BASE["dir"])))))
def test_corrupted_map_images(case: tuple[str, bytes]) -> None:
    count("map image, bytes (PGM P5/P2, PNG)")
    kind, data = case
    d = fresh("im")
    name = IMAGES[kind][0]
    (d / name).write_bytes(data)
    (d / "m.yaml").write_text(yaml.safe_dump(map_yaml(name)))
    r = run("map", d / "m.yaml", "--json")
    settled(r, (0, 2))
    if r.code == 0:  # whatever decoded is a consistent map
        out = json.loads(r.stdout)
        assert out["free"] + out["occupied"] + out["unknown"] == out["width"] * out["height"]


@FUZZ
@given(st.sampled_from(["map", "scen"]).flatmap(
    lambda k: st.tuples(st.just(k), corrupted(BASE[k].read_bytes()))))
def test_corrupted_movingai(case: tuple[str, bytes]) -> None:
    count("MovingAI .map / .scen, bytes")
    kind, data = case
    d = fresh("ma")
    (d / f"room.{kind}").write_bytes(data)
    if kind == "map":
        settled(run("map", d / "room.map", "--resolution", "0.255", "--json"), (0, 2))
    else:
        doc = scenario_doc()
        doc["map"] = {"file": str(d / "room.map"), "resolution": 0.255}
        doc["robots"] = {"from_scen": str(d / "room.scen"), "count": 2}
        (d / "s.yaml").write_text(dump(doc))
        settled(run(*SIMULATE, d / "s.yaml"), (0, 1, 2))


def base_trace() -> tuple[Path, dict[str, Any]]:
    d = WORK / "trace"
    d.mkdir(exist_ok=True)
    doc = scenario_doc()
    doc["laser"]["phase"] = "any"
    doc["laser"]["phase_step"] = 35
    doc["timing"]["jitter"] = 10
    scen = d / "s.yaml"
    scen.write_text(dump(doc))
    r = run("simulate", scen, "--seed", "3", "--trace", d / "t.json")
    assert r.code in (0, 1), r.stderr
    return scen, json.loads((d / "t.json").read_text())


TRACE_SCENARIO, TRACE = base_trace()


@FUZZ
@given(st.one_of(mutated(TRACE).map(lambda t: json.dumps(t).encode()),
                 corrupted(json.dumps(TRACE).encode())))
def test_mutated_trace(data: bytes) -> None:
    count("trace, keys, values and bytes")
    path = fresh("tr") / "t.json"
    path.write_bytes(data)
    settled(run("simulate", TRACE_SCENARIO, "--replay", path), (0, 1, 2))


def test_base_trace_replays() -> None:
    """The mutations start from a trace that replays exactly (else they test nothing)."""
    path = fresh("tr") / "t.json"
    path.write_text(json.dumps(TRACE))
    assert run("simulate", TRACE_SCENARIO, "--replay", path).code == 0
    assert TRACE["choices"]  # it has choices to mutate


# ---- 2. engines against each other ---------------------------------------------------------

FREE_CELLS = [(c, len(ROOM) - 1 - r) for r, row in enumerate(ROOM) for c, ch in enumerate(row)
              if ch == "."]


@st.composite
def small_scenario(draw: st.DrawFn) -> dict[str, Any]:
    """Two robots in the 8x6 room, with fixed phases (deterministic) or a few choices."""
    doc = scenario_doc()
    cells = draw(st.lists(st.sampled_from(FREE_CELLS), min_size=4, max_size=4, unique=True))
    doc["robots"] = [
        {"id": rid, "start": {"cell": list(cells[2 * k])},
         "goal": {"cell": list(cells[2 * k + 1])},
         "speed": draw(st.sampled_from([0.3, 0.5, 0.8, 1.2]))}
        for k, rid in enumerate(("a", "b"))
    ]
    doc["defaults"]["stop_zone"] = draw(st.sampled_from([0.0, 0.1, 0.3]))
    doc["defaults"]["collision_margin"] = draw(st.sampled_from([0.0, 0.05]))
    doc["defaults"]["scan_first"] = draw(st.booleans())
    doc["defaults"]["max_waiting_time"] = draw(st.sampled_from([300, 600]))
    doc["laser"]["phase"] = draw(st.integers(0, 139))
    doc["recovery"]["backoff_steps"] = draw(st.sampled_from([[1], [1, 2]]))
    doc["check"]["horizon"] = draw(st.sampled_from([3000, 6000]))
    return doc


def verdicts(r: Result) -> dict[str, str]:
    settled(r, (0, 1, 3))
    return {p: v["verdict"] for p, v in json.loads(r.stdout)["properties"].items()}


@settings(FUZZ, max_examples=max(15, EXAMPLES // 3))
@given(small_scenario())
def test_engines_agree(doc: dict[str, Any]) -> None:
    count("engines agree (interpreter / explicit / z3)")
    d = fresh("eng")
    path = d / "s.yaml"
    path.write_text(dump(doc))
    load = run("check", path)
    if load.code == 2:  # e.g. a goal the planner cannot reach: bad input, and said so
        settled(load, (2,))
        return
    props = doc["check"]["properties"]
    explicit = verdicts(run("bmc", path, "--engine", "explicit", "--json", "--out", d,
                            "--timeout", "60"))
    assert set(explicit.values()) <= {"holds", "violated"}, explicit
    sim = run("simulate", path, "--json", "--seed", "1", "--trace", d / "run.json")
    settled(sim, (0, 1))
    run_verdicts = {p: v["verdict"] for p, v in json.loads(sim.stdout)["properties"].items()}
    deterministic = not json.loads((d / "run.json").read_text())["choices"]
    for p in props:
        if run_verdicts[p] == "violated":
            assert explicit[p] == "violated", (p, run_verdicts, explicit)
        elif run_verdicts[p] == "holds" and deterministic:  # the only run: a proof
            assert explicit[p] == "holds", (p, run_verdicts, explicit)
    z3 = verdicts(run("bmc", path, "--engine", "z3", "--json", "--out", d, "--timeout", "8"))
    for p in props:
        if z3[p] != "unknown":
            assert z3[p] == explicit[p], (p, z3, explicit)
    TRIED["z3 decided"] = TRIED.get("z3 decided", 0) + any(v != "unknown" for v in z3.values())


@pytest.fixture(scope="module", autouse=True)
def report() -> Any:
    """Print the examples tried per target (pytest -s shows them; the report quotes them)."""
    yield
    print("\nfuzz examples tried:", json.dumps(TRIED, sort_keys=True))
    print("exit codes:", json.dumps(CODES, sort_keys=True))
    shutil.rmtree(WORK, ignore_errors=True)


def test_free_cells_match_the_room() -> None:
    """The room's free cells, counted from its picture, are what the map decoder reads."""
    r = run("map", BASE["yaml"], "--json")
    assert json.loads(r.stdout)["free"] == len(FREE_CELLS) == sum(
        row.count(".") for row in ROOM)
    assert not re.search(r"\s", "".join(ROOM))
    assert np.array(FREE_CELLS).min() >= 1
