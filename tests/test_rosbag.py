"""rosbag2 recordings (--rosbag on run and simulate), read back with the `rosbags` library.

The counts are worked out independently of the writer: odometry every 50 ms over the
run plus its end, one scan per laser scan the run made (the program's records, the
model trace's scan events), a plan per route; the content checked is the map (its
decoded cells), the first odometry pose (the start cell's centre) and a scan (the
program's own ray cast).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import inprocess
import numpy as np
import pytest
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tamodel.program.choices import RandomChoices
from tamodel.program.rosbag import EPOCH_NS, ODOM_PERIOD_MS
from tamodel.program.sim import Program
from tamodel.scenario_loader import load_scenario
from tamodel.trace import load_trace

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"
STORE = get_typestore(Stores.ROS2_HUMBLE)


def _topics(ids: list[str]) -> dict[str, str]:
    out = {"/map": "nav_msgs/msg/OccupancyGrid", "/tf": "tf2_msgs/msg/TFMessage",
           "/collisions": "visualization_msgs/msg/MarkerArray"}
    for r in ids:
        out[f"/{r}/odom"] = "nav_msgs/msg/Odometry"
        out[f"/{r}/plan"] = "nav_msgs/msg/Path"
        out[f"/{r}/scan"] = "sensor_msgs/msg/LaserScan"
    return out


def _read(bag: Path) -> tuple[dict[str, tuple[str, int]], list[tuple[str, int, object]]]:
    with Reader(bag) as reader:
        conns = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        msgs = [(c.topic, t, STORE.deserialize_cdr(raw, c.msgtype))
                for c, t, raw in reader.messages()]
    return conns, msgs


@pytest.mark.xdist_group("thesis-working")  # the worker that builds it
def test_program_bag_of_thesis_working(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    res = inprocess.run("run", SCENARIOS / "thesis-working.yaml", "--rosbag", bag, "--json")
    assert res.code == 0, res.stderr
    data = json.loads(res.stdout)
    sc = load_scenario(SCENARIOS / "thesis-working.yaml")
    ids = [r.id for r in sc.robots]
    run = Program(sc).run(RandomChoices(sc, 0), keep_scans=True)  # the same run, again
    conns, msgs = _read(bag)
    assert {t: ty for t, (ty, _) in conns.items()} == _topics(ids)
    odoms = len(np.arange(0.0, run.end_ms, ODOM_PERIOD_MS)) + 1
    want = {"/map": 1, "/tf": odoms, "/collisions": 0}
    for r in run.robots:
        want[f"/{r.id}/odom"] = odoms
        want[f"/{r.id}/plan"] = 1 + r.replans
        want[f"/{r.id}/scan"] = len(r.records)
    assert {t: n for t, (_, n) in conns.items()} == want
    assert data["rosbag"]["topics"] == want
    stamps = [t for _, t, _ in msgs]
    assert stamps == sorted(stamps)
    assert stamps[0] == EPOCH_NS
    assert stamps[-1] == EPOCH_NS + round(run.end_ms * 1e6)
    # the map: decoded cells, row-major from the bottom row, as map_server publishes
    (grid,) = [m for t, _, m in msgs if t == "/map"]
    assert (grid.info.width, grid.info.height) == (50, 50)
    assert grid.info.resolution == pytest.approx(0.255)
    assert np.array_equal(np.asarray(grid.data), sc.map.data.ravel())
    # the first odometry of r3: at its start cell's centre, heading its first move (south)
    first = next(m for t, _, m in msgs if t == "/r3/odom")
    x, y = sc.map.cell_to_world(sc.robots[2].start)
    assert (first.pose.pose.position.x, first.pose.pose.position.y) == (pytest.approx(x),
                                                                        pytest.approx(y))
    q = first.pose.pose.orientation
    yaw = 2 * math.atan2(q.z, q.w)
    assert (math.cos(yaw), math.sin(yaw)) == (pytest.approx(0.0, abs=1e-9), pytest.approx(-1.0))
    # a scan is the program's ray cast: 91 rays over 180 degrees, ranges as cast
    scans = [(t, m) for top, t, m in msgs if top == "/r4/scan"]
    t, scan = scans[10]
    cast = run.robots[3].scans[10]
    assert t == EPOCH_NS + round(cast.time * 1e6)
    assert len(scan.ranges) == 91 and scan.angle_min == pytest.approx(-math.pi / 2)
    assert scan.header.frame_id == "r4/base_link"
    assert np.allclose(scan.ranges, cast.ranges.astype(np.float32), equal_nan=False)
    assert np.isfinite(scan.ranges).any()


def test_simulate_bag_of_a_collision(tmp_path: Path) -> None:
    bag, trace = tmp_path / "bag", tmp_path / "t.json"
    res = inprocess.run("simulate", SCENARIOS / "small-merge.yaml", "--rosbag", bag,
                        "--trace", trace, "--json")
    assert res.code == 1, res.stderr
    tr = load_trace(trace)
    conns, msgs = _read(bag)
    assert {t: ty for t, (ty, _) in conns.items()} == _topics(["east", "north"])
    for rid in ("east", "north"):  # one synthesised scan per scan event of the trace
        events = sum(1 for s in tr.steps for e in s.events if e.robot == rid and e.label == "scan")
        assert conns[f"/{rid}/scan"][1] == events > 0
    (markers,) = [m for t, _, m in msgs if t == "/collisions"]
    assert [mk.text for mk in markers.markers] == ["0", "east", "north"]
    contact = next(v for v in tr.violations if v["property"] == "no_collision")
    stamp = next(t for top, t, _ in msgs if top == "/collisions")
    assert stamp == EPOCH_NS + round(float(contact["exact_time_ms"]) * 1e6)


def test_bag_directory_must_be_new(tmp_path: Path) -> None:
    res = inprocess.run("run", SCENARIOS / "small-merge.yaml", "--rosbag", tmp_path)
    assert res.code == 2 and res.traceback is None
    assert res.stderr.count("\n") == 1 and "--rosbag" in res.stderr
