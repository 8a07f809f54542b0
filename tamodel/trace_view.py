"""The typed per-robot view of a trace: what each robot did, as a sequence of segments.

A trace (tamodel/trace.py, docs/trace-format.md) records every robot's state after
each instant. Pictures and reports want it the other way round: per robot, the spells
it stood in a cell, turned, crossed from one cell to the next (with the exact start
and end ms), waited (with the lane it waits on), backed off, and how it ended.
`TraceView.of` builds that once, from the trace's own records: crossing and turning
times and lanes are recorded there (since trace version 2), so nothing is re-derived
from the scenario or the network, and a trace whose records contradict themselves (a
crossing that ends when its own duration says it cannot) is refused.

Segments of one robot follow each other without gaps from 0 ms; a segment holds on
[t0, t1), and the last one reaches the end of the run (a crossing or turn cut short by
the end keeps its own end, later than the run's).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from tamodel import discretization as disc
from tamodel.errors import InputError
from tamodel.gridmap import Cell
from tamodel.scenario import RobotSpec
from tamodel.trace import Trace

CROSSING = ("Crossing", "Crossing2")  # mover locations in which a robot moves
MODES = ("READY", "MOVING", "WAITING", "BACKING", "DONE", "STUCK")  # as the trace shows them


@dataclass(frozen=True)
class Stand:
    """Standing still in `cell`: READY (deciding, or waiting for a scan), BACKING (between
    back steps), DONE or STUCK (for good)."""

    t0: float
    t1: float
    mode: str
    cell: Cell
    heading: int


@dataclass(frozen=True)
class Wait:
    """Standing in `cell`, WAITING for the lane of the next move to clear."""

    t0: float
    t1: float
    mode: str
    cell: Cell
    heading: int
    lane: tuple[Cell, ...]


@dataclass(frozen=True)
class Turn:
    """Turning in place, at the turn rate, from one heading to that of the coming move;
    `lane` is what the controller checked for that move."""

    t0: float
    t1: float
    mode: str
    cell: Cell
    heading_from: int
    heading_to: int
    lane: tuple[Cell, ...]

    @property
    def steps(self) -> int:
        """45-degree steps turned, signed (counter-clockwise positive), as the model counts
        them: the shorter way, and +4 for a half turn."""
        a = (self.heading_to - self.heading_from) % 8
        return a if a <= 4 else a - 8


@dataclass(frozen=True)
class Cross:
    """Crossing at constant speed from cell `start` (at t0) to cell `end` (at t1); backing
    off when `mode` is BACKING. `lane` is what the controller checked for a forward move."""

    t0: float
    t1: float
    mode: str
    start: Cell
    end: Cell
    heading: int
    lane: tuple[Cell, ...]

    @property
    def backing(self) -> bool:
        return self.mode == "BACKING"


Segment = Stand | Wait | Turn | Cross
Record = tuple[Cell | None, ...]  # per robot: its cell in a robot's last scan, None = unseen


@dataclass(frozen=True)
class RobotTrack:
    """One robot's run: its segments in time order and its scan records as they changed."""

    id: str
    segments: tuple[Segment, ...]
    records: tuple[tuple[int, Record], ...]  # (from ms, record); none before the first step
    _starts: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _record_starts: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_starts", tuple(s.t0 for s in self.segments))
        object.__setattr__(self, "_record_starts", tuple(t for t, _ in self.records))

    def segment_at(self, t: float) -> Segment:
        """The segment holding at t (the later one at a boundary: the state after the instant)."""
        return self.segments[max(0, bisect.bisect_right(self._starts, t) - 1)]

    def record_at(self, t: float) -> Record:
        """The robot's scan record at t: where it last saw each robot (None: not seen);
        empty before its first recorded instant."""
        i = bisect.bisect_right(self._record_starts, t) - 1
        return self.records[i][1] if i >= 0 else ()

    @property
    def final_mode(self) -> str:
        return self.segments[-1].mode


@dataclass(frozen=True)
class TraceViolation:
    """One recorded property violation, typed: when (exact contact time if known), who, how."""

    property: str
    time_ms: float | None
    robots: tuple[str, ...]
    detail: str
    kind: str | None
    cells: tuple[Cell, ...]
    distance_m: float | None


@dataclass(frozen=True)
class TraceView:
    """A trace read once: a track per robot, what the run came to, when it ended."""

    tracks: tuple[RobotTrack, ...]
    times: tuple[int, ...]  # the recorded instants (ms)
    end_ms: float
    end: str  # finished | horizon | violation | livelock | quiescent
    engine: str
    horizon: int
    violations: tuple[TraceViolation, ...]

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(t.id for t in self.tracks)

    @property
    def collision(self) -> TraceViolation | None:
        """The first no_collision violation, or None."""
        return next((v for v in self.violations if v.property == "no_collision"), None)

    @property
    def collision_pair(self) -> tuple[int, int] | None:
        """Indices of the two robots of the first collision (None without one)."""
        c = self.collision
        pair = [self.ids.index(r) for r in c.robots if r in self.ids] if c else []
        return (pair[0], pair[1]) if len(pair) == 2 else None

    @classmethod
    def of(cls, trace: Trace, robots: Sequence[RobotSpec]) -> TraceView:
        """The view of `trace`, whose robots must be `robots` (the scenario's, in order).

        The scenario's start cells are read only for a trace without steps (nothing
        happened: everyone stands at the start).
        """
        ids = [r.id for r in robots]
        if trace.steps:
            found = [r.get("id") for r in trace.steps[0].robots]
            if found != ids:
                raise InputError(trace.scenario, "steps[0].robots",
                                 "the trace's robots are not the scenario's", expected=str(ids),
                                 found=found)
        violations = tuple(_violation(trace, n, v) for n, v in enumerate(trace.violations))
        end = _end_ms(trace, violations)
        tracks = tuple(_track(trace, k, r, end) for k, r in enumerate(robots))
        return cls(tracks, tuple(s.time for s in trace.steps), end, trace.end, trace.engine,
                   trace.horizon, violations)


