"""Z3 BMC with symbolic time over each robot's timed control graph: one path per robot.

Every robot's controller is an acyclic graph of states (tamodel.engines.local: each step
advances `rank`), so a run of a robot is one path through it and visits each state at
most once. The encoding therefore has one Boolean and one decision time per *state*,
not per (step, state) as the step unrolling (tamodel.engines.timestamps) has: a state
reachable after 3, 4, ... 40 decisions is one node, not 38 (thesis-nonworking-noisy cut
at 5 s: 2,413 nodes against 61,463 step-states; random-32-32-10-n4: 237 nodes against
257,903 constraints). Flow constraints make the taken edges one path from the start
(a visited state takes exactly one of its edges; a visited state other than the start
is entered by exactly one taken edge, which acyclicity makes a single path). The path
ends in a final state or in a frozen one (its earliest decision is after the cut), so
the formula is complete up to the cut: there is no unrolling depth and no coverage
query.

The timing rules are the step unrolling's (DESIGN §8): a decision at T reads the latest
scan sigma <= T < sigma + rate, sigma = phase + k * rate; a move's crossing starts after
its turn and lasts its table time +- jitter; the perceived cell changes at the half
event; a wait ends at the next scan. Each state holds three pieces of the time line in
which its cell, its heading and its standing are what the others see: [PS, PE) the
perceived cell (from the half event of the move in, or the state's decision time, to
the half event of the move out or the next decision), [HS, HE) the heading (a turn
changes it at the crossing start), [T, SE] the standing (to the crossing start, the
next decision, or forever). The pieces of a path partition the time line, so "robot v
is perceived in cell c at sigma" is an Or over v's states in c with
PS <= sigma < PE. Moves are variables per (replan level, kind, from, to), each made at
most once per run (`_move_key`), so no_collision pairs moves, not steps.

Violations first (`PathBmc.check_until`): the graphs are explored up to a cut that
grows from 16 scan periods by half each time; a model of a cut formula is a real run up
to the cut and replays; at the horizon an unsat answer proves the property for it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import z3

from tamodel.collision_windows import crossing_hull, still_collides, still_hull
from tamodel.engines.duration_cells import DurationCells
from tamodel.engines.local import (
    BACK,
    DONE,
    INIT,
    MOVE,
    READY,
    RECOVER,
    REPLAN,
    STUCK,
    WAIT,
    WAITING,
    Graph,
    Local,
    TooWide,
    graphs_up_to,
    lane_cells,
    perception_pads,
    rotation,
    step_span,
)
from tamodel.engines.results import (
    CheckResult,
    OutOfTime,
    PropertyVerdict,
    record_counterexample,
    replay_counterexample,
)
from tamodel.engines.robot_facts import FleetFacts, RobotFacts, robot_facts
from tamodel.engines.timestamps import (
    JITTER_ENUM,
    Formula,
    Hit,
    SolverCalls,
    _around,
    _by_cell,
    _meets,
    livelock_verdict,
    member,
    on_scan,
    prove_free_space,
    seen_cells,
    spurious_hits,
    zmax,
    zmin,
)
from tamodel.engines.z3fast import fast_and, fast_or
from tamodel.model.collision_tables import reach
from tamodel.model.model import Model
from tamodel.trace import Choice

ENGINE = "z3"
BIG = 10**9
Bounds = tuple[int, int, int, int]  # a state's PS low, PE high, standing low, standing high
# beyond this many states of one robot's graph the per-state spans have grown too loose
# (every path's times merged) and the step unrolling's per-step spans win:
# thesis-follow-noisy reaches 19,339 states of r2 by 8.7 s where the step unrolling
# proves it for the horizon in 6 s
MAX_STATES = 10_000
GROW_FROM = 400  # a cut's graphs may grow to this many states, or by half, over the last


@dataclass
class Move:
    """One move of a robot (a forward move or a back step between two route positions, at
    one replan level): made at most once per run, so one set of times serves every state
    it can be made from."""

    key: tuple[int, int, int, int]
    g: int
    g2: int
    base: int  # table crossing time
    taken: z3.BoolRef
    cs: z3.ArithRef  # crossing start
    arr: z3.ArithRef  # arrival
    ht: z3.ArithRef  # half event: the perceived cell changes
    tc: z3.ArithRef  # crossing duration arr - cs (Hit reads it)
    edges: list[z3.BoolRef]
    window: tuple[int, int]  # earliest crossing start, latest arrival


def _move_key(x: Local, kind: int, y: Local) -> tuple[int, int, int, int]:
    """Forward moves leave READY/WAITING states and back steps BACKING ones; a replan
    raises the replan count, so at one replan level a robot makes each move at most once
    (it never returns to a position of its route: it backs off only to replan)."""
    return (x.replans, kind, x.g, y.g)


class RobotPath:
    """One robot's path through its graph: the Booleans, times and pieces of its states."""

    def __init__(self, enc: PathEncoding, r: RobotFacts, graph: Graph) -> None:
        self.enc, self.r, self.graph = enc, r, graph
        f = enc.f
        p = f"{r.id}_"
        self.p = p
        self.free_phase = r.phase is None
        if r.phase is None:
            self.phase: z3.ArithRef = z3.Int(p + "ph")
            enc.add(member(self.phase, range(0, f.phase_choices * f.phase_step, f.phase_step)))
        else:
            self.phase = z3.IntVal(r.phase)
        self.index = {x: i for i, x in enumerate(graph.order)}
        self.vis: dict[Local, z3.BoolRef] = {}
        self.t: dict[Local, z3.ArithRef] = {}
        self.edge: dict[tuple[Local, int, Local, int], z3.BoolRef] = {}
        self.into: dict[Local, list[tuple[Local, int, int]]] = {}
        for x in graph.order:
            i = self.index[x]
            self.vis[x] = z3.BoolVal(True) if x == graph.s0 else z3.Bool(f"{p}v{i}")
            self.t[x] = z3.Int(f"{p}t{i}")
            outs = graph.out[x]
            for j, (kind, y, b) in enumerate(outs):
                self.edge[x, kind, y, b] = self.vis[x] if len(outs) == 1 else z3.Bool(
                    f"{p}e{i}_{j}")
                self.into.setdefault(y, []).append((x, kind, b))
        self.moves: dict[tuple[int, int, int, int], Move] = {}
        self.move_of: dict[Local, Move] = {}
        self.sigma: dict[Local, z3.ArithRef] = {}
        self.pe: dict[Local, z3.ArithRef] = {}
        self.ps: dict[Local, z3.ArithRef] = {}
        self.he: dict[Local, z3.ArithRef] = {}
        self.hs: dict[Local, z3.ArithRef] = {}
        self.se: dict[Local, z3.ArithRef] = {}
        self.ss: dict[Local, z3.ArithRef] = {}

    def out(self, x: Local) -> list[tuple[int, Local, int, z3.BoolRef]]:
        return [(k, y, b, self.edge[x, k, y, b]) for k, y, b in self.graph.out[x]]

    def kinds(self, x: Local, *kinds: int) -> list[z3.BoolRef]:
        return [v for k, _y, _b, v in self.out(x) if k in kinds]

    def terminal(self, x: Local) -> bool:
        return not self.graph.out[x]


