"""Discretization of continuous robots onto the grid (DESIGN §4).

Everything the model needs about time and space is an integer or a small table:
crossing and turning times in milliseconds, the lane of cells a move checks for
other robots, which cell offsets a scanner can see. These are pure functions with
no I/O so that the model builder, the exporters and the tests all derive the very
same numbers from the same rules (half-up rounding, cell centres, inclusive
bounds with a 1e-9 tolerance against floating-point noise).
"""

from __future__ import annotations

import math

EPS = 1e-9
"""Tolerance for inclusive metric comparisons (cell centres are multiples of res)."""

HEADINGS: tuple[tuple[int, int], ...] = (
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
)
"""Unit steps of the 8 headings: 0=E, 1=NE, 2=N, ... 7=SE (counter-clockwise, y up)."""

HEADING_NAMES: tuple[str, ...] = ("E", "NE", "N", "NW", "W", "SW", "S", "SE")

_HEADING_INDEX = {step: h for h, step in enumerate(HEADINGS)}


def heading_of(dx: int, dy: int) -> int:
    """Heading index of a unit step (dx, dy) between 8-neighbour cells."""
    try:
        return _HEADING_INDEX[(dx, dy)]
    except KeyError:
        raise ValueError(f"({dx}, {dy}) is not a unit step between 8-neighbours") from None


def is_diagonal(heading: int) -> bool:
    """True for NE, NW, SW, SE (odd headings)."""
    return heading % 2 == 1


def round_half_up(x: float) -> int:
    """DESIGN's rounding, floor(x + 0.5); 1e-9 keeps e.g. 2.4999999999 from rounding down."""
    return math.floor(x + 0.5 + EPS)


def edge_ms(res: float, speed: float) -> int:
    """Time to cross one cell straight, centre to centre: round(1000 * res / speed)."""
    if speed <= 0:
        raise ValueError(f"speed must be positive, got {speed}")
    return round_half_up(1000.0 * res / speed)


def diagonal_ms(res: float, speed: float) -> int:
    """Diagonal crossing, round(edge_ms * sqrt 2) from the already rounded edge time.

    Rounding from the rounded edge time is the study's rule (1.5 m/s gives 170 / 240).
    """
    return round_half_up(edge_ms(res, speed) * math.sqrt(2.0))


def crossing_ms(res: float, speed: float, heading: int) -> int:
    """Crossing time of one move in the given heading."""
    return diagonal_ms(res, speed) if is_diagonal(heading) else edge_ms(res, speed)


def turn_steps(h: int, d: int) -> int:
    """Smallest number of 45-degree rotations from heading h to heading d (0..4)."""
    diff = (d - h) % 8
    return min(diff, 8 - diff)


def turn_ms(h: int, d: int, turn_rate: float) -> int:
    """Time to turn in place from h to d at turn_rate deg/s; 0 when turn_rate is 0."""
    if turn_rate == 0:
        return 0
    return round_half_up(1000.0 * 45.0 * turn_steps(h, d) / turn_rate)


def step_length(heading: int, res: float) -> float:
    """Distance between the centres of a cell and its neighbour in that heading (m)."""
    return res * math.sqrt(2.0) if is_diagonal(heading) else res


def _frame(dx: int, dy: int, heading: int, res: float) -> tuple[float, float]:
    """Offset (dx, dy) cells in metres, in the frame rotated to heading (x' ahead, y' left).

    The heading vector is integer, so rotations by 90 degrees give exactly mirrored values
    and lanes of the 8 headings are exact rotations of each other.
    """
    hx, hy = HEADINGS[heading]
    norm = math.hypot(hx, hy)
    along = (dx * hx + dy * hy) * res / norm
    lateral = (dy * hx - dx * hy) * res / norm
    return along, lateral


def lane_offsets(
    heading: int,
    res: float,
    length: float,
    width: float,
    safe_margin: float,
    stop_zone: float,
) -> tuple[tuple[int, int], ...]:
    """Cell offsets whose occupant blocks a move in `heading` (DESIGN §4, sorted).

    The lane is what the robot's laser check demands free: the step itself, then the
    stop zone between its front and the other robot's back (both half a length), as
    wide as both half widths plus the safe margin.
    """
    ahead = step_length(heading, res) + length / 2 + stop_zone + length / 2
    side = width / 2 + safe_margin + width / 2
    reach = math.ceil(max(ahead, side) / res) + 1
    offsets = []
    for dx in range(-reach, reach + 1):
        for dy in range(-reach, reach + 1):
            along, lateral = _frame(dx, dy, heading, res)
            if along > EPS and along <= ahead + EPS and abs(lateral) <= side + EPS:
                offsets.append((dx, dy))
    return tuple(sorted(offsets))


def all_lane_offsets(
    res: float, length: float, width: float, safe_margin: float, stop_zone: float
) -> tuple[tuple[tuple[int, int], ...], ...]:
    """Lane offsets of the 8 headings, indexed by heading."""
    return tuple(
        lane_offsets(h, res, length, width, safe_margin, stop_zone) for h in range(len(HEADINGS))
    )


def collision_distance(width_a: float, margin_a: float, width_b: float, margin_b: float) -> float:
    """Centre distance below which two robots collide (m).

    Half widths of both plus the larger collision margin; for equal robots this is
    width + collision_margin as DESIGN §7 says.
    """
    return (width_a + width_b) / 2 + max(margin_a, margin_b)


def nyquist_max_speed(res: float, scan_period_ms: float) -> float:
    """Largest speed (m/s) that keeps a cell crossing longer than two scan periods."""
    return 1000.0 * res / (2.0 * scan_period_ms)


def violates_nyquist(res: float, speed: float, scan_period_ms: float) -> bool:
    """True unless scan period < edge_ms / 2 (the study's rule, on the rounded edge time)."""
    return not 2 * scan_period_ms < edge_ms(res, speed)


def perceived_switch_ms(crossing: int) -> int:
    """Elapsed crossing time at which a scan starts seeing a mover in the cell it enters.

    While elapsed * 2 < crossing the mover is nearer the cell it left; from
    ceil(crossing / 2) on it is perceived in the cell it is entering.
    """
    return (crossing + 1) // 2


def visible(dx: int, dy: int, heading: int, res: float, fov_deg: float, max_range: float) -> bool:
    """Whether a scanner in heading sees a target (dx, dy) cells away (inclusive bounds).

    Walls do not hide robots (DESIGN §4); the target's own cell is always seen.
    """
    if dx == 0 and dy == 0:
        return True
    if (dx * dx + dy * dy) * res * res > max_range * max_range + EPS:
        return False
    hx, hy = HEADINGS[heading]
    angle = math.degrees(abs(math.atan2(hx * dy - hy * dx, hx * dx + hy * dy)))
    return angle <= fov_deg / 2 + EPS


def visibility_offsets(
    heading: int, res: float, fov_deg: float, max_range: float
) -> frozenset[tuple[int, int]]:
    """All cell offsets a scanner in heading sees (for constant tables)."""
    reach = math.floor(max_range / res + EPS)
    return frozenset(
        (dx, dy)
        for dx in range(-reach, reach + 1)
        for dy in range(-reach, reach + 1)
        if visible(dx, dy, heading, res, fov_deg, max_range)
    )
