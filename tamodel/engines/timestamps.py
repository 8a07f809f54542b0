"""Z3 BMC with symbolic time: every robot unrolled along its own decisions (DESIGN §8).

There are no global interleaving steps. Robot i is unrolled along its decision steps
s = 0, 1, ... (decide-done, a forward move, a wait, a recover, a back step, a replan,
stuck), each with an integer time t[i][s]; the solver orders the steps of different
robots (Niebert et al. 2002; Alglave, Kroening, Tautschnig 2013). Robot i's scans are
at phase_i + m * rate with one phase variable (not a case split); a move's turn and
crossing take their table times, the crossing plus a jitter variable. A decision reads
the record of the latest scan at or before it (the scan index m is a variable with
phase + m*rate <= t < phase + (m+1)*rate), and the record of robot j is j's perceived
cell at the scan time: the cell after j's last step whose half event is at or before
it — order constraints between the scan time and j's step times. Same-instant order
(arrival > scan > decision) is `<=`/`<` between those times: a half event or a timed
turn end at the scan instant is seen, a turn that ends at the decision instant is not.

Depth and completeness. Each robot's unrolling of K_i steps is valid up to V_i, the
time of its first step not unrolled (infinite once it is DONE or STUCK). A violation is
asked only for a prefix every robot covers (the steps it uses are at or before every
V_j), so a model of the formula restricted to that prefix is a real run: it replays in
the interpreter. Constraints of later steps read garbage but stay satisfiable (every
step has exactly one outcome for every record), so they cut off nothing. When no run
has some V_i <= horizon (one query), every run is covered up to the horizon and a
property without a counterexample *holds for the horizon*; otherwise the robots that
can run out are unrolled deeper, up to the longest path of their control graph
(tamodel.engines.local), which bounds every robot's steps outright.

no_collision: the model's collision windows (DESIGN §7, tamodel.collision_windows) as
linear constraints: two crossings collide iff the difference of their start times lies
in the window of their geometry; a crossing passes a standing robot iff the overlap of
the standing interval with the crossing, in the crossing's clock, meets the still
window. With jitter a geometry's windows are read per duration cell (the exact hull of
the cell's windows, tamodel.engines.duration_cells); a model whose collision lies only
in a hull is re-tested exactly and the cell is cut (`_solve`). no_livelock needs no
solver: every robot's control graph is acyclic, so every run ends with every robot
DONE or STUCK (proved, not bounded).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import z3

from tamodel.collision_windows import (
    DIRECTIONS,
    crossing_hull,
    still_collides,
    still_hull,
)
from tamodel.engines.duration_cells import DurationCells
from tamodel.engines.local import (
    BACK,
    BACKING,
    DONE,
    FINAL,
    IDLE,
    INIT,
    MOVE,
    READY,
    RECOVER,
    REPLAN,
    STUCK,
    WAIT,
    WAITING,
    Layers,
    Local,
    depth_to_cover,
    explore,
    explore_fleet,
    rotation,
)
from tamodel.engines.results import (
    CheckResult,
    OutOfTime,
    PropertyVerdict,
    replay_counterexample,
)
from tamodel.engines.robot_facts import FleetFacts, RobotFacts, robot_facts
from tamodel.engines.z3fast import fast_and, fast_or
from tamodel.model.collision_tables import reach
from tamodel.model.model import Model
from tamodel.trace import Choice

ENGINE = "z3"
SUPPORTED = ("no_collision", "in_free_space", "all_reach", "no_stuck", "no_livelock")


def lookup(x: z3.ArithRef, domain: Iterable[int], f: Callable[[int], int],
           default: int = 0) -> z3.ArithRef:
    """f(x) for x in `domain` as an ite chain, folded in Python (one branch per value)."""
    by_value: dict[int, list[int]] = {}
    for c in sorted(set(domain)):
        by_value.setdefault(f(c), []).append(c)
    if not by_value:
        return z3.IntVal(default)
    items = sorted(by_value.items(), key=lambda kv: -len(kv[1]))
    out: z3.ArithRef = z3.IntVal(items[0][0])
    for value, cs in items[1:]:
        out = z3.If(fast_or(*[x == c for c in cs]), z3.IntVal(value), out)
    return out


def member(x: z3.ArithRef, values: Iterable[int]) -> z3.BoolRef:
    vs = sorted(set(values))
    if not vs:
        return z3.BoolVal(False)
    if vs == list(range(vs[0], vs[-1] + 1)):
        return fast_and(x >= vs[0], x <= vs[-1])
    return fast_or(*[x == v for v in vs])


def zmax(a: z3.ArithRef, b: z3.ArithRef) -> z3.ArithRef:
    return z3.If(a >= b, a, b)


def zmin(a: z3.ArithRef, b: z3.ArithRef) -> z3.ArithRef:
    return z3.If(a <= b, a, b)


@dataclass
class Step:
    """The solver variables of one decision step of one robot (state before it, outcome)."""

    mode: z3.ArithRef
    g: z3.ArithRef
    rb: z3.ArithRef
    head: z3.ArithRef
    waits: z3.ArithRef
    replans: z3.ArithRef
    bg: z3.ArithRef
    back: z3.ArithRef
    backed: z3.ArithRef
    t: z3.ArithRef
    x: z3.ArithRef  # the cell of g (perceived cell after the previous step)
    y: z3.ArithRef
    kind: dict[int, z3.BoolRef] = field(default_factory=dict)
    moving: z3.BoolRef | None = None  # a forward or back move
    jit: z3.ArithRef | None = None
    bsel: z3.ArithRef | None = None
    tt: z3.ArithRef | None = None
    tc: z3.ArithRef | None = None
    cs: z3.ArithRef | None = None  # crossing start
    arr: z3.ArithRef | None = None
    ht: z3.ArithRef | None = None  # when the perceived cell becomes the next step's cell
    he: z3.ArithRef | None = None  # 2*time of the heading change (+1: after the scan)
    sa: z3.ArithRef | None = None  # standing at g since
    sb: z3.ArithRef | None = None  # standing at g until (crossing start, next step, forever)


class RobotUnrolling:
    """One robot's K steps: state variables, outcomes and times."""

    def __init__(self, enc: Encoding, r: RobotFacts, layers: Layers, depth: int) -> None:
        self.r = r
        self.layers = layers
        self.depth = depth
        p = f"{r.id}_"
        self.p = p
        f = enc.f
        if r.phase is None:
            self.ph: z3.ArithRef | None = z3.Int(p + "ph")
            enc.add(self.ph >= 0, self.ph < f.phase_choices)
            self.phase: z3.ArithRef = self.ph * f.phase_step
        else:
            self.ph = None
            self.phase = z3.IntVal(r.phase)
        self.steps: list[Step] = []
        for s in range(depth + 1):
            names = ("mode", "g", "rb", "head", "waits", "replans", "bg", "back", "backed", "t",
                     "x", "y")
            self.steps.append(Step(*[z3.Int(f"{p}{n}{s}") for n in names]))

    def domain(self, s: int) -> set[Local]:
        return self.layers.states[min(s, len(self.layers.states) - 1)]

    def valid(self) -> z3.ArithRef:
        """V: the time of the first step not unrolled (horizon + 1 once the robot is final)."""
        last = self.steps[self.depth]
        return z3.If(last.mode == FINAL, z3.IntVal(10**9), last.t)


