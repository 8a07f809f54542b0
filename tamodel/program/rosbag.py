"""rosbag2 recordings of a run, for RViz2 and Foxglove, written with the `rosbags` library.

`rosbags` writes rosbag2 (sqlite3 storage, CDR messages of the ROS 2 Humble type
store) in pure Python: no ROS installation is needed to write or read the bag; the
topics and types are the ones RViz2 (`ros2 bag play`) and Foxglove display.

Topics (frames: `map`, and `<robot>/base_link` per robot)
- /map            nav_msgs/msg/OccupancyGrid, once at t = 0 (transient local, as
                  map_server latches it); data as the map decodes it (0, 100, -1)
- /<robot>/odom   nav_msgs/msg/Odometry, every `ODOM_PERIOD_MS` and at the run's end:
                  pose in `map`, twist in the robot's frame (backing up: negative x)
- /<robot>/plan   nav_msgs/msg/Path, the route at the start and after every replan
- /<robot>/scan   sensor_msgs/msg/LaserScan, one per scan, in the robot's frame
- /tf             tf2_msgs/msg/TFMessage, map -> <robot>/base_link of every robot at
                  every odometry instant
- /collisions     visualization_msgs/msg/MarkerArray at each collision: the contact
                  point and both footprints, red
Bag time is model/program time: t ms after `EPOCH_NS` (2026-01-01T00:00:00Z), so a
bag of the same run is the same bag.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from tamodel.errors import InputError
from tamodel.gridmap import Cell, OccupancyMap
from tamodel.program.geometry import Motion, motion_at
from tamodel.program.laser import LaserCaster, Target
from tamodel.scenario import Scenario
from tamodel.trace import Trace
from tamodel.trace_view import Cross, Segment, TraceView, Turn

EPOCH_NS = 1_767_225_600 * 10**9  # 2026-01-01T00:00:00Z
ODOM_PERIOD_MS = 50.0
BAG_VERSION: Literal[8, 9] = 8
MARKER_CUBE, MARKER_SPHERE, MARKER_ADD = 1, 2, 0  # visualization_msgs/Marker constants


@dataclass(frozen=True)
class BagScan:
    time: float  # ms
    angle_min: float  # rad
    angle_increment: float
    ranges: Sequence[float]  # m, inf = no return


@dataclass(frozen=True)
class BagCollision:
    time: float
    robots: tuple[str, str]
    poses: tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass
class BagRobot:
    id: str
    length: float
    width: float
    motions: Sequence[Motion]
    plans: Sequence[tuple[float, Sequence[Cell]]]
    scans: Sequence[BagScan] = field(default_factory=list)


@dataclass
class Recording:
    """What a bag shows: the map, every robot's motion, plans and scans, the collisions."""

    map: OccupancyMap
    robots: Sequence[BagRobot]
    collisions: Sequence[BagCollision]
    end_ms: float
    range_max: float


def _stamp(ms: float) -> int:
    return EPOCH_NS + int(round(ms * 1e6))


def _pose_at(motions: Sequence[Motion], t: float) -> tuple[float, float, float, Motion]:
    """Pose (m, m, rad) at t and the motion holding then (the later one at a boundary)."""
    cur = motion_at(motions, t)
    x, y, yaw = cur.pose(t)
    return x, y, yaw, cur