class PathEncoding(Formula):
    """The fleet's paths in one solver, up to `cut`, and the property queries over them."""

    def __init__(self, model: Model, f: FleetFacts, graphs: dict[str, Graph], cut: int,
                 deadline: float | None = None, cells: DurationCells | None = None) -> None:
        super().__init__(deadline)
        self.model, self.f, self.cut = model, f, cut
        self.cells = cells or DurationCells(f.jitter)
        self.dl = True
        self.hits: list[Hit] = []
        self._vis = [set(v) for v in f.vis]
        self.robots = [RobotPath(self, r, graphs[r.id]) for r in f.robots]
        for u in self.robots:
            self._flow(u)
            self._timing(u)
        for u in self.robots:
            self._pieces(u)
        # per robot: its states by cell with the static bounds of their pieces, once (the
        # records read them by cell id, no_collision's pairs by cell coordinates)
        self._index: dict[str, dict[int, list[tuple[Local, Bounds]]]] = {}
        self._stands: dict[str, dict[tuple[int, int], list[tuple[Local, Bounds]]]] = {}
        for u in self.robots:
            states = [(x, self._bounds(u, x)) for x in u.graph.order]
            self._index[u.r.id] = _by_cell(states, lambda xb: f.cell(xb[0].g))
            self._stands[u.r.id] = _by_cell(states, lambda xb: (f.rx[xb[0].g], f.ry[xb[0].g]))
        for u in self.robots:
            self._records(u)

    # -- one robot's path ---------------------------------------------------------------------
    def _flow(self, u: RobotPath) -> None:
        """The taken edges form one path from the start state."""
        for x in u.graph.order:
            outs = [v for _k, _y, _b, v in u.out(x)]
            if len(outs) > 1:
                self.add(u.vis[x] == fast_or(*outs), z3.AtMost(*outs, 1))
            ins = [u.edge[w, k, x, b] for w, k, b in u.into.get(x, [])]
            if x != u.graph.s0:
                self.add(u.vis[x] == fast_or(*ins))

    def _timing(self, u: RobotPath) -> None:
        """Decision times, scans, and the times of the moves."""
        f, r = self.f, u.r
        rate = f.rate
        self.add(u.t[u.graph.s0] == u.phase)
        for x in u.graph.order:
            self.tick()
            lo, hi, _since = u.graph.span[x]
            tx = u.t[x]
            self.add(tx >= lo, tx <= hi)
            if u.terminal(x):
                continue
            i = u.index[x]
            sigma = u.sigma[x] = z3.Int(f"{u.p}sg{i}")
            self.add(on_scan(f, u.phase, sigma, lo - rate, hi), sigma <= tx, tx < sigma + rate)
            for kind, y, _b, var in u.out(x):
                ty = u.t[y]
                if kind in (MOVE, BACK):
                    turn = r.turn[rotation(x.head, f.rdir[x.g])] if kind == MOVE else 0
                    m = self._move(u, x, kind, y, turn)
                    m.edges.append(var)
                    self.add(z3.Implies(var, m.cs - tx == turn))
                    if f.scan_first and kind == MOVE:
                        ylo, yhi, _s = u.graph.span[y]
                        self.add(z3.Implies(var, fast_and(
                            on_scan(f, u.phase, ty, ylo, yhi), ty >= m.arr, ty - rate < m.arr)))
                    else:
                        self.add(z3.Implies(var, ty == m.arr))
                elif kind == WAIT or (kind == REPLAN and f.scan_first):
                    self.add(z3.Implies(var, ty == sigma + rate))
                else:
                    self.add(z3.Implies(var, ty == tx))
        for m in u.moves.values():
            self.add(m.taken == fast_or(*m.edges))
            self._durations(u, m)

    def _move(self, u: RobotPath, x: Local, kind: int, y: Local, turn: int) -> Move:
        """The move of x's moving edge (made once per run), its window widened by x's."""
        key = _move_key(x, kind, y)
        f, r = self.f, u.r
        lo, hi, _since = u.graph.span[x]
        m = u.moves.get(key)
        if m is None:
            n = f"{u.p}m{len(u.moves)}"
            cs, arr, ht = z3.Int(n + "cs"), z3.Int(n + "arr"), z3.Int(n + "ht")
            base = r.cross[f.rdir[x.g if kind == MOVE else x.g - 1] % 2]
            m = u.moves[key] = Move(key, x.g, y.g, base, z3.Bool(n), cs, arr, ht, arr - cs,
                                    [], (lo + turn, hi + turn + base + f.jitter))
        else:
            w = (lo + turn, hi + turn + m.base + f.jitter)
            m.window = (min(m.window[0], w[0]), max(m.window[1], w[1]))
        u.move_of[x] = m
        return m

    def _durations(self, u: RobotPath, m: Move) -> None:
        """tc = table time +- jitter and the half event ht = cs + (tc + 1) // 2. With jitter,
        one Boolean per half-crossing value k: ht - cs = k and tc in [2k - 1, 2k] (within
        the jitter range), every atom a difference of two times, so the formula stays in
        difference logic (half as many Booleans as one per duration); beyond
        JITTER_ENUM durations, the half event is one linear constraint."""
        J = self.f.jitter
        half = m.ht - m.cs
        if J == 0:
            self.add(z3.Implies(m.taken, fast_and(m.tc == m.base, half == (m.base + 1) // 2)))
            return
        lo, hi = m.base - J, m.base + J
        if 2 * J + 1 > JITTER_ENUM:
            # measured on thesis-nonworking-noisy (+-50 ms): the linear half event found
            # its collision in 71 s, the 51 Booleans per move did not in 120 s
            self.dl = False
            self.add(z3.Implies(m.taken, fast_and(m.tc >= lo, m.tc <= hi, 2 * half >= m.tc,
                                                  2 * half <= m.tc + 1)))
            return
        ks = range((lo + 1) // 2, (hi + 1) // 2 + 1)
        hs = [z3.Bool(f"{u.p}hv{m.key}_{k}") for k in ks]
        self.add(z3.Implies(m.taken, z3.PbEq([(v, 1) for v in hs], 1)))
        for k, v in zip(ks, hs, strict=True):
            self.add(z3.Implies(fast_and(m.taken, v), fast_and(
                half == k, m.tc >= max(lo, 2 * k - 1), m.tc <= min(hi, 2 * k))))

    def _pieces(self, u: RobotPath) -> None:
        """Per state: the perceived-cell piece [PS, PE), the heading piece [HS, HE) and the
        standing end SE (the standing piece is [T, SE], from the arrival with scan_first).
        Built successors first, as a state whose cell stays ends its pieces with its
        successor's."""
        for x in reversed(u.graph.order):
            tx = u.t[x]
            i = u.index[x]
            ins = u.into.get(x, [])
            moved_in = [(w, k) for w, k, _b in ins if k in (MOVE, BACK)]
            if moved_in:
                ps = u.ps[x] = z3.Int(f"{u.p}ps{i}")
                hs = u.hs[x] = z3.Int(f"{u.p}hs{i}")
                for w, k, b in ins:
                    var = u.edge[w, k, x, b]
                    if k in (MOVE, BACK):
                        m = u.move_of[w]
                        turned = k == MOVE and w.head != x.head
                        self.add(z3.Implies(var, fast_and(ps == m.ht,
                                                          hs == (m.cs if turned else tx))))
                    else:
                        self.add(z3.Implies(var, fast_and(ps == tx, hs == tx)))
            else:
                u.ps[x] = u.hs[x] = tx if x != u.graph.s0 else z3.IntVal(-1)
            u.ss[x] = tx
            if self.f.scan_first and moved_in:
                # a scan-first robot stands in the cell from its arrival, before deciding
                ss = u.ss[x] = z3.Int(f"{u.p}ss{i}")
                for w, k, b in ins:
                    var = u.edge[w, k, x, b]
                    self.add(z3.Implies(var, ss == (u.move_of[w].arr if k in (MOVE, BACK)
                                                    else tx)))
            if u.terminal(x):
                u.pe[x] = u.he[x] = u.se[x] = z3.IntVal(BIG)
                continue
            pe, he, se = (z3.Int(f"{u.p}{n}{i}") for n in ("pe", "he", "se"))
            u.pe[x], u.he[x], u.se[x] = pe, he, se
            for kind, y, _b, var in u.out(x):
                ty = u.t[y]
                if kind in (MOVE, BACK):
                    m = u.move_of[x]
                    turned = kind == MOVE and x.head != y.head
                    self.add(z3.Implies(var, fast_and(pe == m.ht, se == m.cs,
                                                      he == (m.cs if turned else ty))))
                else:
                    # the cell and heading stay: the piece lasts as long as the next
                    # state's (a zero-time recover or replan must not end it at the scan
                    # instant it decides on)
                    self.add(z3.Implies(var, fast_and(pe == u.pe[y], he == u.he[y],
                                                      se == u.se[y])))

    # -- records ------------------------------------------------------------------------------
    def _bounds(self, u: RobotPath, x: Local) -> Bounds:
        """Static bounds (PS low, PE high, standing low, standing high) of x's pieces."""
        f = self.f
        lo, hi, since = u.graph.span[x]
        pad_in, pad = perception_pads(f, u.r)
        end = BIG if u.terminal(x) or any(k in (DONE, STUCK) for k, _y, _b in u.graph.out[x]) \
            else hi + max(pad, f.rate) + 1
        return since - pad_in, end, since if f.scan_first else lo, end

    def _perceived_at(self, v: RobotPath, cells: set[int], sigma: z3.ArithRef, slo: int,
                      shi: int) -> dict[int, z3.BoolRef]:
        """Per cell of `cells`: v is perceived in it at sigma (in [slo, shi])."""
        index = self._index[v.r.id]
        out: dict[int, z3.BoolRef] = {}
        for c in cells:
            terms = [fast_and(v.vis[y], v.ps[y] <= sigma, sigma < v.pe[y])
                     for y, (plo, phi, _slo, _shi) in index.get(c, ())
                     if plo <= shi and phi > slo]
            if terms:
                out[c] = fast_or(*terms)
        return out

    def _recent(self, u: RobotPath, x: Local) -> list[Local]:
        """x and the states before it whose pieces can hold x's scan instant: walking back
        while the least time from the successor's decision to x's is under a period."""
        f = self.f
        best = {x: 0}
        todo = [x]
        out = [x]
        while todo:
            y = todo.pop()
            for w, k, _b in u.into.get(y, []):
                if best[y] >= f.rate:
                    continue
                e = best[y] + max(0, step_span(f, u.r, w, k, 0, 0, 0)[0])
                if w not in best:
                    out.append(w)
                    best[w] = e
                    todo.append(w)
                elif e < best[w]:
                    best[w] = e
                    todo.append(w)
        return out

    def _records(self, u: RobotPath) -> None:
        """A state with more than one outcome takes the one its record picks: a move (back
        step) iff no robot is seen in its lane (the cell behind), as in the step unrolling."""
        f = self.f
        for x in u.graph.order:
            outs = u.out(x)
            if len(outs) < 2:
                continue
            self.tick()
            lo, hi, _s = u.graph.span[x]
            slo, shi = lo - f.rate + 1, hi
            sigma = u.sigma[x]
            ahead = x.mode in (INIT, READY, WAITING)  # else BACKING: the cell behind
            lane = lane_cells(f, u.r, x.g) if ahead else []
            near = set(lane) if ahead else {f.cell(x.g - 1)}
            recs = [self._perceived_at(v, near, sigma, slo, shi) for v in self.robots
                    if v is not u]
            recorded = {c: fast_or(*[rc[c] for rc in recs if c in rc])
                        for c in near if any(c in rc for rc in recs)}
            seen: dict[int, z3.BoolRef] = {}
            if recorded:
                own: dict[int, list[z3.BoolRef]] = {}
                heads: dict[int, list[z3.BoolRef]] = {}
                for w in self._recent(u, x):
                    own.setdefault(f.cell(w.g), []).append(
                        fast_and(u.vis[w], u.ps[w] <= sigma, sigma < u.pe[w]))
                    heads.setdefault(w.head, []).append(
                        fast_and(u.vis[w], u.hs[w] <= sigma, sigma < u.he[w]))
                seen = seen_cells(recorded, {c: fast_or(*ts) for c, ts in own.items()},
                                  {h: fast_or(*ts) for h, ts in heads.items()}, self._vis,
                                  f.width, self.define)
            # a decision after the cut takes any of its edges: its graph was explored
            # with the records up to the cut only (`explore_graph`), and nothing after
            # the cut is asked about
            late = u.t[x] > self.cut if hi > self.cut else z3.BoolVal(False)
            if ahead:
                blocked = fast_or(*[seen[c] for c in lane if c in seen])
                for kind, _y, _b, var in outs:
                    self.add(z3.Implies(var, fast_or(late, blocked if kind in (WAIT, RECOVER)
                                                     else z3.Not(blocked))))
            else:
                c = f.cell(x.g - 1)
                occupied = seen.get(c, z3.BoolVal(False)) if x.g > 0 else z3.BoolVal(False)
                for kind, _y, _b, var in outs:
                    self.add(z3.Implies(var, fast_or(late, z3.Not(occupied) if kind == BACK
                                                     else occupied)))

    # -- properties ---------------------------------------------------------------------------
    def no_stuck(self) -> z3.BoolRef:
        return fast_or(*[fast_and(v, u.t[x] <= self.cut) for u in self.robots
                         for x in u.graph.order for v in u.kinds(x, STUCK)])

    def all_reach(self) -> z3.BoolRef:
        missing = []
        for u in self.robots:
            done = [fast_and(v, u.t[x] <= self.cut) for x in u.graph.order
                    for v in u.kinds(x, DONE)]
            missing.append(z3.Not(fast_or(*done)))
        return fast_or(*missing)

    def in_free_space(self) -> z3.BoolRef:
        f = self.f
        terms: list[z3.BoolRef] = []
        for u in self.robots:
            for x in u.graph.order:
                if f.free[f.cell(x.g)]:
                    continue
                if x == u.graph.s0:
                    terms.append(z3.BoolVal(True))
                for w, k, b in u.into.get(x, []):
                    terms.append(fast_and(u.edge[w, k, x, b], u.t[w] <= self.cut))
        return fast_or(*terms)

    def no_collision(self) -> z3.BoolRef:
        self.hits = []
        terms: list[z3.BoolRef] = []
        col = self.f.collision
        for ia in range(len(self.robots)):
            for ib in range(ia + 1, len(self.robots)):
                d2 = col.distance2[ia][ib]
                assert isinstance(d2, Fraction)
                terms += self._pair(self.robots[ia], self.robots[ib], d2)
        return fast_or(*terms)

    def _in_cell(self, m: Move, cell: tuple[int, int]) -> z3.BoolRef:
        J = self.f.jitter
        if cell[0] <= m.base - J and cell[1] >= m.base + J:
            return z3.BoolVal(True)
        return m.tc == cell[0] if cell[0] == cell[1] else fast_and(m.tc >= cell[0],
                                                                     m.tc <= cell[1])

    def _pair(self, a: RobotPath, b: RobotPath, d2: Fraction) -> list[z3.BoolRef]:
        f, h = self.f, self.cut
        r1, r2 = reach(d2) + 1, reach(d2)
        out: list[z3.BoolRef] = []

        def xy(g: int) -> tuple[int, int]:
            return f.rx[g], f.ry[g]

        (ax, ay), (bx, by) = xy(a.r.start_g), xy(b.r.start_g)
        if still_collides((bx - ax, by - ay), d2):
            return [z3.BoolVal(True)]
        moves_b = _by_cell([m for m in b.moves.values() if m.window[0] <= h],
                           lambda m: xy(m.g))
        for ma in a.moves.values():
            if ma.window[0] > h:
                continue
            pa, pa2 = xy(ma.g), xy(ma.g2)
            uvec = (pa2[0] - pa[0], pa2[1] - pa[1])
            for mb in _around(moves_b, pa, r1):
                if not (ma.window[0] <= mb.window[1] and mb.window[0] <= ma.window[1]):
                    continue
                self.tick()
                pb, pb2 = xy(mb.g), xy(mb.g2)
                e = (pb[0] - pa[0], pb[1] - pa[1])
                vvec = (pb2[0] - pb[0], pb2[1] - pb[1])
                key: tuple[object, ...] = ("cross", uvec, ma.base, vvec, mb.base, e, d2)
                delta = mb.cs - ma.cs
                spans = []
                for ca in self.cells.ranges(key, 0, ma.base):
                    for cb in self.cells.ranges(key, 1, mb.base):
                        w = crossing_hull(uvec, ca[0], ca[1], vvec, cb[0], cb[1], e, d2)
                        if w is not None:
                            spans.append(fast_and(self._in_cell(ma, ca), self._in_cell(mb, cb),
                                                  delta >= w[0], delta <= w[1]))
                if spans:
                    guard = fast_and(ma.taken, mb.taken, ma.cs <= h, mb.cs <= h)
                    out.append(fast_and(guard, fast_or(*spans)))
                    self.hits.append(Hit(key, guard, uvec, vvec, e, d2, (ma, ma.base),
                                         (mb, mb.base), delta))
        for u, v in ((a, b), (b, a)):
            stands = self._stands[v.r.id]
            for mu in u.moves.values():
                if mu.window[0] > h:
                    continue
                pu, pu2 = xy(mu.g), xy(mu.g2)
                uvec = (pu2[0] - pu[0], pu2[1] - pu[1])
                for y, (_plo, _phi, slo, shi) in _around(stands, pu, r2):
                    if not (mu.window[0] <= shi and slo <= mu.window[1]):
                        continue
                    self.tick()
                    pv = xy(y.g)
                    e = (pv[0] - pu[0], pv[1] - pu[1])
                    skey: tuple[object, ...] = ("still", uvec, mu.base, e, d2)
                    wins = []
                    for cu in self.cells.ranges(skey, 0, mu.base):
                        w = still_hull(uvec, cu[0], cu[1], e, d2)
                        if w is not None and w[1] >= 0:
                            wins.append((cu, w))
                    if not wins:
                        continue
                    lo_t = v.ss[y]
                    ends = (v.se[y], mu.arr, z3.IntVal(h))
                    when = fast_and(*[s <= t for s in (lo_t, mu.cs) for t in ends])
                    memo: dict[tuple[str, int], z3.BoolRef] = {}
                    guard = fast_and(mu.taken, v.vis[y], when)
                    out.append(fast_and(guard, fast_or(*[
                        fast_and(self._in_cell(mu, cu), _meets(lo_t, mu.cs, ends, wlo, whi,
                                                               memo))
                        for cu, (wlo, whi) in wins])))
                    c0 = zmax(lo_t, mu.cs) - mu.cs
                    c1 = zmin(zmin(v.se[y], mu.arr), z3.IntVal(h)) - mu.cs
                    self.hits.append(Hit(skey, guard, uvec, None, e, d2, (mu, mu.base), None,
                                         None, (c0, c1)))
        return out

    def spurious(self, m: z3.ModelRef) -> list[tuple[Hit, tuple[int, ...]]]:
        return spurious_hits(self.hits, self.cells, m)


class PathBmc(SolverCalls):
    """`--engine z3` on acyclic control graphs: violations up to doubling cuts, then the
    horizon (complete)."""

    def __init__(self, model: Model, properties: Sequence[str], horizon: int | None = None,
                 progress: Callable[[str], None] | None = None,
                 max_states: int = MAX_STATES) -> None:
        self.model = model
        self.props = list(properties)
        self.horizon = model.horizon if horizon is None else horizon
        self.progress = progress or (lambda _m: None)
        self.facts = robot_facts(model)
        self.calls = 0
        self.solver_s = 0.0
        self.cells = DurationCells(self.facts.jitter)
        self.dl = False
        self.max_states = max_states

    def check_until(self, bound: int | None = None, timeout: float | None = None) -> CheckResult:
        """Verdicts up to the horizon; `bound` is ignored (a path has no depth: the
        dispatcher sends depth-bounded checks to the step unrolling)."""
        t0 = time.monotonic()
        deadline = t0 + timeout if timeout else None
        verdicts: dict[str, PropertyVerdict] = {}
        open_props = [p for p in self.props if p != "no_livelock"]
        prove_free_space(self.facts, verdicts, open_props)
        stopped = ""
        if "no_livelock" in self.props:
            try:
                verdicts["no_livelock"] = livelock_verdict(self.facts, deadline)
            except OutOfTime:
                stopped = "timeout"
                open_props = []
        # graphs grown in steps of a few scan periods: each fixpoint starts from the last
        # (`graphs_up_to`), whose round 0 then opens the gates of one step only
        step = max(1, min(self.horizon // 16, 4 * self.facts.rate))
        # the first cut a few scan periods in, then growing by half: a formula's solving
        # time grows fast with its cut (thesis-working-noisy: 2,933 states at 7.3 s, its
        # no_collision query unknown after 80 s), and collisions come early (2.4 s and
        # 3.9 s into the noisy thesis runs)
        # and by half in states at most: a congested fleet's graphs can grow tenfold in a
        # few seconds of its time (warehouse-10 from 11.3 to 17 s: 294 to 1,523 states,
        # a no_collision query unknown after 85 s, where the collision is at 15.1 s)
        cut = 16 * self.facts.rate
        graphs: dict[str, Graph] | None = None
        stats: dict[str, object] = {}
        covered = False
        checked = 0  # the last cut whose every query was answered
        size = 0
        built = 0.0  # seconds the last cut's formula took to build
        while open_props:
            if deadline is not None and 2 * built > deadline - time.monotonic():
                # the next cut's formula is bigger (measured: 2-3.5x the time a cut on
                # thesis-working-noisy), so it would end after the deadline unsolved
                stopped = "timeout"
                self.progress(f"z3 paths: no time left for a cut after {checked} ms")
                break
            # all_reach is asked at the horizon only: alone, it needs no cut before it
            alone = open_props == ["all_reach"]
            cut = self.horizon if alone else min(cut, self.horizon)
            tb = time.monotonic()
            try:
                graphs = graphs_up_to(self.facts, cut, step, deadline, graphs,
                                      self.max_states,
                                      size=None if alone else max(GROW_FROM, size * 3 // 2))
                cut = max(g.cut or 0 for g in graphs.values())
                final = cut >= self.horizon
                size = sum(len(g.order) for g in graphs.values())
                enc = PathEncoding(self.model, self.facts, graphs, cut, deadline, self.cells)
                self.dl = enc.dl
                asked = [p for p in open_props if final or p != "all_reach"]
                terms = {p: getattr(enc, p)() for p in asked}
            except OutOfTime:
                stopped = "timeout"
                self.progress(f"z3 paths: the deadline passed while building the formula "
                              f"up to {cut} ms")
                break
            except (TooWide, ValueError) as e:  # ValueError: a step that does not advance
                stopped = "too wide"               # the rank (never seen; see local.rank)
                self.progress(f"z3 paths: {e}: the step unrolling takes over")
                break
            built = time.monotonic() - tb
            nodes = {u.r.id: len(u.graph.order) for u in enc.robots}
            stats = {"cut": cut, "nodes": nodes, "constraints": len(enc.constraints),
                     "build_s": round(built, 2)}
            self.progress(f"z3 paths: up to {cut} ms, {size} states, "
                          f"{len(enc.constraints)} constraints built in {built:.1f} s")
            starved = []
            # no_stuck before all_reach (a stuck run answers both), no_collision last
            for k, p in enumerate(sorted(asked, key=lambda q: (q == "no_collision",
                                                               q == "all_reach"))):
                if p not in open_props:
                    continue
                tq = time.monotonic()
                share = None if deadline is None else tq + (deadline - tq) / (len(asked) - k)
                r, solver = self._solve(enc, p, terms[p], share)
                self.progress(f"  {p}: {r} in {time.monotonic() - tq:.2f} s")
                if r is None:
                    starved.append(p)
                elif r == z3.sat:
                    # its run, gone on to the horizon, may answer others (a stuck
                    # robot is never DONE: all_reach at once, not at the horizon cut)
                    record_counterexample(self.model,
                                          self._counterexample(enc, solver.model(), p),
                                          verdicts, open_props, self.horizon, ENGINE,
                                          deadline)
            if starved:
                stopped = "timeout"
                break
            checked = cut
            if final:
                covered = True
                break
            cut = max(cut + step, cut * 3 // 2)
        # the depth a path stands for: the most decisions any robot's graph allows
        depth = max((g.longest() for g in graphs.values()), default=0) if graphs else 0
        for name in self.props:
            if name in verdicts:
                continue
            if covered and name in open_props:
                verdicts[name] = PropertyVerdict(
                    name, "holds", None, "horizon", detail=f"proved for the horizon "
                    f"{self.horizon} ms: every robot's whole timed control graph up to it "
                    f"(paths of up to {depth} decisions)")
            else:
                verdicts[name] = PropertyVerdict(
                    name, "unknown", None, "depth", detail=f"{stopped or 'stopped'} with "
                    f"runs up to {checked} ms checked")
        stats["duration_cuts"] = self.cells.refinements
        return CheckResult({p: verdicts[p] for p in self.props}, depth, self.horizon, covered,
                           ENGINE, self.calls, self.solver_s, time.monotonic() - t0, stopped,
                           stats)

    def _solve(self, enc: PathEncoding, name: str, term: z3.BoolRef, deadline: float | None
               ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        if name != "no_collision":
            return self._check(enc.constraints, term, deadline)
        return self._refined(enc, enc.constraints, term, enc.no_collision, deadline)

    def _counterexample(self, enc: PathEncoding, m: z3.ModelRef, name: str) -> PropertyVerdict:
        """The model's choices along each robot's path, re-run in the interpreter."""
        def val(e: z3.ArithRef) -> int:
            return int(m.eval(e, model_completion=True).as_long())

        f = self.facts
        choices: list[Choice] = []
        steps = 0
        for u in enc.robots:
            if u.free_phase:
                choices.append(Choice(0, u.r.scanner, "phase",
                                      {"ph": val(u.phase) // f.phase_step}))
            x = u.graph.s0
            while not u.terminal(x):
                t = val(u.t[x])
                if t > self.horizon:
                    break
                taken = [(k, y, b) for k, y, b, v in u.out(x)
                         if z3.is_true(m.eval(v, model_completion=True))]
                if len(taken) != 1:
                    break
                kind, y, b = taken[0]
                if f.jitter and kind in (MOVE, BACK):
                    mv = u.move_of[x]
                    choices.append(Choice(t, u.r.controller, "decide-move" if kind == MOVE
                                          else "back-step", {"j": val(mv.tc) - mv.base}))
                if kind == RECOVER:
                    choices.append(Choice(t, u.r.controller, "recover", {"b": b}))
                steps += 1
                x = y
        return replay_counterexample(self.model, name, steps, choices, self.horizon, ENGINE)


__all__ = ["ENGINE", "MAX_STATES", "PathBmc", "PathEncoding"]