class Encoding:
    """The whole fleet's unrolling in one solver, and the property queries over it."""

    def __init__(self, model: Model, f: FleetFacts, layers: dict[str, Layers],
                 depths: dict[str, int], horizon: int, deadline: float | None = None,
                 cells: DurationCells | None = None) -> None:
        self.model = model
        self.deadline = deadline
        self.cells = cells or DurationCells(f.jitter)
        self.hits: list[Hit] = []
        self.f = f
        self.horizon = horizon
        self.constraints: list[z3.BoolRef] = []
        self.robots = [RobotUnrolling(self, r, layers[r.id], depths[r.id]) for r in f.robots]
        self.big = horizon + 1
        self._vis_cache: dict[tuple[int], list[dict[int, tuple[int, int] | list[int]]]] = {}
        self._window_cache: dict[tuple[int, int], dict[tuple[int, int], tuple[int, int]]] = {}
        self._stand_cache: dict[tuple[int, int], dict[int, tuple[int, int, int, int]]] = {}
        self._cells_cache: dict[int, list[set[int]]] = {}
        for u in self.robots:
            self._cells(u)
        for u in self.robots:
            self._timing(u)
        for u in self.robots:
            self._decisions(u)
        self.min_valid = z3.Int("min_valid")
        for u in self.robots:
            self.add(self.min_valid <= u.valid())

    def tick(self) -> None:
        """Building the formula is work too: stop at the deadline (jitter makes it big)."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise OutOfTime

    def add(self, *cs: z3.BoolRef | bool) -> None:
        self.constraints.extend(z3.BoolVal(c) if isinstance(c, bool) else c for c in cs)

    # -- per robot ----------------------------------------------------------------------
    def _cells(self, u: RobotUnrolling) -> None:
        f = self.f
        first = u.steps[0]
        self.add(first.mode == INIT, first.g == u.r.start_g, first.rb == u.r.start_g,
                 first.head == u.r.head0, first.waits == 0, first.replans == 0, first.bg == 0,
                 first.back == 0, first.backed == 0, first.t == u.phase)
        for s, st in enumerate(u.steps):
            dom = u.domain(s)
            gs = {x.g for x in dom}
            # each component within what the control graph allows at this step
            for var, comp in ((st.mode, "mode"), (st.g, "g"), (st.rb, "rb"), (st.head, "head"),
                              (st.replans, "replans")):
                self.add(member(var, {getattr(x, comp) for x in dom}))
            if s > 0:
                self.add(st.t >= u.steps[s - 1].t)
            lo, hi = u.layers.times[min(s, len(u.layers.times) - 1)]
            self.add(st.t >= lo, st.t <= hi)
            # the same bounds per route position: implied, but they let the solver refute
            # a far-fetched timing from g alone (measured 3-6x faster on the congested
            # no_collision queries, where per-(g, mode, waits) bounds were slower)
            by_g: dict[int, tuple[int, int]] = {}
            for x, (xlo, xhi, _since) in u.layers.spans[min(s, len(u.layers.spans) - 1)].items():
                old = by_g.get(x.g)
                by_g[x.g] = (xlo, xhi) if old is None else (min(old[0], xlo), max(old[1], xhi))
            if len(by_g) > 1:
                for g, (glo, ghi) in sorted(by_g.items()):
                    if glo > lo or ghi < hi:
                        self.add(z3.Implies(st.g == g, fast_and(st.t >= glo, st.t <= ghi)))
            self.add(st.x == lookup(st.g, gs, lambda g: f.rx[g]),
                     st.y == lookup(st.g, gs, lambda g: f.ry[g]))

    def _timing(self, u: RobotUnrolling) -> None:
        """Outcome-independent timing variables of each step (kinds come later)."""
        f, r, p = self.f, u.r, u.p
        for s in range(u.depth):
            st, nx = u.steps[s], u.steps[s + 1]
            dom = u.domain(s)
            kinds = {k for x in dom for k, _t, _b in u.layers.successors(f, r, x, s)}
            for k in (DONE, MOVE, WAIT, RECOVER, BACK, REPLAN, STUCK, IDLE):
                st.kind[k] = z3.Bool(f"{p}k{k}_{s}") if k in kinds else z3.BoolVal(False)
            self.add(z3.PbEq([(st.kind[k], 1) for k in kinds], 1) if len(kinds) > 1
                     else st.kind[next(iter(kinds))])
            st.moving = fast_or(st.kind[MOVE], st.kind[BACK])
            if MOVE in kinds or BACK in kinds:
                st.jit = z3.Int(f"{p}j{s}")
                self.add(st.jit >= -f.jitter, st.jit <= f.jitter)
                gh = {(x.g, x.head) for x in dom if x.mode in (INIT, READY, WAITING)}
                gb = {x.g for x in dom if x.mode == BACKING and x.g > 0}
                # (g, head) as one key: g * 8 + head
                turn = {g * 8 + h: r.turn[rotation(h, f.rdir[g])] for g, h in gh}
                tt_fwd = lookup(st.g * 8 + st.head, turn, turn.__getitem__)
                base_fwd = lookup(st.g, {g for g, _ in gh}, lambda g: r.cross[f.rdir[g] % 2])
                base_back = lookup(st.g, gb, lambda g: r.cross[f.rdir[g - 1] % 2])
                st.tt = z3.If(st.kind[MOVE], tt_fwd, z3.IntVal(0))
                st.tc = z3.If(st.kind[MOVE], base_fwd, base_back) + st.jit
                st.cs = st.t + st.tt
                st.arr = st.cs + st.tc
                st.ht = z3.If(st.moving, st.cs + (st.tc + 1) / 2, st.t)
                st.he = z3.If(st.kind[MOVE], 2 * st.cs + z3.If(st.tt == 0, 1, -1), 2 * st.t + 1)
            else:
                st.ht = st.t
                st.he = 2 * st.t + 1
            if RECOVER in kinds:
                st.bsel = z3.Int(f"{p}b{s}")
                self.add(st.bsel >= 0, st.bsel < len(f.backoff))
            # standing intervals (no_collision)
            if s == 0:
                st.sa = z3.IntVal(0)
            else:
                prev = u.steps[s - 1]
                assert prev.sa is not None
                st.sa = prev.sa if prev.arr is None else z3.If(prev.moving, prev.arr, prev.sa)
            final = fast_or(st.kind[DONE], st.kind[STUCK], st.kind[IDLE])
            if st.cs is not None:
                st.sb = z3.If(st.moving, st.cs, z3.If(final, self.big, nx.t))
            else:
                st.sb = z3.If(final, self.big, nx.t)
        last = u.steps[u.depth]
        before = u.steps[u.depth - 1] if u.depth > 0 else None
        if before is None:
            last.sa = z3.IntVal(0)
        elif before.arr is not None:
            last.sa = z3.If(before.moving, before.arr, before.sa)
        else:
            last.sa = before.sa

    def _scan(self, u: RobotUnrolling, s: int) -> z3.ArithRef:
        """The time of the latest scan of robot u at or before step s's time."""
        st = u.steps[s]
        m = z3.Int(f"{u.p}m{s}")
        rate = self.f.rate
        sigma = u.phase + m * rate
        lo, hi = u.layers.times[min(s, len(u.layers.times) - 1)]
        self.add(m >= max(0, (lo - rate) // rate), m <= hi // rate + 1,
                 sigma <= st.t, st.t < sigma + rate)
        return sigma

    def _own(self, u: RobotUnrolling, s: int, sigma: z3.ArithRef
             ) -> tuple[z3.ArithRef, z3.ArithRef, z3.ArithRef]:
        """The robot's own perceived cell and heading at its scan `sigma` (before step s)."""
        x, y, h = u.steps[0].x, u.steps[0].y, u.steps[0].head
        sig_lo, sig_hi = self._sigma_bounds(u, s)
        for q in range(s):
            st, nx = u.steps[q], u.steps[q + 1]
            assert st.ht is not None and st.he is not None
            # a step's change that the asserted time bounds place surely before (after)
            # every possible scan time is taken (dropped) outright: the chain then spans
            # only the few steps near the scan, not the whole prefix
            ht_lo, ht_hi = self._ht_bounds(u, q)
            if ht_hi <= sig_lo:
                x, y = nx.x, nx.y
            elif ht_lo <= sig_hi:
                x = z3.If(st.ht <= sigma, nx.x, x)
                y = z3.If(st.ht <= sigma, nx.y, y)
            if 2 * ht_hi + 1 <= 2 * sig_lo:
                h = nx.head
            elif 2 * ht_lo - 1 <= 2 * sig_hi:
                h = z3.If(st.he <= 2 * sigma, nx.head, h)
        return x, y, h

    def _sigma_bounds(self, u: RobotUnrolling, s: int) -> tuple[int, int]:
        """Bounds of the scan time step s reads (t - rate < sigma <= t)."""
        lo, hi = u.layers.times[min(s, len(u.layers.times) - 1)]
        return lo - self.f.rate + 1, hi

    def _ht_bounds(self, u: RobotUnrolling, q: int) -> tuple[int, int]:
        """Bounds of step q's change time `ht` (and of `he` / 2, up to one), implied by the
        asserted bounds of t: t <= ht <= t + turn + (crossing + jitter + 1) / 2."""
        lo, hi = u.layers.times[min(q, len(u.layers.times) - 1)]
        r = u.r
        return lo, hi + max(r.turn) + (max(r.cross) + self.f.jitter + 1) // 2 + 1

    def _neighbourhood(self, u: RobotUnrolling, s: int) -> set[int]:
        """Cells whose occupant can block step s (lane of the next move, or the cell behind)."""
        f = self.f
        out: set[int] = set()
        for x in u.domain(s):
            if x.mode == FINAL:
                continue
            cx, cy = f.rx[x.g], f.ry[x.g]
            if x.mode in (INIT, READY, WAITING):
                for dx, dy in u.r.lanes[f.rdir[x.g]]:
                    if 0 <= cx + dx < f.width and 0 <= cy + dy < f.height:
                        out.add((cy + dy) * f.width + cx + dx)
            elif x.g > 0:
                out.add(f.cell(x.g - 1))
        return out

    def _record(self, u: RobotUnrolling, s: int, v: RobotUnrolling, sigma: z3.ArithRef,
                near_cells: set[int]) -> tuple[z3.BoolRef, z3.ArithRef, z3.ArithRef] | None:
        """(near, x, y): robot v's perceived cell at sigma, when it can matter to step s."""
        f = self.f
        cached = self._cells_cache.get(v.r.k)
        if cached is None:
            cached = [{f.cell(g) for g in {x.g for x in v.domain(q)}}
                      for q in range(v.depth + 1)]
            self._cells_cache[v.r.k] = cached
        cells_after = cached[1:]
        init_cells = cached[0]
        sig_lo, sig_hi = self._sigma_bounds(u, s)

        def may_hold(q: int) -> bool:
            """v's cell after step q can be its perceived cell at some possible sigma."""
            if self._ht_bounds(v, q)[0] > sig_hi:
                return False
            return q + 1 >= v.depth or self._ht_bounds(v, q + 1)[1] > sig_lo

        rel = [q for q in range(v.depth) if cells_after[q] & near_cells and may_hold(q)]
        init_rel = bool(init_cells & near_cells) and (
            v.depth == 0 or self._ht_bounds(v, 0)[1] > sig_lo)
        if not rel and not init_rel:
            return None
        rx = z3.Int(f"rec_{u.p}{s}_{v.r.id}_x")
        ry = z3.Int(f"rec_{u.p}{s}_{v.r.id}_y")
        inds = []
        if init_rel:
            first = v.steps[0]
            assert first.ht is not None
            ind = sigma < first.ht if v.depth > 0 else z3.BoolVal(True)
            inds.append(ind)
            self.add(z3.Implies(ind, fast_and(rx == first.x, ry == first.y)))
        for q in rel:
            st, nx = v.steps[q], v.steps[q + 1]
            assert st.ht is not None
            ind = st.ht <= sigma
            if q + 1 < v.depth:
                later = v.steps[q + 1].ht
                assert later is not None
                ind = fast_and(ind, sigma < later)
            inds.append(ind)
            self.add(z3.Implies(ind, fast_and(rx == nx.x, ry == nx.y)))
        return fast_or(*inds), rx, ry

    def _visible(self, h: z3.ArithRef, dx: z3.ArithRef, dy: z3.ArithRef, box: int
                 ) -> z3.BoolRef:
        """VIS[h, (dx, dy)] within the box that matters: per heading and dx, the visible dy
        form an interval (checked; a non-interval column is spelled out)."""
        f = self.f
        b = min(box, f.vis_reach)
        key = (b,)
        per_head = self._vis_cache.get(key)
        if per_head is None:
            per_head = []
            for head in range(8):
                cols: dict[int, list[int]] = {}
                for ox, oy in f.vis[head]:
                    if abs(ox) <= b and abs(oy) <= b:
                        cols.setdefault(ox, []).append(oy)
                spans: dict[int, tuple[int, int] | list[int]] = {}
                for ox, ys in cols.items():
                    ys.sort()
                    spans[ox] = (ys[0], ys[-1]) if ys == list(range(ys[0], ys[-1] + 1)) else ys
                per_head.append(spans)
            self._vis_cache[key] = per_head
        out: z3.BoolRef = z3.BoolVal(False)
        inside = fast_and(dx >= -b, dx <= b)
        for head in range(8):
            spans = per_head[head]
            los = {ox: sp[0] for ox, sp in spans.items() if isinstance(sp, tuple)}
            his = {ox: sp[1] for ox, sp in spans.items() if isinstance(sp, tuple)}
            cond = fast_and(member(dx, los), lookup(dx, los, los.__getitem__, 1) <= dy,
                          dy <= lookup(dx, his, his.__getitem__, 0))
            for ox, sp in spans.items():
                if isinstance(sp, list):
                    cond = fast_or(cond, fast_and(dx == ox, member(dy, sp)))
            out = z3.If(h == head, fast_and(inside, cond), out)
        return out

    def _decisions(self, u: RobotUnrolling) -> None:
        f, r = self.f, u.r
        lane_reach = max((max(abs(a), abs(b)) for ls in r.lanes for a, b in ls), default=1)
        cmin = min(r.cross) - f.jitter
        box = lane_reach + 2 + f.rate // max(1, cmin) + 1
        for s in range(u.depth):
            self.tick()
            st, nx = u.steps[s], u.steps[s + 1]
            dom = u.domain(s)
            deciding = [x for x in dom if x.mode != FINAL]
            sigma = self._scan(u, s) if deciding else st.t
            near_cells = self._neighbourhood(u, s)
            blocked: list[z3.BoolRef] = []
            behind: list[z3.BoolRef] = []
            own: tuple[z3.ArithRef, z3.ArithRef, z3.ArithRef] | None = None
            gs = {x.g for x in deciding}
            g_fwd = {x.g for x in deciding if x.mode != BACKING}
            g_back = {x.g for x in deciding if x.mode == BACKING and x.g > 0}
            d = lookup(st.g, g_fwd, lambda g: f.rdir[g])
            bx = lookup(st.g, g_back, lambda g: f.rx[g - 1])
            by = lookup(st.g, g_back, lambda g: f.ry[g - 1])
            dirs = {f.rdir[g] for g in g_fwd}
            for v in self.robots:
                if v is u or not near_cells:
                    continue
                rec = self._record(u, s, v, sigma, near_cells)
                if rec is None:
                    continue
                if own is None:
                    own = self._own(u, s, sigma)
                near, rx, ry = rec
                seen = fast_and(near, self._visible(own[2], rx - own[0], ry - own[1], box))
                ox, oy = rx - st.x, ry - st.y
                lane: z3.BoolRef = z3.BoolVal(False)
                for dv in sorted(dirs):
                    offs = r.lanes[dv]
                    hit = fast_or(*[fast_and(ox == a, oy == b) for a, b in sorted(offs)]) \
                        if offs else z3.BoolVal(False)
                    lane = z3.If(d == dv, hit, lane)
                blocked.append(fast_and(seen, lane))
                if g_back:
                    behind.append(fast_and(seen, rx == bx, ry == by))
            is_blocked = fast_or(*blocked) if blocked else z3.BoolVal(False)
            occupied = fast_or(*behind) if behind else z3.BoolVal(False)
            # where the fleet's time-aware exploration found no robot can be recorded (in
            # the lane, behind), the record is not read: the step then follows exactly the
            # successors its layers were built with, whatever a record beyond the valid
            # prefix says (so such steps stay satisfiable, and inside the layers)
            never = {g for g in g_fwd if not u.layers.gate(s, g)[0]}
            if never and blocked:
                is_blocked = fast_and(z3.Not(member(st.g, never)), is_blocked)
            never_b = {g for g in g_back if not u.layers.gate(s, g)[1]}
            if never_b and behind:
                occupied = fast_and(z3.Not(member(st.g, never_b)), occupied)
            at_goal = member(st.g, {g for g in gs if f.cell(g) in r.goal})
            k = st.kind
            m = st.mode
            deciding_m = fast_or(m == INIT, m == READY)
            self.add(
                k[DONE] == fast_and(deciding_m, at_goal),
                k[MOVE] == fast_or(fast_and(deciding_m, z3.Not(at_goal), z3.Not(is_blocked)),
                                 fast_and(m == WAITING, z3.Not(is_blocked))),
                k[WAIT] == fast_or(fast_and(deciding_m, z3.Not(at_goal), is_blocked),
                                 fast_and(m == WAITING, is_blocked, st.waits + 1 < r.maxwait)),
                k[RECOVER] == fast_and(m == WAITING, is_blocked, st.waits + 1 >= r.maxwait),
                k[IDLE] == (m == FINAL),
            )
            rbs = {x.rb for x in dom if x.mode == BACKING}
            can_back = fast_and(st.back > 0, st.g != st.rb, z3.Not(occupied))
            bgs = {(x.bg, x.backed) for x in dom if x.mode == BACKING}
            route = lookup(st.bg * 8 + st.backed, [bg * 8 + bd for bg, bd in bgs],
                           lambda c: f.detour_of(c // 8, c % 8), -1)
            new_g = lookup(route, {f.detour_of(bg, bd) for bg, bd in bgs},
                           lambda rt: f.rbase[rt] if rt >= 0 else -1, -1)
            may_replan = fast_and(st.replans < f.max_replans, route >= 0)
            del rbs
            self.add(
                k[BACK] == fast_and(m == BACKING, can_back),
                k[REPLAN] == fast_and(m == BACKING, z3.Not(can_back), may_replan),
                k[STUCK] == fast_and(m == BACKING, z3.Not(can_back), z3.Not(may_replan)),
            )
            # next state
            nt = st.t
            if st.arr is not None:
                arrival = st.arr
                if f.scan_first:
                    mm = z3.Int(f"{u.p}ma{s}")
                    arrival = u.phase + mm * f.rate
                    self.add(z3.Implies(k[MOVE], fast_and(arrival >= st.arr,
                                                        arrival - f.rate < st.arr)))
                    nt = z3.If(k[MOVE], arrival, z3.If(k[BACK], st.arr, nt))
                else:
                    nt = z3.If(st.moving, st.arr, nt)
            next_scan = sigma + f.rate
            nt = z3.If(k[WAIT], next_scan, nt)
            if f.scan_first:
                nt = z3.If(k[REPLAN], next_scan, nt)
            backoff = lookup(st.bsel, range(len(f.backoff)), lambda b: f.backoff[b]) \
                if st.bsel is not None else z3.IntVal(0)
            self.add(
                nx.t == nt,
                nx.mode == z3.If(fast_or(k[DONE], k[STUCK], k[IDLE]), FINAL,
                                 z3.If(fast_or(k[MOVE], k[REPLAN]), READY,
                                       z3.If(k[WAIT], WAITING, BACKING))),
                nx.g == z3.If(k[MOVE], st.g + 1, z3.If(k[BACK], st.g - 1,
                                                       z3.If(k[REPLAN], new_g, st.g))),
                nx.rb == z3.If(k[REPLAN], new_g, st.rb),
                nx.head == z3.If(k[MOVE], d, st.head),
                nx.waits == z3.If(k[WAIT], z3.If(m == WAITING, st.waits + 1, 0),
                                  z3.If(k[RECOVER], st.waits + 1,
                                        z3.If(k[REPLAN], 0, st.waits))),
                nx.replans == z3.If(fast_or(k[REPLAN], k[STUCK]), st.replans + 1, st.replans),
                nx.bg == z3.If(fast_and(k[WAIT], m != WAITING), st.g, st.bg),
                nx.back == z3.If(k[RECOVER], backoff, z3.If(k[BACK], st.back - 1, st.back)),
                nx.backed == z3.If(k[RECOVER], 0, z3.If(k[BACK], st.backed + 1, st.backed)),
            )

    # -- properties -----------------------------------------------------------------------
    def covered_by(self, *times: z3.ArithRef) -> z3.BoolRef:
        return fast_and(*[t <= self.min_valid for t in times])

    def no_stuck(self) -> z3.BoolRef:
        terms = [fast_and(st.kind[STUCK], st.t <= self.horizon, self.covered_by(st.t))
                 for u in self.robots for st in u.steps[:u.depth]
                 if not z3.is_false(st.kind[STUCK])]
        return fast_or(*terms) if terms else z3.BoolVal(False)

    def all_reach(self) -> z3.BoolRef:
        missing = []
        for u in self.robots:
            done = [fast_and(st.kind[DONE], st.t <= self.horizon) for st in u.steps[:u.depth]
                    if not z3.is_false(st.kind[DONE])]
            missing.append(z3.Not(fast_or(*done)) if done else z3.BoolVal(True))
        return fast_and(self.min_valid > self.horizon, fast_or(*missing))

    def in_free_space(self) -> z3.BoolRef:
        f = self.f
        terms = []
        for u in self.robots:
            for s, st in enumerate(u.steps):
                bad = {x.g for x in u.domain(s) if not f.free[f.cell(x.g)]}
                if not bad:
                    continue
                when = z3.IntVal(0) if s == 0 else u.steps[s - 1].t
                terms.append(fast_and(member(st.g, bad), when <= self.horizon,
                                    self.covered_by(when)))
        return fast_or(*terms) if terms else z3.BoolVal(False)

    def coverage(self) -> dict[str, z3.BoolRef]:
        """Per robot: some run leaves it unrolled short of the horizon."""
        out = {}
        for u in self.robots:
            last = u.steps[u.depth]
            out[u.r.id] = fast_and(last.mode != FINAL, last.t <= self.horizon)
        return out

    def no_collision(self) -> z3.BoolRef:
        parts = self.no_collision_parts()
        return fast_or(*parts)

    def no_collision_parts(self) -> list[z3.BoolRef]:
        """One disjunction per pair of robots that can meet: a collision is a model of any.
        Asked one pair at a time they are decided much faster than as one Or (measured on
        random-32-32-10-n4: the single query timed out at 54 s, the pairs took 2-17 s each),
        as each query's preprocessing then cuts the unrolling to what that pair needs."""
        self.hits = []  # re-tested by `spurious`: the parts are over the cells' hulls
        parts: list[z3.BoolRef] = []
        col = self.f.collision
        for ia in range(len(self.robots)):
            for ib in range(ia + 1, len(self.robots)):
                d2 = col.distance2[ia][ib]
                terms = self._pair(self.robots[ia], self.robots[ib], d2)
                if terms:
                    parts.append(fast_or(*terms))
        return parts

    def _moves(self, u: RobotUnrolling, s: int) -> list[tuple[int, int]]:
        """The moves (g, g') step s can make whose crossing can start by the horizon."""
        return sorted(g for g, (lo, _hi) in self._windows(u, s).items() if lo <= self.horizon)

    def _windows(self, u: RobotUnrolling, s: int) -> dict[tuple[int, int], tuple[int, int]]:
        """Per move (g, g') step s can make: (earliest crossing start, latest arrival),
        from the control graph's per-state time spans (tamodel.engines.local). A move's
        crossing occupies [cs, arrival] and two crossings collide only while both cross
        (crossing_deltas lies in [-tb, ta]), so disjoint windows cannot collide."""
        key = (u.r.k, s)
        got = self._window_cache.get(key)
        if got is not None:
            return got
        f, r = self.f, u.r
        out: dict[tuple[int, int], tuple[int, int]] = {}
        spans = u.layers.spans[min(s, len(u.layers.spans) - 1)]
        for x in u.domain(s):
            lo, hi, _since = spans[x]
            for kind, t, _b in u.layers.successors(f, r, x, s):
                if kind == MOVE:
                    turn = r.turn[rotation(x.head, f.rdir[x.g])]
                    w = (lo + turn, hi + turn + r.cross[f.rdir[x.g] % 2] + f.jitter)
                elif kind == BACK:
                    w = (lo, hi + r.cross[f.rdir[x.g - 1] % 2] + f.jitter)
                else:
                    continue
                old = out.get((x.g, t.g))
                out[(x.g, t.g)] = w if old is None else (min(old[0], w[0]), max(old[1], w[1]))
        self._window_cache[key] = out
        return out

    def _stands(self, u: RobotUnrolling, s: int) -> dict[int, tuple[int, int, int, int]]:
        """Per position g of step s: bounds (lo1, hi1, lo2, hi2) of the two standing
        segments `_pair` asks about, [sa, t] (since the last arrival up to this decision)
        and [t, sb] (from it to the next crossing start or step; unbounded when the
        robot can be final here)."""
        key = (u.r.k, s)
        got = self._stand_cache.get(key)
        if got is not None:
            return got
        f, r = self.f, u.r
        spans = u.layers.spans[min(s, len(u.layers.spans) - 1)]
        longest = max(f.rate, max(r.turn)) + f.rate
        out: dict[int, tuple[int, int, int, int]] = {}
        for x in u.domain(s):
            lo, hi, since = spans[x]
            final = x.mode == FINAL or s >= u.depth or any(
                k in (DONE, STUCK, IDLE) for k, _t, _b in u.layers.successors(f, r, x, s))
            w = (since, hi, lo, 10**12 if final else hi + longest)
            old = out.get(x.g)
            out[x.g] = w if old is None else (min(old[0], w[0]), max(old[1], w[1]),
                                              min(old[2], w[2]), max(old[3], w[3]))
        self._stand_cache[key] = out
        return out

    def _meet(self, a: RobotUnrolling, sa: int, ma: tuple[int, int], b: RobotUnrolling,
              sb: int, mb: tuple[int, int]) -> bool:
        """Two crossings' windows overlap, starting by the horizon (else they cannot meet)."""
        la, ha = self._windows(a, sa)[ma]
        lb, hb = self._windows(b, sb)[mb]
        return la <= hb and lb <= ha and max(la, lb) <= self.horizon

    def _passes(self, u: RobotUnrolling, su: int, mu: tuple[int, int], v: RobotUnrolling,
                sv: int, gv: int) -> bool:
        """u's crossing window overlaps a standing segment of v at step sv at gv."""
        lo, hi = self._windows(u, su)[mu]
        lo1, hi1, lo2, hi2 = self._stands(v, sv)[gv]
        return lo <= self.horizon and ((lo <= hi1 and hi >= lo1) or (lo <= hi2 and hi >= lo2))

    def _base(self, u: RobotUnrolling, g: int, g2: int) -> int:
        """The table duration of the crossing g -> g2 (forward or back), before jitter."""
        f = self.f
        return u.r.cross[f.rdir[g if g2 == g + 1 else g2] % 2]

    def _in_cell(self, st: Step, base: int, cell: tuple[int, int]) -> z3.BoolRef:
        """The step's crossing duration lies in `cell` (nothing to say for the whole range)."""
        assert st.jit is not None
        lo, hi = cell[0] - base, cell[1] - base
        if lo <= -self.f.jitter and hi >= self.f.jitter:
            return z3.BoolVal(True)
        return st.jit == lo if lo == hi else fast_and(st.jit >= lo, st.jit <= hi)

    def _pair(self, a: RobotUnrolling, b: RobotUnrolling, d2: object) -> list[z3.BoolRef]:
        from fractions import Fraction

        assert isinstance(d2, Fraction)
        f = self.f
        h = self.horizon
        r1 = reach(d2) + 1
        r2 = reach(d2)
        out: list[z3.BoolRef] = []

        def xy(g: int) -> tuple[int, int]:
            return f.rx[g], f.ry[g]

        moves_a = [self._moves(a, s) for s in range(a.depth)]
        moves_b = [self._moves(b, s) for s in range(b.depth)]
        stand_a = [{x.g for x in a.domain(s)} for s in range(a.depth + 1)]
        stand_b = [{x.g for x in b.domain(s)} for s in range(b.depth + 1)]
        # standing at the start, too close
        (ax, ay), (bx, by) = xy(a.r.start_g), xy(b.r.start_g)
        if still_collides((bx - ax, by - ay), d2):
            out.append(z3.BoolVal(True))
            return out

        memo: dict[tuple[str, int, int, int], z3.BoolRef] = {}

        def crossing(u: RobotUnrolling, s: int, g: int, g2: int) -> z3.BoolRef:
            got = memo.get((u.r.id, s, g, g2))  # one term per move, shared by its pairs
            if got is None:
                st, nx = u.steps[s], u.steps[s + 1]
                assert st.moving is not None
                got = memo[u.r.id, s, g, g2] = fast_and(st.moving, st.g == g, nx.g == g2)
            return got

        # both crossing
        for sa in range(a.depth):
            for sb in range(b.depth):
                if not moves_a[sa] or not moves_b[sb]:
                    continue
                sta, stb = a.steps[sa], b.steps[sb]
                assert sta.cs is not None and stb.cs is not None
                delta = stb.cs - sta.cs
                when = fast_and(zmax(sta.cs, stb.cs) <= h, self.covered_by(sta.t, stb.t))
                cands = []
                for ga, ga2 in moves_a[sa]:
                    pa, pa2 = xy(ga), xy(ga2)
                    uvec = (pa2[0] - pa[0], pa2[1] - pa[1])
                    base_a = self._base(a, ga, ga2)
                    for gb, gb2 in moves_b[sb]:
                        if not self._meet(a, sa, (ga, ga2), b, sb, (gb, gb2)):
                            continue
                        self.tick()
                        pb, pb2 = xy(gb), xy(gb2)
                        e = (pb[0] - pa[0], pb[1] - pa[1])
                        if abs(e[0]) > r1 or abs(e[1]) > r1:
                            continue
                        vvec = (pb2[0] - pb[0], pb2[1] - pb[1])
                        base_b = self._base(b, gb, gb2)
                        key: tuple[object, ...] = ("cross", uvec, base_a, vvec, base_b, e, d2)
                        spans = []
                        for ca in self.cells.ranges(key, 0, base_a):
                            for cb in self.cells.ranges(key, 1, base_b):
                                w = crossing_hull(uvec, ca[0], ca[1], vvec, cb[0], cb[1], e,
                                                  d2)
                                if w is not None:
                                    spans.append(fast_and(self._in_cell(sta, base_a, ca),
                                                        self._in_cell(stb, base_b, cb),
                                                        delta >= w[0], delta <= w[1]))
                        if spans:
                            guard = fast_and(crossing(a, sa, ga, ga2), crossing(b, sb, gb, gb2))
                            cands.append(fast_and(guard, fast_or(*spans)))
                            self.hits.append(Hit(key, fast_and(guard, when), uvec, vvec, e, d2,
                                                 (sta, base_a), (stb, base_b), delta))
                if cands:
                    out.append(fast_and(fast_or(*cands), when))
        # one crossing past the other standing
        for (u, v, moves_u, stand_v) in ((a, b, moves_a, stand_b), (b, a, moves_b, stand_a)):
            for su in range(u.depth):
                if not moves_u[su]:
                    continue
                stu = u.steps[su]
                assert stu.cs is not None and stu.arr is not None
                for sv in range(v.depth + 1):
                    stv = v.steps[sv]
                    segments = []
                    assert stv.sa is not None
                    before = z3.IntVal(0) if sv == 0 else v.steps[sv - 1].t
                    segments.append((stv.sa, stv.t, before))
                    if sv < v.depth:
                        assert stv.sb is not None
                        segments.append((stv.t, stv.sb, stv.t))
                    cands = []
                    for gu, gu2 in moves_u[su]:
                        pu, pu2 = xy(gu), xy(gu2)
                        uvec = (pu2[0] - pu[0], pu2[1] - pu[1])
                        base_u = self._base(u, gu, gu2)
                        for gv in stand_v[sv]:
                            if not self._passes(u, su, (gu, gu2), v, sv, gv):
                                continue
                            self.tick()
                            pv = xy(gv)
                            e = (pv[0] - pu[0], pv[1] - pu[1])
                            if abs(e[0]) > r2 or abs(e[1]) > r2:
                                continue
                            skey: tuple[object, ...] = ("still", uvec, base_u, e, d2)
                            wins = []
                            for cu in self.cells.ranges(skey, 0, base_u):
                                w = still_hull(uvec, cu[0], cu[1], e, d2)
                                if w is not None:
                                    wins.append((cu, w))
                            if wins:
                                cands.append((gu, gu2, gv, skey, base_u, uvec, e, wins))
                    if not cands:
                        continue
                    for lo_t, hi_t, commit in segments:
                        c0 = zmax(lo_t, stu.cs) - stu.cs
                        c1 = zmin(zmin(hi_t, stu.arr), z3.IntVal(h)) - stu.cs
                        when = fast_and(c0 <= c1, self.covered_by(stu.t, commit))
                        alts = []
                        for gu, gu2, gv, skey, base_u, uvec, e, wins in cands:
                            guard = fast_and(crossing(u, su, gu, gu2), stv.g == gv)
                            alts.append(fast_and(guard, fast_or(*[
                                fast_and(self._in_cell(stu, base_u, cu), c0 <= whi, c1 >= wlo)
                                for cu, (wlo, whi) in wins])))
                            self.hits.append(Hit(skey, fast_and(guard, when), uvec, None, e, d2,
                                                 (stu, base_u), None, None, (c0, c1)))
                        out.append(fast_and(fast_or(*alts), when))
        return out

    def spurious(self, m: z3.ModelRef) -> list[tuple[Hit, tuple[int, ...]]]:
        """The collision candidates the model uses only through a cell's hull: each with
        the durations to isolate. Empty: the model's collision (if any) is exact."""
        def val(e: z3.ArithRef) -> int:
            return int(m.eval(e, model_completion=True).as_long())

        out: list[tuple[Hit, tuple[int, ...]]] = []
        for hit in self.hits:
            if not z3.is_true(m.eval(hit.guard, model_completion=True)):
                continue
            durations = hit.durations(val)
            bases = [base for _st, base in hit.sides()]
            cells = [self.cells.cell(hit.key, axis, bases[axis], d)
                     for axis, d in enumerate(durations)]
            if not hit.collides(cells, val):
                continue
            if hit.collides([(d, d) for d in durations], val):  # one-duration hull: exact
                return []
            out.append((hit, durations))
        return out


@dataclass
class Hit:
    """One collision candidate of the no_collision term, as the exact re-test needs it."""

    key: tuple[object, ...]
    guard: z3.BoolRef  # both moves (or the move and the standing cell), and covered
    u: tuple[int, int]
    v: tuple[int, int] | None  # None: the other robot stands still
    e: tuple[int, int]
    d2: object
    a: tuple[Step, int]  # the crossing step and its base duration
    b: tuple[Step, int] | None
    delta: z3.ArithRef | None
    clocks: tuple[z3.ArithRef, z3.ArithRef] | None = None  # (c0, c1) past a standing robot

    def sides(self) -> list[tuple[Step, int]]:
        return [self.a] if self.b is None else [self.a, self.b]

    def durations(self, val: Callable[[z3.ArithRef], int]) -> tuple[int, ...]:
        """The crossing durations a model gives the candidate's moves."""
        out = []
        for st, base in self.sides():
            assert st.jit is not None
            out.append(base + val(st.jit))
        return tuple(out)

    def collides(self, cells: list[tuple[int, int]], val: Callable[[z3.ArithRef], int]
                 ) -> bool:
        """The model's clocks meet the hull of the windows of these duration ranges."""
        if self.v is not None:
            assert self.delta is not None
            w = crossing_hull(self.u, *cells[0], self.v, *cells[1], self.e, self.d2)
            return w is not None and w[0] <= val(self.delta) <= w[1]
        assert self.clocks is not None
        sw = still_hull(self.u, *cells[0], self.e, self.d2)
        return sw is not None and val(self.clocks[0]) <= sw[1] and val(self.clocks[1]) >= sw[0]


@dataclass
class Query:
    name: str
    term: z3.BoolRef
    parts: list[z3.BoolRef] | None = None  # term = Or(parts), asked one part at a time


class TimestampBmc:
    """`--engine z3`: per-robot timestamp BMC, deepening until the horizon is covered."""

    def __init__(self, model: Model, properties: Sequence[str], horizon: int | None = None,
                 progress: Callable[[str], None] | None = None) -> None:
        self.model = model
        self.props = list(properties)
        self.horizon = model.horizon if horizon is None else horizon
        self.progress = progress or (lambda _m: None)
        self.facts = robot_facts(model)
        self.calls = 0
        self.solver_s = 0.0
        self.cells = DurationCells(self.facts.jitter)  # kept over deepening rounds

    def check_until(self, bound: int | None = None, timeout: float | None = None) -> CheckResult:
        t0 = time.monotonic()
        deadline = t0 + timeout if timeout else None
        f = self.facts
        verdicts: dict[str, PropertyVerdict] = {}
        open_props = [p for p in self.props]
        stopped = ""
        try:
            if "no_livelock" in open_props:
                open_props.remove("no_livelock")
                verdicts["no_livelock"] = self._livelock(deadline)
            depths = {r.id: self._start_depth(r) for r in f.robots}
        except OutOfTime:
            stopped = "timeout"
            depths = {r.id: 0 for r in f.robots}
        if bound is not None:
            depths = {k: min(v, bound) for k, v in depths.items()}
        covered = False
        starved: list[str] = []
        rounds = 0
        stats: dict[str, object] = {}
        while open_props and not stopped:
            rounds += 1
            tb = time.monotonic()
            try:
                layers = explore_fleet(f, {r.id: depths[r.id] + 1 for r in f.robots},
                                       deadline)
                enc = Encoding(self.model, f, layers, depths, self.horizon, deadline,
                               self.cells)
                queries = self._queries(enc, open_props)
            except OutOfTime:
                stopped = "timeout"
                self.progress("z3 timestamps: the deadline passed while building the formula")
                break
            # a fresh solver per query, the query asserted (no assumption literal): Z3
            # then preprocesses the whole formula, measured 3-10x faster than one
            # incremental solver with the queries as assumptions (DESIGN-NOTES)
            base = enc.constraints
            stats = {"depths": dict(depths), "constraints": len(enc.constraints),
                     "build_s": round(time.monotonic() - tb, 2), "rounds": rounds}
            self.progress(f"z3 timestamps: per-robot depths {sorted(set(depths.values()))}, "
                          f"{len(enc.constraints)} constraints built in "
                          f"{time.monotonic() - tb:.1f} s")
            # the cheap queries first, no_collision last; each may use an equal share of
            # what is left (the coverage query counted), so one hard query cannot starve
            # the others of a verdict
            queries.sort(key=lambda q: q.name == "no_collision")
            starved = []
            for k, q in enumerate(queries):
                tq = time.monotonic()
                share = None if deadline is None else \
                    tq + (deadline - tq) / (len(queries) - k + 1)
                r, solver = self._solve(enc, base, q, share)
                self.progress(f"  {q.name}: {r} in {time.monotonic() - tq:.2f} s")
                if r is None:
                    starved.append(q.name)
                elif r == z3.sat:
                    verdicts[q.name] = self._counterexample(enc, solver.model(), q.name, depths)
                    open_props.remove(q.name)
            if starved:
                stopped = "timeout"
            # a query that ran out of time does not waste the others' answers: the
            # coverage query (its share of the time was kept) can still make every
            # unsat one hold for the horizon
            if not open_props or (stopped and set(starved) >= set(open_props)):
                break
            # one query for all robots: unsat = every run covered to the horizon; a model
            # names the robots that ran short in it (others, if any, show next round)
            cov = enc.coverage()
            tq = time.monotonic()
            r, solver = self._check(base, fast_or(*cov.values()), deadline)
            self.progress(f"  coverage: {r} in {time.monotonic() - tq:.2f} s")
            if r is None:
                stopped = "timeout"
                break
            if r == z3.unsat:
                covered = True
                break
            if stopped:
                break
            model = solver.model()
            short = [rid for rid, term in cov.items()
                     if z3.is_true(model.eval(term, model_completion=True))]
            # every robot's run is finite (its control graph is acyclic, DESIGN-NOTES), so
            # deepening ends with the coverage query unsat
            # as deep as the time-aware layers say covers the robot, when that is less
            grow = {}
            try:
                for r in f.robots:
                    if r.id in short:
                        step = depths[r.id] + max(4, depths[r.id] // 2)
                        need = depth_to_cover(f, r, layers, self.horizon, step + 1, deadline)
                        grow[r.id] = max(depths[r.id] + 1, min(step, need))
            except OutOfTime:
                stopped = "timeout"
                break
            if bound is not None:
                grow = {k: min(v, bound) for k, v in grow.items()}
                if all(grow[rid] == depths[rid] for rid in short):
                    stopped = "depth"
                    break
            depths.update(grow)
            if deadline is not None and time.monotonic() > deadline:
                stopped = "timeout"
                break
        depth = max(depths.values()) if depths else 0
        for name in [p for p in self.props if p not in verdicts]:
            if covered and name not in starved:
                verdicts[name] = PropertyVerdict(
                    name, "holds", depth, "horizon",
                    detail=f"proved for the horizon {self.horizon} ms: every run of every "
                    f"robot unrolled to it (per-robot depths up to {depth})")
            elif stopped == "depth" and name != "all_reach":
                verdicts[name] = PropertyVerdict(name, "holds", depth, "depth",
                                                 detail=f"no counterexample up to depth {depth}")
            else:
                verdicts[name] = PropertyVerdict(name, "unknown", depth, "depth",
                                                 detail=f"{stopped or 'stopped'} at per-robot "
                                                 f"depth {depth}")
        elapsed = time.monotonic() - t0
        stats["duration_cuts"] = self.cells.refinements
        return CheckResult({p: verdicts[p] for p in self.props}, depth, self.horizon, covered,
                           ENGINE, self.calls, self.solver_s, elapsed, stopped, stats)

    def _livelock(self, deadline: float | None) -> PropertyVerdict:
        """no_livelock from the robots' control graphs: acyclic means no cycle exists."""
        graphs = {r.id: explore(self.facts, r, 0, graph=True, deadline=deadline)
                  for r in self.facts.robots}
        cyclic = [rid for rid, lay in graphs.items() if not lay.acyclic]
        if cyclic:
            return PropertyVerdict(
                "no_livelock", "unknown", None, "", detail="the control graph of "
                + ", ".join(cyclic) + " has a cycle: the timestamp engine cannot decide it")
        return PropertyVerdict(
            "no_livelock", "proved", None, "forever",
            detail="every robot's control graph is acyclic (longest run "
            f"{max(lay.longest for lay in graphs.values())} decisions), so every run ends "
            "with every robot DONE or STUCK and nothing due: no cycle exists")

    def _start_depth(self, r: RobotFacts) -> int:
        f = self.facts
        route0 = next(rt for rt in r.routes if f.rbase[rt] == r.start_g)
        return f.rlen[route0] + 3

    def _queries(self, enc: Encoding, props: list[str]) -> list[Query]:
        make = {"no_stuck": enc.no_stuck, "all_reach": enc.all_reach,
                "in_free_space": enc.in_free_space}
        out = []
        for p in props:
            if p == "no_collision":
                parts = enc.no_collision_parts()
                out.append(Query(p, fast_or(*parts), parts))
            else:
                out.append(Query(p, make[p]()))
        return out

    def _check_query(self, base: list[z3.BoolRef], q: Query, deadline: float | None
                     ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        """`_check` of the query, one part at a time when it has parts: the first sat part
        is the answer; unsat when every part is. Each part first gets an equal share of
        the time; the parts that ran out then share what is left (one hard pair must not
        keep an easy pair's collision from being found)."""
        if not q.parts:
            return self._check(base, q.term, deadline)
        todo = list(q.parts)
        solver = z3.SolverFor("QF_LIA")
        for last_pass in (False, True):
            late = []
            for k, part in enumerate(todo):
                now = time.monotonic()
                share = None if deadline is None else now + (deadline - now) / (len(todo) - k)
                r, solver = self._check(base, part, share)
                self.progress(f"    part {k + 1}/{len(todo)}: {r} in "
                              f"{time.monotonic() - now:.2f} s")
                if r == z3.sat:
                    return r, solver
                if r is None:
                    late.append(part)
            if not late:
                return z3.unsat, solver
            if last_pass or deadline is None or time.monotonic() >= deadline:
                break
            todo = late
        return None, solver

    def _solve(self, enc: Encoding, base: list[z3.BoolRef], q: Query, deadline: float | None
               ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        """`_check_query`; for no_collision, refined until its model is exact."""
        r, solver = self._check_query(base, q, deadline)
        while q.name == "no_collision" and r == z3.sat:
            spurious = enc.spurious(solver.model())
            if not spurious:
                break
            for hit, durations in spurious:
                for axis, d in enumerate(durations):
                    self.cells.isolate(hit.key, axis, d)
            self.progress(f"  no_collision: {len(spurious)} collision(s) only in a jitter "
                          f"hull; {self.cells.refinements} duration cut(s) so far, again")
            enc.tick()
            parts = enc.no_collision_parts()
            q = Query(q.name, fast_or(*parts), parts)
            r, solver = self._check_query(base, q, deadline)
        return r, solver

    def _check(self, base: list[z3.BoolRef], term: z3.BoolRef, deadline: float | None
               ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        """sat/unsat of `term` under the unrolling (None: out of time), and the solver."""
        solver = z3.SolverFor("QF_LIA")
        if z3.is_false(term):
            return z3.unsat, solver
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                return None, solver
            solver.set("timeout", max(1, int(left * 1000)))
        solver.add(*base)
        solver.add(term)
        self.calls += 1
        ts = time.perf_counter()
        r = solver.check()
        self.solver_s += time.perf_counter() - ts
        return (None if r == z3.unknown else r), solver

    def _counterexample(self, enc: Encoding, m: z3.ModelRef, name: str,
                        depths: dict[str, int]) -> PropertyVerdict:
        """The model's choices (phases, jitter, back-off), re-run in the interpreter."""
        def val(e: z3.ArithRef) -> int:
            return int(m.eval(e, model_completion=True).as_long())

        choices: list[Choice] = []
        f = self.facts
        for u in enc.robots:
            if u.ph is not None:
                choices.append(Choice(0, u.r.scanner, "phase", {"ph": val(u.ph)}))
            for st in u.steps[:u.depth]:
                t = val(st.t)
                if t > self.horizon:
                    break
                if f.jitter and st.jit is not None:
                    if z3.is_true(m.eval(st.kind[MOVE], model_completion=True)):
                        choices.append(Choice(t, u.r.controller, "decide-move",
                                              {"j": val(st.jit)}))
                    elif z3.is_true(m.eval(st.kind[BACK], model_completion=True)):
                        choices.append(Choice(t, u.r.controller, "back-step",
                                              {"j": val(st.jit)}))
                if st.bsel is not None and z3.is_true(
                        m.eval(st.kind[RECOVER], model_completion=True)):
                    choices.append(Choice(t, u.r.controller, "recover", {"b": val(st.bsel)}))
        return replay_counterexample(self.model, name, max(depths.values()), choices,
                                     self.horizon, ENGINE)


__all__ = ["ENGINE", "SUPPORTED", "TimestampBmc", "DIRECTIONS"]
