"""Occupancy-grid maps: ROS map_server YAML + image, MovingAI .map/.scen, inflation.

Cells are addressed in the ROS costmap frame: x is the image column, y points up,
y = height - 1 - row. `data[y, x]` holds 0 (free), 100 (occupied) or -1 (unknown),
exactly what nav2's map server would publish in trinary mode (scale mode adds 1..99,
raw mode passes pixel values 0..100 through).

Every problem with a map file is an InputError naming the file and the key; the
planner reads `planning_blocked`, where unknown counts as occupied and everything
not free is inflated (Chebyshev) by the robot's inflation radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
from PIL import Image

from tamodel.errors import InputError

Cell = tuple[int, int]
"""(x, y) in the costmap frame."""

FREE = 0
OCCUPIED = 100
UNKNOWN = -1


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """A decoded occupancy grid (before inflation)."""

    path: Path
    width: int
    height: int
    resolution: float
    origin: tuple[float, float, float]
    data: npt.NDArray[np.int8]  # shape (height, width), indexed [y, x], y = 0 is the bottom row

    def in_bounds(self, cell: Cell) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def is_free(self, cell: Cell) -> bool:
        return self.in_bounds(cell) and int(self.data[cell[1], cell[0]]) == FREE

    def free_mask(self) -> npt.NDArray[np.bool_]:
        """True where a cell is free; unknown counts as not free (DESIGN §3)."""
        return np.asarray(self.data == FREE)

    def pixel_to_cell(self, row: int, col: int) -> Cell:
        return (col, self.height - 1 - row)

    def cell_to_pixel(self, cell: Cell) -> tuple[int, int]:
        return (self.height - 1 - cell[1], cell[0])

    def cell_to_world(self, cell: Cell) -> tuple[float, float]:
        """Centre of a cell in metres (origin yaw is reported, not applied)."""
        return (
            self.origin[0] + (cell[0] + 0.5) * self.resolution,
            self.origin[1] + (cell[1] + 0.5) * self.resolution,
        )

    def world_to_cell(self, x: float, y: float) -> Cell:
        return (
            int(np.floor((x - self.origin[0]) / self.resolution)),
            int(np.floor((y - self.origin[1]) / self.resolution)),
        )

    def counts(self) -> dict[str, int]:
        free = int(np.count_nonzero(self.data == FREE))
        occupied = int(np.count_nonzero(self.data == OCCUPIED))
        return {"free": free, "occupied": occupied, "unknown": self.data.size - free - occupied}


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------

MODES = ("trinary", "scale", "raw")
"""The three nav2 map modes (`mode:` in a map YAML); trinary is the default."""

MOVINGAI_FREE = frozenset(".G")
"""MovingAI terrain characters a robot may stand on; everything else is blocked."""

ROS_SUFFIXES = (".yaml", ".yml")
MOVINGAI_SUFFIX = ".map"

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class _RosParams:
    """The validated fields of a ROS map_server YAML."""

    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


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
        return _load_ros(path)
    if suffix == MOVINGAI_SUFFIX:
        res = 1.0 if resolution is None else resolution
        if isinstance(res, bool) or not isinstance(res, int | float) or not _positive(res):
            raise InputError(
                path, "resolution", "bad map resolution", expected="a number > 0 (m)", found=res
            )
        return _load_movingai(path, float(res))
    raise InputError(
        path,
        None,
        "unknown map format",
        expected="a ROS map YAML (.yaml, .yml) or a MovingAI .map",
        found=path.suffix or "(no suffix)",
    )


def _positive(value: float) -> bool:
    return math.isfinite(value) and value > 0


def _read_bytes(path: Path, what: str) -> bytes:
    """Read a whole file, turning every OS-level failure into an InputError."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, None, f"{what} not found") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read the {what}", found=exc.strerror) from None


# ---- ROS map_server YAML -------------------------------------------------------------