def _end_ms(trace: Trace, violations: Sequence[TraceViolation]) -> float:
    """The last step, a later violation (a contact inside a delay), or the horizon."""
    times = [float(trace.steps[-1].time)] if trace.steps else [0.0]
    times += [v.time_ms for v in violations if v.time_ms is not None]
    if trace.end == "horizon":
        times.append(float(trace.horizon))
    return max(times)


def _violation(trace: Trace, n: int, v: dict[str, Any]) -> TraceViolation:
    try:
        when = v.get("exact_time_ms", v.get("time_ms"))
        dist = v.get("distance_m")
        return TraceViolation(
            str(v.get("property", "?")), None if when is None else float(when),
            tuple(str(r) for r in v.get("robots") or ()), str(v.get("detail", "")),
            None if v.get("kind") is None else str(v["kind"]),
            tuple((int(c[0]), int(c[1])) for c in v.get("cells") or ()),
            None if dist is None else float(dist))
    except (TypeError, ValueError, IndexError, AttributeError) as e:
        raise InputError(trace.scenario, f"violations[{n}]", f"malformed violation ({e})") from None


def _cell(value: Any) -> Cell:
    return (int(value[0]), int(value[1]))


def _track(trace: Trace, k: int, spec: RobotSpec, end: float) -> RobotTrack:
    """Robot k's segments: consecutive records of one motion merge into one segment.

    Records are compared as the trace holds them and converted only where a segment or
    a scan record begins, so a long trace costs little more than reading it.
    """
    segments: list[Segment] = []
    records: list[tuple[int, Record]] = []
    key: tuple[Any, ...] | None = None
    seen: Any = None  # the last scan record, raw
    for n, step in enumerate(trace.steps):
        where = f"steps[{n}].robots[{k}]"
        try:
            r = step.robots[k]
            mode, mover, raw_lane = r["mode"], r["mover"], r["lane"]
            cell, to, heading = _cell(r["cell"]), _cell(r["to"]), int(r["heading"])
            if r["record"] != seen:
                seen = r["record"]
                records.append((step.time, tuple(
                    None if c[0] < 0 or c[1] < 0 else _cell(c) for c in seen)))
            if mover == "Turning":
                now: tuple[Any, ...] = ("turn", mode, cell, to)
            elif mover in CROSSING:
                now = ("cross", mode, cell, to)
            elif mode == "WAITING":
                now = ("wait", cell, heading, raw_lane)
            else:
                now = ("stand", mode, cell, heading)
            if now == key:
                continue
            lane = tuple(_cell(c) for c in raw_lane)
            turn_ms, cross_ms = int(r["turn_ms"]), int(r["cross_ms"])
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise InputError(trace.scenario, where, f"malformed robot record ({e!r})") from None
        if mode not in MODES:
            raise InputError(trace.scenario, f"{where}.mode", "unknown mode",
                             expected=" | ".join(MODES), found=mode)
        t = step.time
        if segments:
            last = segments[-1]
            if isinstance(last, Turn | Cross):
                if last.t1 != t:
                    what = "turn" if isinstance(last, Turn) else "crossing"
                    raise InputError(trace.scenario, where,
                                     f"{spec.id}'s {what} from {last.t0} ms ends at {last.t1} ms "
                                     f"by its own duration, but the trace ends it at {t} ms")
            else:
                segments[-1] = replace(last, t1=t)
        key = now
        if now[0] == "turn":
            try:
                towards = disc.heading_of(to[0] - cell[0], to[1] - cell[1])
            except ValueError:
                raise InputError(trace.scenario, f"{where}.to", "not a neighbour of the cell",
                                 found=list(to)) from None
            segments.append(Turn(t, t + turn_ms, mode, cell, heading, towards, lane))
        elif now[0] == "cross":
            segments.append(Cross(t, t + cross_ms, mode, cell, to, heading, lane))
        elif now[0] == "wait":
            segments.append(Wait(t, t, mode, cell, heading, lane))
        else:
            segments.append(Stand(t, t, mode, cell, heading))
    if not segments:
        heading = spec.start_heading or 0
        segments.append(Stand(0, 0, "READY", spec.start, heading))
    first = segments[0]
    if first.t0 > 0:  # before the first event everyone stands where the first record shows
        if isinstance(first, Stand) and first.mode == "READY":
            segments[0] = replace(first, t0=0)
        else:
            cell = first.start if isinstance(first, Cross) else first.cell
            heading = first.heading_from if isinstance(first, Turn) else first.heading
            segments.insert(0, Stand(0, first.t0, "READY", cell, heading))
    last = segments[-1]
    if not isinstance(last, Turn | Cross):
        segments[-1] = replace(last, t1=max(end, last.t0))
    return RobotTrack(spec.id, tuple(segments), tuple(records))


__all__ = ["CROSSING", "Cross", "Record", "RobotTrack", "Segment", "Stand", "TraceView",
           "TraceViolation", "Turn", "Wait"]