class _Msgs:
    """Message constructors over the rosbags Humble type store."""

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_HUMBLE)
        self.t = self.store.types

    def time(self, ms: float) -> Any:
        ns = _stamp(ms)
        return self.t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def header(self, ms: float, frame: str) -> Any:
        return self.t["std_msgs/msg/Header"](stamp=self.time(ms), frame_id=frame)

    def quat(self, yaw: float) -> Any:
        return self.t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                                       w=math.cos(yaw / 2))

    def point(self, x: float, y: float, z: float = 0.0) -> Any:
        return self.t["geometry_msgs/msg/Point"](x=x, y=y, z=z)

    def pose(self, x: float, y: float, yaw: float) -> Any:
        return self.t["geometry_msgs/msg/Pose"](position=self.point(x, y),
                                                orientation=self.quat(yaw))

    def vec(self, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
        return self.t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def serialize(self, msg: Any) -> bytes:
        return bytes(self.store.serialize_cdr(msg, msg.__msgtype__))


def write_bag(rec: Recording, path: Path) -> dict[str, int]:
    """Write the recording as a rosbag2 directory at `path` (which must not exist yet);
    returns the message count per topic."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
    from rosbags.interfaces import QosTime as QT
    from rosbags.rosbag2 import Writer, WriterError

    if path.exists():
        raise InputError(path, "--rosbag", "the bag directory exists already",
                         hint="give a new directory: a rosbag2 is never overwritten")
    m = _Msgs()
    T = m.t
    latched = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                  QosDurability.TRANSIENT_LOCAL, QT(0, 0), QT(0, 0), QosLiveliness.AUTOMATIC,
                  QT(0, 0), False)
    counts: dict[str, int] = {}
    messages: list[tuple[int, str, Any]] = []

    def put(ms: float, topic: str, msg: Any) -> None:
        messages.append((_stamp(ms), topic, msg))
        counts[topic] = counts.get(topic, 0) + 1

    grid = rec.map
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=m.time(0), resolution=float(grid.resolution), width=grid.width,
        height=grid.height, origin=m.pose(grid.origin[0], grid.origin[1], 0.0))
    put(0, "/map", T["nav_msgs/msg/OccupancyGrid"](
        header=m.header(0, "map"), info=info,
        data=np.ascontiguousarray(grid.data, dtype=np.int8).ravel()))

    times = list(np.arange(0.0, rec.end_ms, ODOM_PERIOD_MS)) + [rec.end_ms]
    for t in times:
        transforms = []
        for r in rec.robots:
            x, y, yaw, cur = _pose_at(r.motions, t)
            vx, vy = cur.velocity() if cur.t0 <= t < cur.t1 else (0.0, 0.0)
            forward = 1000.0 * (vx * math.cos(yaw) + vy * math.sin(yaw))
            spin = 0.0
            if cur.turning and cur.t0 <= t < cur.t1 and math.isfinite(cur.t1):
                spin = 1000.0 * (cur.yaw1 - cur.yaw0) / (cur.t1 - cur.t0)
            frame = f"{r.id}/base_link"
            cov = np.zeros(36, dtype=np.float64)
            put(t, f"/{r.id}/odom", T["nav_msgs/msg/Odometry"](
                header=m.header(t, "map"), child_frame_id=frame,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=m.pose(x, y, yaw),
                                                               covariance=cov),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=m.vec(forward),
                                                       angular=m.vec(z=spin)),
                    covariance=cov.copy())))
            transforms.append(T["geometry_msgs/msg/TransformStamped"](
                header=m.header(t, "map"), child_frame_id=frame,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=m.vec(x, y), rotation=m.quat(yaw))))
        put(t, "/tf", T["tf2_msgs/msg/TFMessage"](transforms=transforms))

    for r in rec.robots:
        for t, cells in r.plans:
            poses = []
            for c in cells:
                x, y = grid.cell_to_world(c)
                poses.append(T["geometry_msgs/msg/PoseStamped"](header=m.header(t, "map"),
                                                                 pose=m.pose(x, y, 0.0)))
            put(t, f"/{r.id}/plan", T["nav_msgs/msg/Path"](header=m.header(t, "map"),
                                                          poses=poses))
        for s in r.scans:
            ranges = np.asarray(s.ranges, dtype=np.float32)
            put(s.time, f"/{r.id}/scan", T["sensor_msgs/msg/LaserScan"](
                header=m.header(s.time, f"{r.id}/base_link"), angle_min=float(s.angle_min),
                angle_max=float(s.angle_min + s.angle_increment * (len(ranges) - 1)),
                angle_increment=float(s.angle_increment), time_increment=0.0, scan_time=0.0,
                range_min=0.0, range_max=float(rec.range_max), ranges=ranges,
                intensities=np.zeros(0, dtype=np.float32)))

    by_id = {r.id: r for r in rec.robots}
    for n, hit in enumerate(rec.collisions):
        markers = []
        (xa, ya, _), (xb, yb, _) = hit.poses
        markers.append(_marker(m, hit.time, n * 10, MARKER_SPHERE,
                               ((xa + xb) / 2, (ya + yb) / 2, 0.0), (0.12, 0.12, 0.12), f"{n}"))
        for j, (rid, pose) in enumerate(zip(hit.robots, hit.poses, strict=True)):
            r = by_id[rid]
            markers.append(_marker(m, hit.time, n * 10 + 1 + j, MARKER_CUBE, pose,
                                   (r.length, r.width, 0.05), rid))
        put(hit.time, "/collisions", T["visualization_msgs/msg/MarkerArray"](markers=markers))

    messages.sort(key=lambda x: (x[0], x[1]))
    types = {"/map": "nav_msgs/msg/OccupancyGrid", "/tf": "tf2_msgs/msg/TFMessage",
             "/collisions": "visualization_msgs/msg/MarkerArray"}
    for r in rec.robots:
        types[f"/{r.id}/odom"] = "nav_msgs/msg/Odometry"
        types[f"/{r.id}/plan"] = "nav_msgs/msg/Path"
        types[f"/{r.id}/scan"] = "sensor_msgs/msg/LaserScan"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with Writer(path, version=BAG_VERSION) as writer:
            conns = {topic: writer.add_connection(
                topic, msgtype, typestore=m.store,
                offered_qos_profiles=[latched] if topic == "/map" else [])
                for topic, msgtype in types.items()}
            for stamp, topic, msg in messages:
                writer.write(conns[topic], stamp, m.serialize(msg))
    except (WriterError, OSError) as e:
        raise InputError(path, "--rosbag", "cannot write the bag", found=str(e)) from None
    return {topic: counts.get(topic, 0) for topic in types}


def _marker(m: _Msgs, t: float, ident: int, kind: int, pose: tuple[float, float, float],
            scale: tuple[float, float, float], text: str) -> Any:
    T = m.t
    return T["visualization_msgs/msg/Marker"](
        header=m.header(t, "map"), ns="collisions", id=ident, type=kind,
        action=MARKER_ADD, pose=m.pose(*pose),
        scale=m.vec(*scale), color=T["std_msgs/msg/ColorRGBA"](r=1.0, g=0.1, b=0.1, a=0.8),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
        points=[], colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](
            header=m.header(t, "map"), format="", data=np.zeros(0, dtype=np.uint8)),
        uv_coordinates=[], text=text, mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="",
                                                       data=np.zeros(0, dtype=np.uint8)),
        mesh_use_embedded_materials=False)


# -- what goes into a bag: a program run, or a model trace ------------------------------
def program_recording(sc: Scenario, run: Any) -> Recording:
    """A program run (tamodel.program.sim.ProgramRun, run with keep_scans) as a recording."""
    robots = []
    for spec, r in zip(sc.robots, run.robots, strict=True):
        scans = [BagScan(s.time, float(s.angles[0]), float(s.angles[1] - s.angles[0])
                         if len(s.angles) > 1 else 0.0, s.ranges.tolist()) for s in r.scans]
        robots.append(BagRobot(spec.id, spec.length, spec.width, r.motions, r.routes, scans))
    collisions = []
    if run.collision is not None:
        c = run.collision
        collisions.append(BagCollision(c.time, c.robots, c.poses))
    return Recording(sc.map, robots, collisions, run.end_ms, sc.laser.max_range)


def _segment_motion(grid: OccupancyMap, s: Segment) -> Motion:
    res = grid.resolution
    ox, oy = grid.origin[0], grid.origin[1]

    def world(c: Cell) -> tuple[float, float]:
        return ox + (c[0] + 0.5) * res, oy + (c[1] + 0.5) * res

    if isinstance(s, Cross):
        (x0, y0), (x1, y1) = world(s.start), world(s.end)
        yaw = math.radians(45.0 * s.heading)
        return Motion(s.t0, s.t1, x0, y0, yaw, x1, y1, yaw, "back" if s.backing else "cross")
    x, y = world(s.cell)
    if isinstance(s, Turn):
        yaw0 = math.radians(45.0 * s.heading_from)
        return Motion(s.t0, s.t1, x, y, yaw0, x, y, yaw0 + math.radians(45.0 * s.steps), "turn")
    yaw = math.radians(45.0 * s.heading)
    return Motion(s.t0, s.t1, x, y, yaw, x, y, yaw, "stand")


def trace_recording(sc: Scenario, trace: Trace,
                    routes: dict[str, Sequence[Sequence[Cell]]]) -> Recording:
    """A model trace as a recording. `routes[robot][id]` are the cells of each route id the
    trace's robot records name (the model's route tree). Scans are synthesised from the
    record: at each scan the laser is cast against the map and a footprint in every cell
    the record holds, so the bag shows what the model robot believed it saw."""
    view = TraceView.of(trace, sc.robots)
    caster = LaserCaster(sc.map, sc.laser)
    ids = [r.id for r in sc.robots]
    motions = [[_segment_motion(sc.map, s) for s in track.segments] for track in view.tracks]
    plans: dict[str, list[tuple[float, Sequence[Cell]]]] = {
        rid: [(0.0, routes[rid][0])] for rid in ids}
    scans: dict[str, list[BagScan]] = {rid: [] for rid in ids}
    last_route = {rid: 0 for rid in ids}
    for step in trace.steps:
        scanned = {e.robot for e in step.events if e.label == "scan"}
        for k, r in enumerate(step.robots):
            rid = str(r["id"])
            route = int(r["route"])
            if route != last_route[rid] and 0 <= route < len(routes[rid]):
                last_route[rid] = route
                plans[rid].append((float(step.time), routes[rid][route]))
            if rid not in scanned:
                continue
            x, y, yaw, _ = _pose_at(motions[k], float(step.time))
            head = math.radians(45.0 * int(r["heading"]))
            targets = []
            for j, c in enumerate(r["record"]):
                if j == k or c[0] < 0 or c[1] < 0:
                    continue
                cx, cy = sc.map.cell_to_world((int(c[0]), int(c[1])))
                spec = sc.robots[j]
                targets.append(Target(j, cx, cy, 0.0, spec.length / 2, spec.width / 2))
            s = caster.cast(float(step.time), x, y, head, targets)
            scans[rid].append(BagScan(s.time, float(s.angles[0]), caster.angle_increment,
                                      s.ranges.tolist()))
            del yaw
    robots = [BagRobot(spec.id, spec.length, spec.width, motions[k], plans[spec.id],
                       scans[spec.id]) for k, spec in enumerate(sc.robots)]
    collisions = []
    contact = view.collision
    pair = view.collision_pair
    if contact is not None and pair is not None and contact.time_ms is not None:
        t = contact.time_ms
        pa = _pose_at(motions[pair[0]], t)[:3]
        pb = _pose_at(motions[pair[1]], t)[:3]
        collisions.append(BagCollision(t, (ids[pair[0]], ids[pair[1]]), (pa, pb)))
    return Recording(sc.map, robots, collisions, view.end_ms, sc.laser.max_range)
