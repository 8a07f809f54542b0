"""Static checks of a scenario before any model is built (`tamodel check`).

Errors stop everything (a robot starting or ending in an obstacle, a goal the
planner cannot reach); warnings are advice from the study (the scan-rate rule).
The numbers printed here are the discretization every engine uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tamodel import discretization as disc
from tamodel.errors import InputError
from tamodel.gridmap import Cell
from tamodel.planning import goal_in_obstacle_zone, initial_route
from tamodel.scenario import Scenario
from tamodel.scenario_loader import occupied_endpoints


@dataclass
class CheckReport:
    robots: list[dict[str, Any]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    errors: list[InputError] = field(default_factory=list)
    horizon: int | None = None
    route_trees: dict[str, dict[str, int]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "robots": self.robots,
            "warnings": self.warnings,
            "errors": [e.message() for e in self.errors],
            "horizon": self.horizon,
            "route_trees": self.route_trees,
        }


def nyquist_warnings(sc: Scenario) -> list[str]:
    res, period = sc.map.resolution, sc.laser.rate
    limit = disc.nyquist_max_speed(res, period)
    out = []
    for r in sc.robots:
        if disc.violates_nyquist(res, r.speed, period):
            edge = disc.edge_ms(res, r.speed)
            out.append(
                f"{r.id}: speed {r.speed:g} m/s breaks the scan-rate rule: the scan period "
                f"{period} ms must be below half the cell crossing time ({edge} ms / 2); "
                f"largest safe speed {limit:.2f} m/s"
            )
    return out


def check_endpoints(
    sc: Scenario, algorithm: str | None = None
) -> tuple[list[InputError], dict[str, list[Cell]]]:
    """Errors for blocked starts/goals and unreachable goals; the initial routes otherwise.

    `algorithm` plans with another planner than the scenario's (`plan --compare`).
    """
    errors = occupied_endpoints(sc)
    bad = {e.key.split(".")[0] for e in errors if e.key}
    routes: dict[str, list[Cell]] = {}
    for k, r in enumerate(sc.robots):
        if f"robots[{k}]" in bad:
            continue
        path = initial_route(sc, r, algorithm)
        if path is None:
            gx, gy = r.goal
            why = ("the goal lies in the inflated zone around obstacles"
                   if goal_in_obstacle_zone(sc, r, algorithm) else "no path on the planning grid")
            errors.append(InputError(sc.path, f"robots[{k}].goal",
                                     f"robot {r.id}: goal ({gx},{gy}) is unreachable from "
                                     f"({r.start[0]},{r.start[1]}): {why}"))
        else:
            routes[r.id] = path
    return errors, routes


def check_scenario(sc: Scenario) -> CheckReport:
    """Validate endpoints and reachability, and describe the discretization."""
    report = CheckReport()
    report.warnings = nyquist_warnings(sc)
    report.errors, routes = check_endpoints(sc)
    res = sc.map.resolution
    for r in sc.robots:
        path = routes.get(r.id)
        moves = len(path) - 1 if path else None
        diagonals = sum(
            1 for a, b in zip(path, path[1:], strict=False) if a[0] != b[0] and a[1] != b[1]
        ) if path else 0
        report.robots.append({
            "id": r.id,
            "start": list(r.start),
            "goal": list(r.goal),
            "speed": r.speed,
            "route_length": moves,
            "route_m": round(((moves or 0) - diagonals + diagonals * 2**0.5) * res, 3)
            if path else None,
            "route": [list(c) for c in path] if path else None,
            "edge_ms": disc.edge_ms(res, r.speed),
            "diagonal_ms": disc.diagonal_ms(res, r.speed),
            "nyquist_ok": not disc.violates_nyquist(res, r.speed, sc.laser.rate),
        })
    return report
