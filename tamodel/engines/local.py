"""Each robot's own control graph: its decisions with the other robots abstracted away.

A robot's controller state between decisions is small — mode, route position, heading,
waits, replans, the blocked position, back-off left and done — and what the other robots
do reaches it only through its scan record (blocked or not, the cell behind occupied or
not). Exploring that graph with every record outcome allowed gives, per decision step,
a superset of the states the robot can be in. The timestamp encoding uses the layers to
select one of the few states possible at each step (one Boolean per state), and the
graph's acyclicity proves no_livelock (every robot's run is finite: DESIGN-NOTES).
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

from tamodel.engines.results import OutOfTime
from tamodel.engines.robot_facts import FleetFacts, RobotFacts

INIT, READY, WAITING, BACKING, FINAL = range(5)
DONE, MOVE, WAIT, RECOVER, BACK, REPLAN, STUCK, IDLE = range(8)
KIND_NAMES = ("done", "move", "wait", "recover", "back", "replan", "stuck", "idle")


@dataclass(frozen=True, order=True)
class Local:
    """A robot's controller state before a decision (components not read are 0)."""

    mode: int
    g: int  # global route position (RBASE[route] + idx)
    rb: int  # RBASE of the route being followed
    head: int
    waits: int = 0
    replans: int = 0
    bg: int = 0  # position where the robot was blocked (WAITING, BACKING)
    back: int = 0
    backed: int = 0


def rotation(head: int, d: int) -> int:
    """45-degree steps from heading `head` to `d` (0..4)."""
    a = (d - head + 8) % 8
    return a if a <= 4 else 8 - a


def others_cells(f: FleetFacts, r: RobotFacts) -> frozenset[int]:
    """Every cell another robot's route tree lets it stand in or perceive."""
    out: set[int] = set()
    for b in f.collision.bodies:
        if b.robot != r.id:
            out.update(y * f.width + x for x, y in b.cells)
    return frozenset(out)


def lane_cells(f: FleetFacts, r: RobotFacts, g: int) -> list[int]:
    """The cells whose occupant blocks the move from route position g."""
    cx, cy = f.rx[g], f.ry[g]
    return [(cy + dy) * f.width + cx + dx for dx, dy in r.lanes[f.rdir[g]]
            if 0 <= cx + dx < f.width and 0 <= cy + dy < f.height]


