"""MovingAI benchmark files: `.map` grids and `.scen` start/goal pairs.

'.' and 'G' are free, every other terrain character is blocked ('S', swamp, too);
only `type octile` is accepted. The grid has no scale of its own: the scenario
gives it (`map: {file: x.map, resolution: 0.5}`, default 1.0 m), origin [0, 0, 0].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tamodel.errors import InputError
from tamodel.gridmap.grid import FREE, OCCUPIED, Cell, OccupancyMap, bottom_up
from tamodel.gridmap.source import ascii_int, check_cells, read_text
from tamodel.limits import MAX_TEXT_BYTES

MOVINGAI_FREE = frozenset(".G")
"""MovingAI terrain characters a robot may stand on; everything else is blocked."""

MOVINGAI_SUFFIX = ".map"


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
    value = ascii_int(header[key])
    if value is None or value < 1:
        raise InputError(path, key, "bad header value", expected="an integer >= 1",
                         found=header[key])
    return value


def load_movingai(path: Path, resolution: float) -> OccupancyMap:
    """A MovingAI benchmark map: '.' and 'G' free, everything else occupied, row 0 at the top."""
    lines = read_text(path, "map file", MAX_TEXT_BYTES).splitlines()
    height, width, first = _movingai_header(lines, path)
    check_cells(path, "height", width, height)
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
        data=bottom_up(grid),
    )


def load_scen(path: Path, map_height: int) -> list[tuple[Cell, Cell]]:
    """MovingAI `.scen` start/goal pairs, converted to the costmap frame (y = H - 1 - row).

    The file's own height column must match the map it is used with; a scenario for a
    different map would otherwise give cells that look valid but are meaningless.
    """
    path = Path(path)
    lines = read_text(path, "scenario file", MAX_TEXT_BYTES).splitlines()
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
    numbers = [ascii_int(f.strip()) for f in fields[2:8]]
    if any(v is None for v in numbers):
        raise InputError(
            path, key, "bad scenario numbers", expected="integers", found=fields[2:8]
        )
    width, height, sx, sy, gx, gy = (int(v) for v in numbers)  # type: ignore[arg-type]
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
