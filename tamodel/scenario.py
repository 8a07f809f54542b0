"""The scenario: a validated, fully resolved description of one robot fleet on one map.

Loading (YAML, validation, defaults, the three coordinate forms) lives in
`tamodel.scenario_loader`; this module only holds the resolved values every later
stage reads. All lengths are metres, all times integer milliseconds, all cells
(x, y) in the costmap frame of the map.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tamodel.gridmap import Cell, OccupancyMap

PROPERTIES = ("no_collision", "in_free_space", "no_stuck", "all_reach", "no_livelock")


@dataclass(frozen=True)
class RobotSpec:
    id: str
    start: Cell
    goal: Cell
    length: float = 0.2
    width: float = 0.2
    safe_margin: float = 0.02
    stop_zone: float = 0.4
    collision_margin: float = 0.0
    speed: float = 0.7  # m/s
    turn_rate: float = 360.0  # deg/s, 0 = turning takes no time
    max_waiting_time: int = 1500  # ms
    scan_first: bool = False
    tolerance: float = 2.0  # cells
    start_heading: int | None = None  # 0..7; None = heading of the first route move


@dataclass(frozen=True)
class Laser:
    rate: int = 140  # scan period in ms (the study's name for it)
    fov: float = 180.0  # degrees
    angle_increment: float = 2.0  # degrees
    max_range: float = 10.0  # m
    phase: int | None = 0  # ms offset of the first scan; None means "any"
    phase_step: int = 1  # ms, granularity of "any"


@dataclass(frozen=True)
class Timing:
    jitter: int = 0  # ms, a crossing takes nominal +- jitter


@dataclass(frozen=True)
class Planner:
    inflation: float | None = None  # metres; None = auto (width/2 + safe_margin)
    combine_zigzag: bool = True
    algorithm: str = "astar"  # "astar" (optimal 8-connected) or "study" (DESIGN §5)


@dataclass(frozen=True)
class Recovery:
    backoff_steps: tuple[int, ...] = (1, 2, 3)
    max_replans: int = 2
    route_tree_limit: int = 20000  # routes in all robots' route trees


@dataclass(frozen=True)
class Check:
    properties: tuple[str, ...] = ("no_collision", "all_reach", "no_stuck")
    horizon: int | None = None  # ms; None = 3 x slowest undisturbed route time


@dataclass(frozen=True, eq=False)
class Scenario:
    name: str
    path: Path
    map: OccupancyMap
    robots: tuple[RobotSpec, ...]
    laser: Laser = field(default_factory=Laser)
    timing: Timing = field(default_factory=Timing)
    planner: Planner = field(default_factory=Planner)
    recovery: Recovery = field(default_factory=Recovery)
    check: Check = field(default_factory=Check)
    digest: str = ""  # sha256 of the resolved scenario and the map data

    def robot(self, robot_id: str) -> RobotSpec:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise KeyError(robot_id)

    def inflation_m(self, robot: RobotSpec) -> float:
        """Inflation radius in metres for one robot's planning grid (auto: half width + margin)."""
        if self.planner.inflation is not None:
            return self.planner.inflation
        return robot.width / 2 + robot.safe_margin