def _load_ros(path: Path) -> OccupancyMap:
    params = _ros_params(path)
    shade, alpha = _read_image(params.image, path)
    grid = _decode(shade, alpha, params)
    return OccupancyMap(
        path=path,
        width=int(grid.shape[1]),
        height=int(grid.shape[0]),
        resolution=params.resolution,
        origin=params.origin,
        data=_bottom_up(grid),
    )


def _bottom_up(rows_top_first: npt.NDArray[np.int8]) -> npt.NDArray[np.int8]:
    """Image rows (row 0 at the top) to data[y, x] with y = 0 the bottom row, read-only."""
    data = np.ascontiguousarray(rows_top_first[::-1], dtype=np.int8)
    data.flags.writeable = False
    return data


def _ros_params(path: Path) -> _RosParams:
    """Parse and validate a map YAML with nav2's field names, defaults and rules."""
    raw = _read_bytes(path, "map YAML")
    try:
        doc = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else None
        problem = getattr(exc, "problem", None) or "not valid YAML"
        raise InputError(path, where, f"malformed YAML: {problem}") from None
    if not isinstance(doc, dict):
        raise InputError(
            path,
            None,
            "a map YAML must be a mapping",
            expected="image, resolution, origin, ...",
            found=type(doc).__name__,
        )
    image_name = doc.get("image")
    if not isinstance(image_name, str) or not image_name.strip():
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
    if not image.is_file():
        raise InputError(path, "image", "image file not found", found=str(image))
    resolution = _number(doc, "resolution", path)
    if not _positive(resolution):
        raise InputError(
            path,
            "resolution",
            "bad map resolution",
            expected="a number > 0 (m/cell)",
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
    return _RosParams(
        image=image,
        resolution=resolution,
        origin=_origin(doc, path),
        negate=_negate(doc, path),
        occupied_thresh=occupied,
        free_thresh=free,
        mode=_mode(doc, path),
    )


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number(doc: dict[Any, Any], key: str, path: Path) -> float:
    if key not in doc:
        raise InputError(path, key, "missing key", expected="a number")
    value = doc[key]
    if not _is_number(value) or not math.isfinite(value):
        raise InputError(path, key, "not a number", expected="a number", found=value)
    return float(value)


def _threshold(doc: dict[Any, Any], key: str, path: Path) -> float:
    value = _number(doc, key, path)
    if not 0.0 <= value <= 1.0:
        raise InputError(path, key, "threshold out of range", expected="0 .. 1", found=value)
    return value


def _origin(doc: dict[Any, Any], path: Path) -> tuple[float, float, float]:
    value = doc.get("origin")
    if (
        isinstance(value, list)
        and len(value) == 3
        and all(_is_number(v) and math.isfinite(v) for v in value)
    ):
        return (float(value[0]), float(value[1]), float(value[2]))
    raise InputError(path, "origin", "bad origin", expected="[x, y, yaw] numbers", found=value)


def _negate(doc: dict[Any, Any], path: Path) -> bool:
    if "negate" not in doc:
        raise InputError(path, "negate", "missing key", expected="0 or 1")
    value = doc["negate"]
    if isinstance(value, bool) or value in (0, 1) and isinstance(value, int):
        return bool(value)
    raise InputError(path, "negate", "bad negate flag", expected="0 or 1", found=value)


def _mode(doc: dict[Any, Any], path: Path) -> str:
    value = doc.get("mode", "trinary")
    if value not in MODES:
        raise InputError(path, "mode", "unknown map mode", expected=" | ".join(MODES), found=value)
    return str(value)


def _decode(shade: FloatArray, alpha: FloatArray | None, p: _RosParams) -> npt.NDArray[np.int8]:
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


# ---- images ---------------------------------------------------------------------------


def _read_image(image: Path, yaml_path: Path) -> tuple[FloatArray, FloatArray | None]:
    """Brightness 0..1 per pixel (row 0 at the top) and alpha 0..1 if any pixel is not opaque.

    PGM (P5, P2) is read here, so the common map_saver output does not depend on an
    image library; everything else goes through Pillow.
    """
    data = _read_bytes(image, "map image")
    if data[:2] in (b"P5", b"P2"):
        return _read_pgm(data, image), None
    if image.suffix.lower() == ".pgm":
        raise InputError(
            image,
            "header",
            "bad magic number",
            expected="P5 or P2",
            found=data[:2].decode("latin-1"),
        )
    return _read_pillow(image, yaml_path)


def _pgm_tokens(data: bytes, count: int, start: int, image: Path) -> tuple[list[bytes], int]:
    """The next `count` whitespace-separated tokens from `start`, skipping `#` comments."""
    tokens: list[bytes] = []
    i, n = start, len(data)
    while len(tokens) < count:
        while i < n and data[i : i + 1].isspace():
            i += 1
        if i < n and data[i : i + 1] == b"#":
            while i < n and data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        if i >= n:
            raise InputError(
                image,
                "header",
                "truncated PGM header",
                expected=f"{count} more numbers",
                found=len(tokens),
            )
        j = i
        while j < n and not data[j : j + 1].isspace() and data[j : j + 1] != b"#":
            j += 1
        tokens.append(data[i:j])
        i = j
    return tokens, i


def _pgm_int(token: bytes, key: str, image: Path, low: int, high: int) -> int:
    text = token.decode("latin-1")
    if not text.isdigit() or not low <= int(text) <= high:
        raise InputError(
            image, key, "bad PGM header value", expected=f"{low} .. {high}", found=text
        )
    return int(text)


def _read_pgm(data: bytes, image: Path) -> FloatArray:
    """Decode a binary (P5, 8 or 16 bit big-endian) or plain (P2) PGM to brightness 0..1."""
    tokens, end = _pgm_tokens(data, 3, 2, image)
    width = _pgm_int(tokens[0], "width", image, 1, 1 << 20)
    height = _pgm_int(tokens[1], "height", image, 1, 1 << 20)
    maxval = _pgm_int(tokens[2], "maxval", image, 1, 65535)
    count = width * height
    if data[:2] == b"P5":
        values = _p5_pixels(data, end + 1, count, maxval, image)
    else:
        values = _p2_pixels(data, end, count, maxval, image)
    if int(values.max()) > maxval:
        raise InputError(
            image,
            "pixel data",
            "pixel value above maxval",
            expected=f"<= {maxval}",
            found=int(values.max()),
        )
    shade: FloatArray = values.reshape(height, width).astype(np.float64) / float(maxval)
    return shade


def _p5_pixels(data: bytes, start: int, count: int, maxval: int, image: Path) -> npt.NDArray[Any]:
    size = 2 if maxval > 255 else 1
    raster = data[start : start + count * size]
    if len(raster) < count * size:
        raise InputError(
            image,
            "pixel data",
            "truncated PGM: fewer pixels than the header says",
            expected=f"{count} pixels",
            found=len(raster) // size,
        )
    return np.frombuffer(raster, dtype=">u2" if size == 2 else np.uint8)


def _p2_pixels(data: bytes, start: int, count: int, maxval: int, image: Path) -> npt.NDArray[Any]:
    lines = data[start:].decode("latin-1").splitlines()
    words = [w for line in lines for w in line.split("#", 1)[0].split()]
    if len(words) < count:
        raise InputError(
            image,
            "pixel data",
            "truncated PGM: fewer pixels than the header says",
            expected=f"{count} pixels",
            found=len(words),
        )
    bad = next((w for w in words[:count] if not w.isdigit()), None)
    if bad is not None:
        raise InputError(
            image, "pixel data", "bad P2 pixel value", expected="an integer", found=bad
        )
    return np.array([int(w) for w in words[:count]], dtype=np.int64)


_PILLOW_ERRORS = (OSError, ValueError, SyntaxError, EOFError, Image.DecompressionBombError)


def _read_pillow(image: Path, yaml_path: Path) -> tuple[FloatArray, FloatArray | None]:
    """Any other image format: mean of R, G, B (as nav2 does) and alpha when not all opaque."""
    try:
        with Image.open(image) as img:
            img.load()
            return _pillow_channels(img, image)
    except _PILLOW_ERRORS as exc:
        raise InputError(
            image,
            None,
            "cannot decode the map image",
            found=str(exc),
            hint=f"named by {yaml_path}: image",
        ) from None


def _pillow_channels(img: Image.Image, image: Path) -> tuple[FloatArray, FloatArray | None]:
    if img.mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        values = np.asarray(img).astype(np.float64)
        if values.size and (values.min() < 0 or values.max() > 65535):
            raise InputError(image, None, "unsupported 32-bit image", expected="8 or 16 bit")
        return values / 65535.0, None
    has_alpha = "A" in img.mode or "a" in img.mode or "transparency" in img.info
    rgba = np.asarray(img.convert("RGBA" if has_alpha else "RGB")).astype(np.float64) / 255.0
    shade: FloatArray = rgba[:, :, :3].mean(axis=2)
    if not has_alpha:
        return shade, None
    alpha: FloatArray = rgba[:, :, 3]
    return shade, (alpha if bool((alpha < 1.0).any()) else None)


# ---- MovingAI ---------------------------------------------------------------------------


def _text(path: Path, what: str) -> str:
    raw = _read_bytes(path, what)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(path, None, f"{what} is not text (UTF-8/ASCII)") from None


def _movingai_header(lines: list[str], path: Path) -> tuple[int, int, int]:
    """(height, width, index of the first grid row) from the `type/height/width/map` header."""
    header: dict[str, str] = {}
    for i, line in enumerate(lines):
        words = line.split()
        if words == ["map"]:
            for key in ("type", "height", "width"):
                if key not in header:
                    raise InputError(path, key, "missing header line", expected=f"'{key} ...'")
            if header["type"] != "octile":
                raise InputError(
                    path, "type", "unknown map type", expected="octile", found=header["type"]
                )
            return _header_int(header, "height", path), _header_int(header, "width", path), i + 1
        if len(words) == 2:
            header[words[0]] = words[1]
        elif words:
            raise InputError(
                path,
                f"line {i + 1}",
                "bad header line",
                expected="'key value' or 'map'",
                found=line,
            )
    raise InputError(path, "map", "no 'map' line before the grid")


def _header_int(header: dict[str, str], key: str, path: Path) -> int:
    value = header[key]
    if not value.isdigit() or int(value) < 1:
        raise InputError(path, key, "bad header value", expected="an integer >= 1", found=value)
    return int(value)


def _load_movingai(path: Path, resolution: float) -> OccupancyMap:
    """A MovingAI benchmark map: '.' and 'G' free, everything else occupied, row 0 at the top."""
    lines = _text(path, "map file").splitlines()
    height, width, first = _movingai_header(lines, path)
    rows = [line.rstrip() for line in lines[first:]]
    while rows and not rows[-1]:
        rows.pop()
    if len(rows) != height:
        raise InputError(
            path, "map", "wrong number of grid rows", expected=str(height), found=len(rows)
        )
    for i, row in enumerate(rows):
        if len(row) != width:
            raise InputError(
                path,
                f"map row {i} (line {first + i + 1})",
                "wrong row width",
                expected=str(width),
                found=len(row),
            )
    free = np.array([[ch in MOVINGAI_FREE for ch in row] for row in rows], dtype=bool)
    grid = np.where(free, FREE, OCCUPIED).astype(np.int8)
    return OccupancyMap(
        path=path,
        width=width,
        height=height,
        resolution=resolution,
        origin=(0.0, 0.0, 0.0),
        data=_bottom_up(grid),
    )


def load_scen(path: Path, map_height: int) -> list[tuple[Cell, Cell]]:
    """MovingAI `.scen` start/goal pairs, converted to the costmap frame (y = H - 1 - row).

    The file's own height column must match the map it is used with; a scenario for a
    different map would otherwise give cells that look valid but are meaningless.
    """
    path = Path(path)
    lines = _text(path, "scenario file").splitlines()
    if lines and lines[0].split()[:1] == ["version"]:
        lines = lines[1:]
        offset = 2
    else:
        offset = 1
    pairs: list[tuple[Cell, Cell]] = []
    for i, line in enumerate(lines):
        if line.strip():
            pairs.append(_scen_pair(line, f"line {i + offset}", map_height, path))
    return pairs


def _scen_pair(line: str, key: str, map_height: int, path: Path) -> tuple[Cell, Cell]:
    fields = line.split("\t")
    if len(fields) != 9:
        fields = line.split()
    if len(fields) != 9:
        raise InputError(
            path, key, "bad scenario line", expected="9 tab-separated fields", found=len(fields)
        )
    try:
        width, height, sx, sy, gx, gy = (int(f) for f in fields[2:8])
    except ValueError:
        raise InputError(
            path, key, "bad scenario numbers", expected="integers", found=fields[2:8]
        ) from None
    if height != map_height:
        raise InputError(
            path,
            key,
            "scenario is for a map of another height",
            expected=str(map_height),
            found=height,
        )
    for x, y in ((sx, sy), (gx, gy)):
        if not (0 <= x < width and 0 <= y < height):
            raise InputError(
                path, key, "cell outside the map", expected=f"{width}x{height}", found=(x, y)
            )
    return (sx, map_height - 1 - sy), (gx, map_height - 1 - gy)


# --------------------------------------------------------------------------------------
# Planning grid
# --------------------------------------------------------------------------------------


def _dilate_axis(a: npt.NDArray[np.bool_], r: int, axis: int) -> npt.NDArray[np.bool_]:
    """1-D max filter of half-width r along one axis: a window sum over a cumulative sum."""
    n = a.shape[axis]
    shape = list(a.shape)
    shape[axis] = 1
    csum = np.concatenate(
        [np.zeros(shape, dtype=np.int64), np.cumsum(a, axis=axis, dtype=np.int64)], axis=axis
    )
    idx = np.arange(n)
    hi = np.minimum(idx + r + 1, n)
    lo = np.maximum(idx - r, 0)
    window = np.take(csum, hi, axis=axis) - np.take(csum, lo, axis=axis)
    return np.asarray(window > 0)


def inflate(blocked: npt.NDArray[np.bool_], radius_cells: int) -> npt.NDArray[np.bool_]:
    """Chebyshev dilation: a cell is blocked if any blocked cell is within radius_cells in x and y.

    The square kernel is separable, so two 1-D passes do it; cells past the map edge
    are not blocked (no wrap-around), so a wall at one edge never leaks to the other.
    """
    grid = np.asarray(blocked, dtype=bool)
    if grid.ndim != 2:
        raise ValueError(f"inflate needs a 2-D array, got shape {grid.shape}")
    if radius_cells < 0:
        raise ValueError(f"inflation radius must be >= 0 cells, got {radius_cells}")
    if radius_cells == 0 or grid.size == 0:
        return grid.copy()
    return _dilate_axis(_dilate_axis(grid, radius_cells, 1), radius_cells, 0)


def inflation_cells(m: OccupancyMap, inflation_m: float) -> int:
    """Inflation radius in cells: ceil(inflation / resolution), tolerant of float noise."""
    if not math.isfinite(inflation_m) or inflation_m < 0:
        raise ValueError(f"inflation must be a finite number >= 0 m, got {inflation_m}")
    return max(0, math.ceil(inflation_m / m.resolution - 1e-9))


def planning_blocked(m: OccupancyMap, inflation_m: float) -> npt.NDArray[np.bool_]:
    """The planner's obstacle grid [y, x]: every not-free cell (unknown too), inflated."""
    return inflate(~m.free_mask(), inflation_cells(m, inflation_m))


def map_summary(m: OccupancyMap) -> dict[str, Any]:
    """Size, scale and cell counts of a map, for reports and `tamodel check`."""
    return {
        "file": str(m.path),
        "width": m.width,
        "height": m.height,
        "resolution": m.resolution,
        "origin": list(m.origin),
        **m.counts(),
    }
