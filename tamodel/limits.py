"""Every input limit in one table (README "Limits" lists the same numbers).

A verifier that a team puts in CI must answer every input with an exit code in a
bounded time, so each size the work grows with is capped here and checked while
the input is read, before any planning or model building starts. Going over a limit
is bad input (exit 2): the user must change the file, and the error says which key
and what the largest allowed value is. Exit 3 ("unknown") is kept for budgets that
run out during the search itself (--timeout, --max-states).

The numbers are chosen so that the largest accepted input still builds its model in
seconds and fits a laptop's memory; none of the bundled scenarios is near any of them.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from tamodel.scenario import Scenario

# ---- files -------------------------------------------------------------------------
MAX_TEXT_BYTES = 16 * 1024 * 1024
"""Scenario YAML, map YAML, MovingAI .map and .scen files (16 MiB)."""
MAX_IMAGE_BYTES = 64 * 1024 * 1024
"""A map image file (64 MiB)."""
MAX_TRACE_BYTES = 256 * 1024 * 1024
"""A trace file given to --replay / --choices (256 MiB)."""
MAX_NESTING = 64
"""Depth of nested mappings/lists in a YAML or JSON file."""
MAX_YAML_ALIASES = 10_000
"""`*alias` references in one YAML file."""
MAX_YAML_NODES = 1_000_000
"""Nodes of a YAML document counted with every alias expanded (stops alias bombs)."""
MAX_QUOTE_CHARS = 80
"""How much of a bad value an error message quotes."""
MAX_MESSAGE_CHARS = 600
"""Longest error line (key paths and quoted values included)."""

# ---- maps --------------------------------------------------------------------------
MAX_MAP_CELLS = 4096 * 4096
"""Cells (pixels) of a decoded map, checked from the image header before decoding."""
MAX_COORD_M = 1e9
"""|origin x, y|, |world x, y| and the map's extent, in metres."""
MAX_FINE_GRID_CELLS = 512 * 512
"""Cells of a scenario's grid when no `map.cell_size` is given: above it the loader
suggests a cell size from the robots' footprint (`map.cell_size` = the resolution keeps
the fine grid on purpose)."""
MIN_RESOLUTION_M = 1e-6
MAX_RESOLUTION_M = 1e6

# ---- scenarios ---------------------------------------------------------------------
MAX_ROBOTS = 256
MAX_DURATION_MS = 3_600_000
"""Any one time value in ms: scan period, phase, jitter, waiting time, a crossing or a
turn (one hour). Below it, sums over a horizon stay far inside 32-bit solver ints."""
MAX_HORIZON_MS = 2**31 - 1
"""The horizon fits a signed 32-bit integer (UPPAAL's int, Z3 bit-vectors)."""
MAX_HORIZON_SCANS = 200_000
"""Scan periods in one horizon: the length of a run any engine steps through."""
MAX_LANE_CELLS = 64
"""How far (cells) a robot's lane reaches: step + length + stop_zone, or its width."""
MAX_LASER_CELLS = 256
"""How far (cells) the laser sees on the map: min(max_range / res, map side)."""
MAX_REPLANS = 16
MAX_BACKOFF_CHOICES = 16
MAX_BACKOFF_CELLS = 1000
MAX_ROUTE_TREE_LIMIT = 1_000_000
"""The largest `recovery.route_tree_limit` a scenario may set (default 20,000)."""
MAX_TIMEOUT_S = 1e6
"""--timeout, in seconds (about 11.6 days); `inf` is not a timeout."""


def horizon_limit_ms(scan_period_ms: int) -> int:
    """The longest horizon allowed with this scan period (both limits above)."""
    return min(MAX_HORIZON_MS, MAX_HORIZON_SCANS * scan_period_ms)


def check_horizon(scenario: Scenario, horizon: int, key: str) -> None:
    """Refuse a horizon (the scenario's default, or --horizon) longer than the limits."""
    from tamodel.errors import InputError

    most = horizon_limit_ms(scenario.laser.rate)
    if horizon > most:
        default = " (3 x the slowest robot's undisturbed route time)" \
            if key == "check.horizon" and scenario.check.horizon is None else ""
        raise InputError(
            scenario.path, key, f"horizon{default} longer than {MAX_HORIZON_SCANS} scan periods",
            expected=f"at most {most} ms with laser.rate {scenario.laser.rate}", found=horizon,
            hint="set check.horizon, or a faster robot or scan rate")


STATE_MEMORY_BYTES = 512 * 1024 * 1024
"""What the explorer's stored states may take by default (the --max-states default is
this divided by the size of one state), so a laptop answers "unknown" instead of
swapping or being killed."""


# ---- the model build (issue 15) ------------------------------------------------------
BUILD_MEMORY_MB = 2048
"""What building one scenario's model (planning grids, route trees, tables) may add to
the process's resident memory, in MiB; the environment variable TAMODEL_BUILD_MEMORY_MB
overrides it. Past it the build stops with exit 3 (a budget, like --max-states: the
same input may fit a larger machine), instead of swapping or being killed."""
BUILD_MEMORY_ENV = "TAMODEL_BUILD_MEMORY_MB"


class BudgetExceeded(Exception):
    """A budget ran out while building (exit 3, "unknown"): names the file and budget."""

    def __init__(self, file: object, key: str, problem: str) -> None:
        self.file = None if file is None else str(file)
        self.key = key
        self.problem = problem
        super().__init__(self.message())

    def message(self) -> str:
        return f"{self.file or '<input>'}: {self.key}: {self.problem}"

    def with_file(self, file: object) -> BudgetExceeded:
        return BudgetExceeded(file, self.key, self.problem)


def _resident_bytes() -> int:
    """The process's resident set now (Linux /proc; 0 where it cannot be read)."""
    try:
        with open("/proc/self/statm", "rb") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return 0
    return pages * _PAGE


try:
    _PAGE = os.sysconf("SC_PAGE_SIZE")
except (ValueError, OSError, AttributeError):  # not POSIX: assume 4 KiB pages
    _PAGE = 4096


def build_memory_from_env() -> float:
    """TAMODEL_BUILD_MEMORY_MB if set (a number of MiB, 0 or more), else the default.

    A value that is not one is bad input (exit 2), not silently the default: the user
    set it to change something."""
    from tamodel.errors import InputError

    raw = os.environ.get(BUILD_MEMORY_ENV, "").strip()
    if not raw:
        return float(BUILD_MEMORY_MB)
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    if not value >= 0 or value == float("inf"):
        raise InputError("environment", BUILD_MEMORY_ENV, "not a memory budget",
                         expected="a number of MiB, 0 or more", found=raw)
    return value


class BuildMemory:
    """The build's memory budget: resident memory added since `start`, checked often.

    Growth, not the absolute size, so a process that already holds other models (a
    test session, a sweep) is not charged for them.
    """

    def __init__(self, megabytes: float | None = None) -> None:
        if megabytes is None:
            megabytes = build_memory_from_env()
        self.megabytes = megabytes
        self.base = _resident_bytes()

    def used_mb(self) -> float:
        now = _resident_bytes()
        return max(0, now - self.base) / (1024 * 1024) if now else 0.0

    def check(self, stage: str) -> None:
        used = self.used_mb()
        if used > self.megabytes:
            raise BudgetExceeded(
                None, "build memory",
                f"building the model took more than {self.megabytes:g} MiB ({used:.0f} MiB, "
                f"at {stage}); set {BUILD_MEMORY_ENV} higher, or give map.cell_size, or "
                "lower recovery.max_replans / backoff_steps")