def perception_pads(f: FleetFacts, r: RobotFacts) -> tuple[int, int]:
    """(before, after): a robot is perceived in a cell from at least `before` ms before
    its arrival (the half event of the move in) to at most `after` ms after its last
    decision there (a turn and half a crossing, the half event of the move out)."""
    return ((max(r.cross) + f.jitter) // 2 + 1,
            max(r.turn) + (max(r.cross) + f.jitter + 1) // 2 + 1)


def blockable(f: FleetFacts, r: RobotFacts, g: int, others: frozenset[int]) -> bool:
    """Some other robot can ever stand in the lane of the move from position g."""
    return any(c in others for c in lane_cells(f, r, g))


def successors(f: FleetFacts, r: RobotFacts, s: Local,
               others: frozenset[int] | None = None,
               gate: tuple[bool, bool] = (True, True), frozen: bool = False,
               sure: bool = False) -> Iterator[tuple[int, Local, int]]:
    """(kind, next state, choice) for every step the robot may take from s, whatever its
    record says (choice: the back-off index of a recover, else 0). With `others` (the
    cells other robots can ever be in), a record that can never block is not assumed;
    `gate` = (the lane may be recorded blocked, the cell behind may be recorded
    occupied) at this step and position, from the fleet's time-aware exploration.
    `frozen`: the step surely comes after the horizon asked about; nothing it does can
    matter, so the state just stays (an idle step taking no time). `sure`: the lane is
    surely recorded blocked (`Occupancy.blocks`), so the robot does not move."""
    if s.mode == FINAL or frozen:
        yield IDLE, s, 0
        return
    if s.mode in (INIT, READY, WAITING):
        at_goal = f.cell(s.g) in r.goal
        if s.mode != WAITING and at_goal:
            yield DONE, Local(FINAL, s.g, s.rb, s.head, replans=s.replans), 0
            return
        if not sure:
            yield MOVE, Local(READY, s.g + 1, s.rb, f.rdir[s.g], replans=s.replans), 0
        if not gate[0] or (others is not None and not blockable(f, r, s.g, others)):
            return
        if s.mode != WAITING:
            yield WAIT, Local(WAITING, s.g, s.rb, s.head, 0, s.replans, s.g), 0
        elif s.waits + 1 < r.maxwait:
            yield WAIT, Local(WAITING, s.g, s.rb, s.head, s.waits + 1, s.replans, s.bg), 0
        else:
            for b, steps in enumerate(f.backoff):
                yield RECOVER, Local(BACKING, s.g, s.rb, s.head, 0, s.replans, s.bg, steps, 0), b
        return
    # BACKING
    may_back = s.back > 0 and s.g != s.rb
    if may_back:
        yield BACK, Local(BACKING, s.g - 1, s.rb, s.head, 0, s.replans, s.bg, s.back - 1,
                          s.backed + 1), 0
    # not backing: forced when nothing is left, possible when the cell behind is recorded
    if may_back and (not gate[1] or (others is not None and f.cell(s.g - 1) not in others)):
        return
    route = f.detour_of(s.bg, s.backed)
    if s.replans < f.max_replans and route >= 0:
        g = f.rbase[route]
        yield REPLAN, Local(READY, g, g, s.head, replans=s.replans + 1), 0
    else:
        yield STUCK, Local(FINAL, s.g, s.rb, s.head, replans=s.replans + 1), 0


@dataclass
class Layers:
    """States possible before each decision step of one robot (layer s = before step s)."""

    states: list[set[Local]]
    acyclic: bool  # the control graph has no cycle (the robot's run is finite)
    longest: int  # steps on the longest path to a final state (-1: not computed)
    others: frozenset[int]  # cells the other robots can ever be in
    times: list[tuple[int, int]]  # earliest, latest time of each layer's decision
    # per layer and state: (earliest, latest decision time, earliest arrival at its cell)
    spans: list[dict[Local, tuple[int, int, int]]]
    # per layer and position g: (may be recorded blocked, cell behind may be occupied);
    # a position not listed has (True, True)
    gates: list[dict[int, tuple[bool, bool]]] = field(default_factory=list)
    cut: int | None = None  # states whose earliest decision is after this are frozen

    def frozen(self, s: int, x: Local) -> bool:
        return self.cut is not None and self.spans[min(s, len(self.spans) - 1)][x][0] > self.cut

    def gate(self, s: int, g: int) -> tuple[bool, bool]:
        if not self.gates:
            return True, True
        return self.gates[min(s, len(self.gates) - 1)].get(g, (True, True))

    def successors(self, f: FleetFacts, r: RobotFacts, x: Local, s: int
                   ) -> Iterator[tuple[int, Local, int]]:
        """`successors` of state x at step s, as this exploration allowed them."""
        return successors(f, r, x, self.others, self.gate(s, x.g), self.frozen(s, x))


class Occupancy:
    """When each robot can be *perceived* in each cell: merged time intervals per
    (robot, cell), from the time spans of its layers (`of_layers`) or of its timed graph
    (`of_graphs`): from the half event of the move into the cell (at least half a
    crossing before the earliest arrival) to the half event of the move out (at most a
    turn and half a crossing after the latest decision). An over-approximation of every
    run, so a record it rules out is never seen. From graphs also `sure`: when a robot
    is perceived in a cell in every run (`_sure`), so that a record it shows is always
    seen and a move it blocks is never made (`blocks`)."""

    def __init__(self, where: dict[str, dict[int, list[tuple[int, int]]]],
                 sure: dict[str, dict[int, list[tuple[int, int]]]] | None = None) -> None:
        self.where = where
        self.sure = sure or {}

    @classmethod
    def of_layers(cls, f: FleetFacts, layers: dict[str, Layers]) -> Occupancy:
        """After its last explored layer a robot may be anywhere in its route tree."""
        where = {}
        for r in f.robots:
            lay = layers[r.id]
            pad_in, pad = perception_pads(f, r)
            raw: dict[int, list[tuple[int, int]]] = {}
            last = len(lay.spans) - 1
            for q, span in enumerate(lay.spans):
                for x, (_lo, hi, since) in span.items():
                    end = INF if x.mode == FINAL or q == last else hi + pad
                    raw.setdefault(f.cell(x.g), []).append((since - pad_in, end))
            tail = min((v[0] for v in lay.spans[last].values()), default=0) - pad
            _anywhere(f, r.id, raw, tail)
            where[r.id] = {c: _merge(iv) for c, iv in raw.items()}
        return cls(where)

    @classmethod
    def of_graphs(cls, f: FleetFacts, graphs: dict[str, Graph], until: int | None = None
                  ) -> Occupancy:
        """Right for every time up to the graphs' cut: a graph holds every state whose
        decision can come by its cut, and a robot is perceived only in its states' cells
        (a final or frozen state until forever). With `until` (a later cut), right up to
        that: after each state that may decide after the graphs' cut a robot may also be
        in every cell of its route tree it can reach by moves by then (`_tail`), and what
        is sure holds up to the graphs' cut only."""
        where, sure = {}, {}
        for r in f.robots:
            g = graphs[r.id]
            pad_in = perception_pads(f, r)[0]
            raw: dict[int, list[tuple[int, int]]] = {}
            moved_in = _moves_in(f, r, g)
            for x, (_lo, hi, since) in g.span.items():
                # from the half event of the move in to that of the move out this state's
                # steps make (a step that stays: the next state's piece goes on), not the
                # longest crossing's and the worst turn's
                bases = moved_in.get(x)
                start = since - (pad_in if bases is None else (bases[1] + f.jitter) // 2)
                end = INF if not g.out[x] else max(hi + _leave(f, r, x, kind)
                                                   for kind, _y, _b in g.out[x])
                raw.setdefault(f.cell(x.g), []).append((start, end))
            if until is not None and g.cut is not None:
                _tail(f, r, g, until, raw)
            where[r.id] = {c: _merge(iv) for c, iv in raw.items()}
            sure[r.id] = _sure(f, r, g, moved_in, None if until is None else g.cut or 0)
        return cls(where, sure)

    def blocks(self, f: FleetFacts, r: RobotFacts, x: Local, lane: list[int], lo: int,
               hi: int) -> bool:
        """A decision of r in state x at a time in [lo, hi] surely reads a scan that saw
        another robot in its lane: that robot is surely perceived in a lane cell during
        every scan the decision can read, and the cell is visible from r's own cell and
        heading then. r's own pose at those scans is x's when x waits (its decision is at
        its scan, after the arrival), starts, or arrived at least a scan period after the
        half event of its move in (`pose_settled`)."""
        if not self.sure or not (x.mode in (INIT, WAITING) or (
                x.mode == READY and pose_settled(f, r))):
            return False
        first, last = scans_read(f, r, x.mode, lo, hi)
        cx, cy = f.rx[x.g], f.ry[x.g]
        vis = f.vis[x.head]
        cells = [c for c in lane if (c % f.width - cx, c // f.width - cy) in vis]
        for other, sure in self.sure.items():
            if other == r.id:
                continue
            for c in cells:
                for a, b in sure.get(c, ()):
                    if a <= first and last < b:
                        return True
        return False

    def gate(self, f: FleetFacts, r: RobotFacts, g: int, lane: list[int], lo: int, hi: int,
             mode: int | None = None) -> tuple[bool, bool]:
        """(the lane may be recorded blocked, the cell behind may be recorded occupied)
        for decisions of r at position g in [lo, hi] (in `mode`: see `scans_read`)."""
        first, last = scans_read(f, r, mode, lo, hi)
        return (self.seen(r.id, lane, first, last),
                g == 0 or self.seen(r.id, [f.cell(g - 1)], first, last))

    def seen(self, rid: str, cells: Iterable[int], lo: int, hi: int) -> bool:
        """Some robot other than rid can be perceived in one of `cells` during [lo, hi]."""
        for other, where in self.where.items():
            if other == rid:
                continue
            for c in cells:
                for a, b in where.get(c, ()):
                    if a <= hi and lo <= b:
                        return True
        return False


INF = 10**12


def _base(f: FleetFacts, r: RobotFacts, x: Local, kind: int) -> int:
    """The table crossing time of the move (MOVE) or back step (BACK) from x."""
    return r.cross[(f.rdir[x.g] if kind == MOVE else f.rdir[x.g - 1]) % 2]


def _turn(f: FleetFacts, r: RobotFacts, x: Local, kind: int) -> int:
    return r.turn[rotation(x.head, f.rdir[x.g])] if kind == MOVE else 0


def _leave(f: FleetFacts, r: RobotFacts, x: Local, kind: int) -> int:
    """At most how long after its decision a step of `kind` from x ends x's piece of
    the perceived cell: a move's turn and half its longest crossing, else at once (the
    next state's piece goes on)."""
    if kind in (MOVE, BACK):
        return _turn(f, r, x, kind) + (_base(f, r, x, kind) + f.jitter + 1) // 2 + 1
    return 1


def _moves_in(f: FleetFacts, r: RobotFacts, g: Graph) -> dict[Local, tuple[int, int]]:
    """Per state entered only by moves (forward or back): the least and greatest table
    crossing time of those moves."""
    out: dict[Local, tuple[int, int]] = {}
    stays: set[Local] = set()
    for x in g.order:
        for kind, y, _b in g.out[x]:
            if kind not in (MOVE, BACK):
                stays.add(y)
                continue
            base = _base(f, r, x, kind)
            old = out.get(y)
            out[y] = (base, base) if old is None else (min(old[0], base), max(old[1], base))
    for y in stays:
        out.pop(y, None)
    return out


def scans_read(f: FleetFacts, r: RobotFacts, mode: int | None, lo: int, hi: int
               ) -> tuple[int, int]:
    """The earliest and latest scan a decision of r in [lo, hi] can read (sigma <= T <
    sigma + rate): scan instants when the phase is fixed; from the decision's own
    instant when it decides on a scan (the first decision and every one after a wait)."""
    first = lo if mode in (INIT, WAITING) else lo - f.rate + 1
    if r.phase is None:
        return first, hi
    return (_scan_from(first, r.phase, f.rate),
            _scan_from(hi + 1, r.phase, f.rate) - f.rate)


def pose_settled(f: FleetFacts, r: RobotFacts) -> bool:
    """Every move of r perceives it in its new cell (the half event) at least a scan
    period before the arrival, so a decision on arrival reads a scan made after it."""
    return (min(r.cross) - f.jitter) // 2 >= f.rate - 1


def _sure(f: FleetFacts, r: RobotFacts, g: Graph, moved_in: dict[Local, tuple[int, int]],
          upto: int | None = None) -> dict[int, list[tuple[int, int]]]:
    """When robot r is surely perceived in which cell, up to the graph's cut: in the
    cell of every state that every path of its graph passes (`_unavoidable`) from its
    latest decision there (earlier: the latest half event of the moves into it, from
    `moved_in` = `_moves_in`) to its earliest half event out (forever for a final or
    frozen state: nothing after the cut is asked; with `upto`, to that time only, for a
    later cut). Sound because every run up to the cut is a path of the graph."""
    J = f.jitter
    half_out = (min(r.cross) - J + 1) // 2  # half event - crossing start, at least
    raw: dict[int, list[tuple[int, int]]] = {}
    for x in _unavoidable(g):
        lo, hi, _since = g.span[x]
        bases = moved_in.get(x)
        # the half event in is at most half the shortest crossing before the arrival
        start = -1 if x == g.s0 else hi if bases is None else hi - (bases[0] - J) // 2
        end = INF if not g.out[x] else min(
            lo + _turn(f, r, x, k) + (_base(f, r, x, k) - J + 1) // 2 if k in (MOVE, BACK)
            else lo + half_out for k, _y, _b in g.out[x])
        if upto is not None:
            end = min(end, upto + 1)
        if start < end:
            raw.setdefault(f.cell(x.g), []).append((start, end))
    return {c: _merge(iv) for c, iv in raw.items()}


def _unavoidable(g: Graph) -> list[Local]:
    """The states every path from the start to an end (a state without steps) passes:
    in topological order, a state no path can jump over (every edge pending from the
    states before it leads to it) with no end before it."""
    out = []
    pending: dict[Local, int] = {}  # edges from states already passed, by target
    open_edges = 0
    for x in g.order:
        into = pending.pop(x, 0)
        open_edges -= into
        if open_edges == 0 and (x == g.s0 or into > 0):
            out.append(x)
        if not g.out[x]:
            break  # an end: later states are avoided by the path ending here
        for _k, y, _b in g.out[x]:
            pending[y] = pending.get(y, 0) + 1
            open_edges += 1
    return out


def _anywhere(f: FleetFacts, rid: str, raw: dict[int, list[tuple[int, int]]], start: int
              ) -> None:
    """Robot rid may be perceived anywhere in its route tree from `start` on."""
    for b in f.collision.bodies:
        if b.robot == rid:
            for cx, cy in b.cells:
                raw.setdefault(cy * f.width + cx, []).append((start, INF))


def _tail(f: FleetFacts, r: RobotFacts, g: Graph, until: int,
          raw: dict[int, list[tuple[int, int]]]) -> None:
    """Where robot r may be perceived up to `until` beyond its graph g: from each state
    that may decide after g's cut (a frozen one, or one whose span reaches past the cut,
    as its edges read the scans up to the cut only), in every cell of its route tree
    within as many king moves as it can start by `until` (a move starts no earlier than
    the decision and takes at least the shortest crossing), from that state's earliest
    decision on. Moves go to neighbouring cells, so this holds every run up to `until`."""
    assert g.cut is not None
    step = max(1, min(r.cross) - f.jitter)
    tree = [(cx, cy) for b in f.collision.bodies if b.robot == r.id for cx, cy in b.cells]
    reach: dict[tuple[int, int], int] = {}  # frontier cell -> its earliest decision
    for x in g.order:
        lo, hi, _since = g.span[x]
        if x.mode != FINAL and hi > g.cut and lo <= until:
            key = (f.rx[x.g], f.ry[x.g])
            reach[key] = min(lo, reach.get(key, lo))
    for cx, cy in tree:
        starts = [lo for (fx, fy), lo in reach.items()
                  if max(abs(cx - fx), abs(cy - fy)) <= (until - lo) // step + 1]
        if starts:
            raw.setdefault(cy * f.width + cx, []).append((min(starts), INF))


def _merge(iv: list[tuple[int, int]]) -> list[tuple[int, int]]:
    iv.sort()
    out = [iv[0]]
    for a, b in iv[1:]:
        if a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def explore_fleet(f: FleetFacts, depths: dict[str, int], deadline: float | None = None,
                  rounds: int = 6, cut: int | None = None) -> dict[str, Layers]:
    """Every robot's layers, refined by when the others can be where (time-aware).

    Round 0 is `explore` per robot (a record can block wherever another robot's route
    tree reaches the lane). Each further round re-explores every robot with a position
    blockable at a step only if another robot can be perceived in its lane during the
    scan window of that step's time span (and the cell behind occupied likewise), the
    others' whereabouts taken from the previous round. Every round over-approximates
    every run (by induction on the rounds), so any round is sound; the layers shrink
    monotonically and rounds stop at a fixpoint. With fixed phases and no jitter the
    spans are tight and most positions of a sparse fleet become unblockable: the solver
    then sees almost one run per robot. With `cut`, every state whose earliest decision
    is after it is frozen (`successors`), and a robot's layers end where all its states
    are final or frozen (the depth that covers `cut`)."""
    layers = {r.id: explore(f, r, depths[r.id], deadline=deadline, cut=cut)
              for r in f.robots}
    for _ in range(rounds):
        occ = Occupancy.of_layers(f, layers)
        nxt = {r.id: explore(f, r, depths[r.id], deadline=deadline, occupancy=occ, cut=cut)
               for r in f.robots}
        same = all(nxt[k].states == layers[k].states and nxt[k].gates == layers[k].gates
                   for k in layers)
        layers = nxt
        if same:
            break
    return layers


def depth_to_cover(f: FleetFacts, r: RobotFacts, layers: dict[str, Layers], horizon: int,
                   cap: int, deadline: float | None = None) -> int:
    """The fewest steps after which every state of r's layers (explored further, with the
    others' whereabouts from `layers`) is final or past the horizon: an unrolling that
    deep covers r to the horizon (`cap` if none up to it). Sound, as the layers
    over-approximate every run."""
    lay = explore(f, r, cap, deadline=deadline, occupancy=Occupancy.of_layers(f, layers),
                  horizon=horizon)
    return len(lay.states) - 1


def explore(f: FleetFacts, r: RobotFacts, depth: int, graph: bool = False,
            deadline: float | None = None, occupancy: Occupancy | None = None,
            horizon: int | None = None, cut: int | None = None) -> Layers:
    """Layers 0..depth; with `graph`, also whether the whole control graph is acyclic and
    its longest path (a DFS over every state: seconds on the thesis route trees). With
    `occupancy`, a record can block (the cell behind be occupied) at a step only when
    another robot can be perceived there during that step's scan window. With `horizon`,
    exploring stops at the first layer whose every state is final or past it. With `cut`,
    likewise, and a state past it is frozen (it stays; DESIGN-NOTES "Selected states and
    difference logic": sound for everything up to `cut`, and the occupancy after the last
    layer is the whole route tree anyway)."""
    if cut is not None:
        horizon = cut if horizon is None else min(horizon, cut)
    s0 = Local(INIT, r.start_g, r.start_g, r.head0)
    others = others_cells(f, r)
    layers: list[set[Local]] = [{s0}]
    spans: list[dict[Local, tuple[int, int, int]]] = [_span0(f, r, layers[0])]
    gates: list[dict[int, tuple[bool, bool]]] = []
    for _ in range(depth + 1):
        if deadline is not None and time.monotonic() > deadline:
            raise OutOfTime
        gate: dict[int, tuple[bool, bool]] = {}
        if occupancy is not None:
            by_g: dict[int, tuple[int, int]] = {}
            for x, (lo, hi, _since) in spans[-1].items():
                old = by_g.get(x.g)
                by_g[x.g] = (lo, hi) if old is None else (min(old[0], lo), max(old[1], hi))
            for g, (lo, hi) in by_g.items():
                gate[g] = occupancy.gate(f, r, g, lane_cells(f, r, g), lo, hi)
        gates.append(gate)
        if len(layers) > depth or (horizon is not None and all(
                x.mode == FINAL or lo > horizon for x, (lo, _h, _s) in spans[-1].items())):
            break
        span = _span_step(f, r, spans[-1], others, gate, cut)
        layers.append(set(span))
        spans.append(span)
    acyclic, longest = _longest(f, r, s0, others, deadline) if graph else (True, -1)
    times: list[tuple[int, int]] = []
    for sp in spans:
        times.append((min(v[0] for v in sp.values()), max(v[1] for v in sp.values()))
                     if sp else times[-1])
    return Layers(layers, acyclic, longest, others, times, spans,
                  gates if occupancy is not None else [], cut)


def _span0(f: FleetFacts, r: RobotFacts, layer: set[Local]
           ) -> dict[Local, tuple[int, int, int]]:
    """The spans of layer 0: the first scan (phase 0 .. rate-1, or the fixed phase)."""
    lo0, hi0 = (r.phase, r.phase) if r.phase is not None else (
        0, (f.phase_choices - 1) * f.phase_step)
    return {s: (lo0, hi0, 0) for s in layer}


def _span_step(f: FleetFacts, r: RobotFacts, span: dict[Local, tuple[int, int, int]],
               others: frozenset[int], gate: dict[int, tuple[bool, bool]],
               cut: int | None = None) -> dict[Local, tuple[int, int, int]]:
    """Earliest and latest time of the next decision step, per state of the next layer,
    and the earliest time the robot can have arrived at that state's cell (it stands
    there since).

    A move takes its turn plus its crossing +- jitter (plus up to a scan period in
    scan_first mode), a wait up to a period, every other step no time. The bounds tighten
    the solver's search (each step's scan index lies in a known range) and let the
    no_collision encoding skip the pairs of steps that cannot meet in time; they are
    implied by the step semantics, never assumed. With a fixed phase the scan instants
    are known, so a wait (and a scan-first step) ends at the next one exactly; with no
    jitter as well, a state's span is exact per path, so pruning by them is sharp.
    """
    nxt: dict[Local, tuple[int, int, int]] = {}
    for s, (lo, hi, since) in span.items():
        frozen = cut is not None and lo > cut
        for kind, t, _b in successors(f, r, s, others, gate.get(s.g, (True, True)), frozen):
            cand = step_span(f, r, s, kind, lo, hi, since)
            old = nxt.get(t)
            nxt[t] = cand if old is None else (min(old[0], cand[0]), max(old[1], cand[1]),
                                               min(old[2], cand[2]))
    return nxt


def step_span(f: FleetFacts, r: RobotFacts, s: Local, kind: int, lo: int, hi: int,
               since: int) -> tuple[int, int, int]:
    """The span of the state a step of `kind` from s (span lo, hi, since) leads to
    (with lo = hi = 0: the least and most time the step takes)."""
    rate, jit, ph = f.rate, f.jitter, r.phase
    if kind == MOVE:
        took = _turn(f, r, s, kind) + _base(f, r, s, kind)
        dlo, dhi = took - jit, took + jit
        if f.scan_first:  # the next decision at the first scan from the arrival on
            if ph is not None:
                return (_scan_from(lo + dlo, ph, rate), _scan_from(hi + dhi, ph, rate),
                        lo + dlo)
            dhi += rate - 1
    elif kind == BACK:
        cross = _base(f, r, s, kind)
        dlo, dhi = cross - jit, cross + jit
    elif kind == WAIT or (kind == REPLAN and f.scan_first):
        # the next decision at the scan after the one read (sigma <= T < sigma + rate)
        if ph is not None:
            return _scan_from(lo + 1, ph, rate), _scan_from(hi + 1, ph, rate), since
        dlo, dhi = (rate, rate) if s.mode == WAITING else (1, rate)
    else:
        dlo, dhi = 0, 0
    # a move's arrival is at least lo + dlo (scan_first only delays the step)
    return (lo + dlo, hi + dhi, lo + dlo if kind in (MOVE, BACK) else since)


def _scan_from(t: int, phase: int, rate: int) -> int:
    """The first scan instant at or after t (scans at phase + k * rate, k >= 0)."""
    return phase + max(0, -(-(t - phase) // rate)) * rate


def _longest(f: FleetFacts, r: RobotFacts, s0: Local, others: frozenset[int],
             deadline: float | None) -> tuple[bool, int]:
    """Longest path (in steps) from s0 to a final state; (False, 0) if a cycle exists."""
    memo: dict[Local, int] = {}
    on_path: set[Local] = set()
    stack: list[tuple[Local, Iterator[tuple[int, Local, int]]]] = []

    def succ(s: Local) -> Iterator[tuple[int, Local, int]]:
        return iter([] if s.mode == FINAL else list(successors(f, r, s, others)))

    stack.append((s0, succ(s0)))
    on_path.add(s0)
    best: dict[Local, int] = {s0: 0}
    steps = 0
    while stack:
        steps += 1
        if deadline is not None and steps % 4096 == 0 and time.monotonic() > deadline:
            raise OutOfTime
        s, it = stack[-1]
        step = next(it, None)
        if step is None:
            stack.pop()
            on_path.discard(s)
            memo[s] = best[s]
            if stack:
                parent = stack[-1][0]
                best[parent] = max(best[parent], memo[s] + 1)
            continue
        t = step[1]
        if t in on_path:
            return False, 0
        if t in memo:
            best[s] = max(best[s], memo[t] + 1)
            continue
        on_path.add(t)
        best[t] = 0
        stack.append((t, succ(t)))
    return True, memo[s0]


# -- the timed control graph (each state once, not once per step) ------------------------
def rank(x: Local) -> tuple[int, int, int, int]:
    """A key that every step of the controller increases (`successors`): a move advances
    the route position, a wait the wait count, a recover enters BACKING, a back step the
    back count, a replan the replan count, DONE and STUCK are final. Exploring states in
    this order meets every predecessor of a state before the state itself, so each
    state's time span is complete when it is expanded; `explore_graph` checks the key
    grows on every edge (which also proves the graph acyclic)."""
    if x.mode == FINAL:
        return (x.replans, 2, 0, 0)
    if x.mode == BACKING:
        return (x.replans, 1, x.backed, 0)
    return (x.replans, 0, x.g, x.waits if x.mode == WAITING else -1)


@dataclass
class Graph:
    """One robot's control graph up to `cut`: every state some run can reach, each once.

    `span[x]` = (earliest, latest decision time, earliest arrival at its cell) over every
    path to x; `out[x]` its steps (kind, next state, choice), empty for a final state and
    for a frozen one (earliest decision after `cut`: it stays, as in `successors`);
    `order` is topological (by `rank`). Where the step layers (`explore`) hold a state
    once per step index it can occur at, the graph holds it once: measured on
    thesis-nonworking-noisy cut at 5 s, 2,413 states against 61,463 (state, step)
    pairs."""

    span: dict[Local, tuple[int, int, int]]
    out: dict[Local, list[tuple[int, Local, int]]]
    order: list[Local]
    cut: int | None
    s0: Local

    def longest(self) -> int:
        """Decisions on the longest path from the start (the depth it stands for)."""
        best = {x: 0 for x in self.order}
        for x in self.order:  # topological
            for _k, y, _b in self.out[x]:
                best[y] = max(best[y], best[x] + 1)
        return max(best.values())


class TooWide(Exception):
    """A timed graph grew past its state limit."""


def explore_graph(f: FleetFacts, r: RobotFacts, occupancy: Occupancy | None = None,
                  cut: int | None = None, deadline: float | None = None,
                  limit: int | None = None) -> Graph:
    """The timed control graph of robot r: states expanded in `rank` order, each with
    its complete time span (`step_span`); with `occupancy`, a record can block (the
    cell behind be occupied) only when another robot can be perceived there during the
    state's scan window (as `explore` does per layer)."""
    s0 = Local(INIT, r.start_g, r.start_g, r.head0)
    others = others_cells(f, r)
    span = {s0: _span0(f, r, {s0})[s0]}
    out: dict[Local, list[tuple[int, Local, int]]] = {}
    order: list[Local] = []
    heap = [(rank(s0), s0)]
    lanes: dict[int, list[int]] = {}
    n = 0
    while heap:
        n += 1
        if deadline is not None and n % 2048 == 0 and time.monotonic() > deadline:
            raise OutOfTime
        key, x = heapq.heappop(heap)
        order.append(x)
        if limit is not None and len(order) > limit:
            raise TooWide(f"robot {r.id}: more than {limit} states up to {cut} ms")
        lo, hi, since = span[x]
        gate, sure = (True, True), False
        if occupancy is not None and x.mode in (INIT, READY, WAITING, BACKING):
            lane = lanes.get(x.g)
            if lane is None:
                lane = lanes[x.g] = lane_cells(f, r, x.g)
            # a decision after the cut may take any edge (the encoding does not read its
            # record), so only the scans up to the cut matter here
            gate = occupancy.gate(f, r, x.g, lane, lo, hi if cut is None else min(hi, cut),
                                  x.mode)
            sure = (cut is None or hi <= cut) and gate[0] and occupancy.blocks(
                f, r, x, lane, lo, hi)
        frozen = cut is not None and lo > cut
        steps = []
        if x.mode != FINAL and not frozen:
            for kind, y, b in successors(f, r, x, others, gate, sure=sure):
                if rank(y) <= key:
                    raise ValueError(f"robot {r.id}: a {KIND_NAMES[kind]} step does not "
                                     "advance the controller (the graph may have a cycle)")
                steps.append((kind, y, b))
                cand = step_span(f, r, x, kind, lo, hi, since)
                old = span.get(y)
                if old is None:
                    span[y] = cand
                    heapq.heappush(heap, (rank(y), y))
                else:
                    span[y] = (min(old[0], cand[0]), max(old[1], cand[1]),
                               min(old[2], cand[2]))
        out[x] = steps
    return Graph(span, out, order, cut, s0)


def explore_graphs(f: FleetFacts, cut: int | None, deadline: float | None = None,
                   rounds: int = 6, start: dict[str, Graph] | None = None,
                   limit: int | None = None) -> dict[str, Graph]:
    """Every robot's timed graph, refined by when the others can be where: the fleet
    fixpoint of `explore_fleet`, on graphs. Round 0 lets a record block wherever another
    robot's route tree reaches the lane, or, with `start` (the graphs of an earlier,
    smaller cut), wherever those say another robot can be perceived then; each later
    round only where another robot's previous graph can be perceived then. Every round
    over-approximates every run up to `cut`, so any round is sound. Round 0 without
    `start` is the costly one (every gate open: random-32-32-10-n4 at the horizon, 8 s
    for a fixpoint of 237 states), so callers grow the cut in steps (`graphs_up_to`)."""
    occ0 = None if start is None else Occupancy.of_graphs(
        f, start, until=INF if cut is None else cut)
    graphs = {r.id: explore_graph(f, r, occ0, cut, deadline, limit) for r in f.robots}
    best = graphs
    for _ in range(rounds):
        occ = Occupancy.of_graphs(f, graphs)
        nxt = {r.id: explore_graph(f, r, occ, cut, deadline, limit) for r in f.robots}
        same = all(nxt[k].out == graphs[k].out for k in graphs)
        graphs = nxt
        if _size(graphs) < _size(best):
            best = graphs
        if same:
            break
    # every round is sound, and rounds need not shrink: a state frozen in a tighter
    # round stands forever in the occupancy (measured on thesis-follow-noisy at 7.7 s:
    # 6,394 and 8,452 states alternating), so the smallest round is kept
    return best


def _size(graphs: dict[str, Graph]) -> int:
    return sum(len(g.order) for g in graphs.values())


def graphs_up_to(f: FleetFacts, cut: int, step: int, deadline: float | None = None,
                 start: dict[str, Graph] | None = None, limit: int | None = None,
                 size: int | None = None) -> dict[str, Graph]:
    """`explore_graphs` at cut, reached through cuts `step` apart, each fixpoint starting
    from the one before (sound: see `Occupancy.of_graphs`); TooWide past `limit` states of
    one robot in any round. With `size`, the graphs of the first of those cuts at which
    the fleet has more states than that (their `cut` says which)."""
    graphs = start
    c = step if start is None else min(cut, max(g.cut or 0 for g in start.values()) + step)
    while True:
        c = min(c, cut)
        graphs = explore_graphs(f, c, deadline, start=graphs, limit=limit)
        if c >= cut or (size is not None and _size(graphs) > size):
            return graphs
        c += step
