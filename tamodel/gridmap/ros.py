"""ROS map_server maps: the YAML's fields, validated, and the pixels decoded as nav2 does.

Field names, defaults and rules follow nav2's map_io (DESIGN §3); the YAML is read by
the same limited loader as scenarios, and every number must be a finite YAML number
within MAX_COORD_M / the resolution bounds, so later arithmetic never overflows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from tamodel.errors import InputError
from tamodel.gridmap.grid import FREE, OCCUPIED, UNKNOWN, OccupancyMap, bottom_up
from tamodel.gridmap.images import FloatArray, read_image
from tamodel.gridmap.source import check_cells, finite, is_file, read_text
from tamodel.limits import MAX_COORD_M, MAX_RESOLUTION_M, MAX_TEXT_BYTES, MIN_RESOLUTION_M
from tamodel.safe_yaml import load_yaml_text

MODES = ("trinary", "scale", "raw")
"""The three nav2 map modes (`mode:` in a map YAML); trinary is the default."""

ROS_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class RosParams:
    """The validated fields of a ROS map_server YAML."""

    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


def load_ros(path: Path) -> OccupancyMap:
    params = ros_params(path)
    shade, alpha = read_image(params.image, path)
    grid = decode(shade, alpha, params)
    height, width = int(grid.shape[0]), int(grid.shape[1])
    check_cells(params.image, "size", width, height)
    extent = max(width, height) * params.resolution
    if extent + max(abs(params.origin[0]), abs(params.origin[1])) > MAX_COORD_M:
        raise InputError(path, "resolution", "the map reaches too far from the origin",
                         expected=f"origin + size x resolution within {MAX_COORD_M:g} m",
                         found=params.resolution)
    return OccupancyMap(
        path=path,
        width=width,
        height=height,
        resolution=params.resolution,
        origin=params.origin,
        data=bottom_up(grid),
    )


def ros_params(path: Path) -> RosParams:
    """Parse and validate a map YAML with nav2's field names, defaults and rules."""
    doc = load_yaml_text(read_text(path, "map YAML", MAX_TEXT_BYTES), path)
    if not isinstance(doc, dict):
        raise InputError(
            path,
            None,
            "a map YAML must be a mapping",
            expected="image, resolution, origin, ...",
            found=type(doc).__name__,
        )
    image_name = doc.get("image")
    if not isinstance(image_name, str) or not image_name.strip() or "\0" in image_name:
        raise InputError(
            path,
            "image",
            "missing or empty image",
            expected="an image file name",
            found=image_name,
        )
    image = Path(image_name)
    if not image.is_absolute():
        image = path.parent / image
    if not is_file(image):
        raise InputError(path, "image", "image file not found", found=str(image))
    resolution = _number(doc, "resolution", path)
    if not MIN_RESOLUTION_M <= resolution <= MAX_RESOLUTION_M:
        raise InputError(
            path,
            "resolution",
            "bad map resolution",
            expected=f"a number in {MIN_RESOLUTION_M:g} .. {MAX_RESOLUTION_M:g} (m/cell)",
            found=doc["resolution"],
        )
    free = _threshold(doc, "free_thresh", path)
    occupied = _threshold(doc, "occupied_thresh", path)
    if not free < occupied:
        raise InputError(
            path,
            "free_thresh",
            "free_thresh must be below occupied_thresh",
            expected=f"< {occupied}",
            found=free,
        )
    return RosParams(
        image=image,
        resolution=resolution,
        origin=_origin(doc, path),
        negate=_negate(doc, path),
        occupied_thresh=occupied,
        free_thresh=free,
        mode=_mode(doc, path),
    )


def _number(doc: dict[Any, Any], key: str, path: Path) -> float:
    if key not in doc:
        raise InputError(path, key, "missing key", expected="a number")
    value = finite(doc[key])
    if value is None:
        raise InputError(path, key, "not a number", expected="a finite number",
                         found=doc[key])
    return value


def _threshold(doc: dict[Any, Any], key: str, path: Path) -> float:
    value = _number(doc, key, path)
    if not 0.0 <= value <= 1.0:
        raise InputError(path, key, "threshold out of range", expected="0 .. 1", found=value)
    return value


def _origin(doc: dict[Any, Any], path: Path) -> tuple[float, float, float]:
    value = doc.get("origin")
    if isinstance(value, list) and len(value) == 3:
        numbers = [finite(v) for v in value]
        if all(v is not None and abs(v) <= MAX_COORD_M for v in numbers):
            x, y, yaw = (float(v) for v in numbers)  # type: ignore[arg-type]
            return (x, y, yaw)
    raise InputError(path, "origin", "bad origin",
                     expected=f"[x, y, yaw] numbers within {MAX_COORD_M:g}", found=value)


def _negate(doc: dict[Any, Any], path: Path) -> bool:
    if "negate" not in doc:
        raise InputError(path, "negate", "missing key", expected="0 or 1")
    value = doc["negate"]
    if isinstance(value, bool) or value in (0, 1) and isinstance(value, int):
        return bool(value)
    raise InputError(path, "negate", "bad negate flag", expected="0 or 1", found=value)


def _mode(doc: dict[Any, Any], path: Path) -> str:
    value = doc.get("mode", "trinary")
    if not isinstance(value, str) or value not in MODES:
        raise InputError(path, "mode", "unknown map mode", expected=" | ".join(MODES), found=value)
    return value


def decode(shade: FloatArray, alpha: FloatArray | None, p: RosParams) -> npt.NDArray[np.int8]:
    """Pixel brightness (0..1) to occupancy values, as nav2 map_io's loadMapFromFile does.

    nav2 compares strictly (occ > occupied_thresh, occ < free_thresh); in trinary mode
    it averages alpha in as a fourth channel, in scale mode any transparency means
    unknown, and raw mode passes round(255 * shade) through when it is 0..100.
    """
    if p.mode == "raw":
        value = np.floor(shade * 255.0 + 0.5)
        out = np.where((value >= 0) & (value <= 100), value, UNKNOWN)
        return out.astype(np.int8)
    if p.mode == "trinary" and alpha is not None:
        shade = (3.0 * shade + alpha) / 4.0
    occ = shade if p.negate else 1.0 - shade
    occupied = occ > p.occupied_thresh
    free = occ < p.free_thresh
    if p.mode == "trinary":
        out = np.where(occupied, OCCUPIED, np.where(free, FREE, UNKNOWN))
        return out.astype(np.int8)
    ramp = np.rint((occ - p.free_thresh) / (p.occupied_thresh - p.free_thresh) * 100.0)
    out = np.where(occupied, OCCUPIED, np.where(free, FREE, ramp))
    if alpha is not None:
        out = np.where(alpha < 1.0, UNKNOWN, out)
    return out.astype(np.int8)
