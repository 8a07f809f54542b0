"""Choosing a map decoder by the file's suffix (ROS YAML or MovingAI .map)."""

from __future__ import annotations

from pathlib import Path

from tamodel.errors import InputError
from tamodel.gridmap.grid import OccupancyMap
from tamodel.gridmap.movingai import MOVINGAI_SUFFIX, load_movingai
from tamodel.gridmap.ros import ROS_SUFFIXES, load_ros
from tamodel.gridmap.source import finite
from tamodel.limits import MAX_RESOLUTION_M, MIN_RESOLUTION_M


def load_map(path: Path, resolution: float | None = None) -> OccupancyMap:
    """Load a ROS map_server YAML (+ image) or a MovingAI `.map`, chosen by suffix.

    A MovingAI map has no scale of its own, so `resolution` (default 1.0 m) sets it
    and its origin is [0, 0, 0]; a ROS YAML states both itself, so giving a
    resolution for one is a mistake we report rather than silently ignore.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in ROS_SUFFIXES:
        if resolution is not None:
            raise InputError(
                path,
                "resolution",
                "a resolution can only be given for a MovingAI .map; a ROS map YAML sets its own",
                found=resolution,
            )
        return load_ros(path)
    if suffix == MOVINGAI_SUFFIX:
        res = finite(1.0 if resolution is None else resolution)
        if res is None or not MIN_RESOLUTION_M <= res <= MAX_RESOLUTION_M:
            raise InputError(
                path, "resolution", "bad map resolution",
                expected=f"a number in {MIN_RESOLUTION_M:g} .. {MAX_RESOLUTION_M:g} (m)",
                found=resolution,
            )
        return load_movingai(path, res)
    raise InputError(
        path,
        None,
        "unknown map format",
        expected="a ROS map YAML (.yaml, .yml) or a MovingAI .map",
        found=path.suffix or "(no suffix)",
    )
