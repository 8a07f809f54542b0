"""Z3 BMC with symbolic time: every robot unrolled along its own decisions (DESIGN §8).

There are no global interleaving steps. Robot i is unrolled along its decision steps
s = 0, 1, ... (decide-done, a forward move, a wait, a recover, a back step, a replan,
stuck), each with an integer time t[i][s]; the solver orders the steps of different
robots (Niebert et al. 2002; Alglave, Kroening, Tautschnig 2013). The controller state
of a step is *selected*: one Boolean per state of the robot's control graph at that
step and one per outgoing edge (tamodel.engines.local); only times are integers, and
every arithmetic atom is a difference of two times where the jitter allows, so Z3's
difference-logic solver decides it (DESIGN-NOTES "Selected states and difference
logic"). Robot i's scans are at phase_i + m * rate with one phase variable (not a case
split); a move's turn and crossing take their table times, the crossing +- jitter. A
decision reads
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
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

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
    lane_cells,
    rotation,
)
from tamodel.engines.results import (
    CheckResult,
    OutOfTime,
    PropertyVerdict,
    record_counterexample,
    replay_counterexample,
)
from tamodel.engines.robot_facts import FleetFacts, RobotFacts, robot_facts
from tamodel.engines.z3fast import fast_and, fast_or
from tamodel.model.collision_tables import reach
from tamodel.model.model import Model
from tamodel.trace import Choice

ENGINE = "z3"
# jitter values enumerated as Booleans up to this many (2 * jitter + 1), keeping the
# formula in difference logic; beyond, the half event is one linear constraint
JITTER_ENUM = 11
SUPPORTED = ("no_collision", "in_free_space", "all_reach", "no_stuck", "no_livelock")
# a deepening round is not started with less time left than this times what the last
# round spent on the properties still open (a deeper round only costs more)
ROUND_GROWTH = 1.5


def on_scan(f: FleetFacts, phase: z3.ArithRef, t: z3.ArithRef, lo: int, hi: int
            ) -> z3.BoolRef:
    """t is one of a robot's scan instants phase + k * rate in [lo, hi] (as far as the
    phase range lets one tell): one equality `t - phase = k * rate` per k, so the solver
    sees differences of times only."""
    rate, top = f.rate, (f.phase_choices - 1) * f.phase_step
    ks = range(max(0, (lo - top) // rate), max(0, hi // rate + 1) + 1)
    return fast_or(*[t - phase == k * rate for k in ks])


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
class Edge:
    """One possible outcome of a decision step: from state `src` to `dst` (DESIGN §8)."""

    src: Local
    kind: int
    dst: Local
    choice: int  # the back-off index of a recover, else 0
    var: z3.BoolRef  # the step takes this edge


@dataclass
class Step:
    """The solver variables of one decision step of one robot (state before it, outcome).

    The controller state is *selected*, not computed: one Boolean per state of the
    robot's control graph at this step (tamodel.engines.local), and one per outgoing
    edge. Only times are integers. Measured: with mode, position, heading ... as
    integer variables every table lookup was an ite term in the simplex, and two-robot
    scenarios of depth 12 took Z3 10 s per query (DESIGN-NOTES "Selected states")."""

    t: z3.ArithRef
    sel: dict[Local, z3.BoolRef]
    edges: list[Edge] = field(default_factory=list)
    reading: set[Local] = field(default_factory=set)  # states whose outcome the record picks
    kind: dict[int, z3.BoolRef] = field(default_factory=dict)
    moving: z3.BoolRef | None = None  # a forward or back move
    tc: z3.ArithRef | None = None  # crossing duration (arr - cs)
    cs: z3.ArithRef | None = None  # crossing start
    arr: z3.ArithRef | None = None
    ht: z3.ArithRef | None = None  # when the perceived cell becomes the next step's cell
    turned: z3.BoolRef | None = None  # a forward move with a turn (heading changes at cs)
    straight: z3.BoolRef | None = None  # a forward move without (heading set after cs)
    sa: z3.ArithRef | None = None  # standing at g since
    sb: z3.ArithRef | None = None  # standing at g until (crossing start, next step, forever)
    _by_g: dict[int, z3.BoolRef] | None = None
    _moves: dict[tuple[int, int], list[z3.BoolRef]] | None = None

    def where(self, test: Callable[[Local], bool]) -> z3.BoolRef:
        """The selected state passes `test` (a disjunction of selectors)."""
        return fast_or(*[v for x, v in self.sel.items() if test(x)])

    def moves(self) -> dict[tuple[int, int], list[z3.BoolRef]]:
        """The move and back-step edges by (from, to) route position."""
        if self._moves is None:
            self._moves = {}
            for e in self.edges:
                if e.kind in (MOVE, BACK):
                    self._moves.setdefault((e.src.g, e.dst.g), []).append(e.var)
        return self._moves

    def at(self, gs: set[int]) -> z3.BoolRef:
        """The selected state is at one of the route positions `gs`."""
        if self._by_g is None:
            by: dict[int, list[z3.BoolRef]] = {}
            for x, v in self.sel.items():
                by.setdefault(x.g, []).append(v)
            self._by_g = {g: fast_or(*vs) for g, vs in by.items()}
        return fast_or(*[self._by_g[g] for g in gs if g in self._by_g])


class RobotUnrolling:
    """One robot's K steps: selected states and edges, outcomes and times."""

    def __init__(self, enc: Encoding, r: RobotFacts, layers: Layers, depth: int) -> None:
        self.enc = enc
        self.r = r
        self.layers = layers
        self.depth = depth
        p = f"{r.id}_"
        self.p = p
        f = enc.f
        # the phase in ms (not index * step: every time constraint stays a difference)
        self.free_phase = r.phase is None
        if r.phase is None:
            self.phase: z3.ArithRef = z3.Int(p + "ph")
            enc.add(member(self.phase, range(0, f.phase_choices * f.phase_step, f.phase_step)))
        else:
            self.phase = z3.IntVal(r.phase)
        s0 = Local(INIT, r.start_g, r.start_g, r.head0)
        self.steps: list[Step] = [Step(z3.Int(f"{p}t0"), {s0: z3.BoolVal(True)})]
        for s in range(depth):
            st = self.steps[s]
            into: dict[Local, list[z3.BoolRef]] = {}
            outs: dict[Local, list[z3.BoolRef]] = {}  # of the states that read the record
            for i, x in enumerate(sorted(st.sel)):
                succ = list(layers.successors(f, r, x, s))
                if len(succ) > 1:
                    st.reading.add(x)
                for j, (kind, y, b) in enumerate(succ):
                    var = st.sel[x] if len(succ) == 1 else z3.Bool(f"{p}e{s}_{i}_{j}")
                    st.edges.append(Edge(x, kind, y, b, var))
                    into.setdefault(y, []).append(var)
                    if len(succ) > 1:
                        outs.setdefault(x, []).append(var)
            # one target: surely selected (exactly one edge is taken at every step)
            nxt = Step(z3.Int(f"{p}t{s + 1}"), {
                y: z3.BoolVal(True) if len(into) == 1 else z3.Bool(f"{p}s{s + 1}_{i}")
                for i, (y, _vs) in enumerate(sorted(into.items()))})
            self.steps.append(nxt)
            enc.link(self, s, outs, into)
        self._groups: dict[tuple[str, int], dict[int, z3.BoolRef]] = {}

    def domain(self, s: int) -> set[Local]:
        return set(self.steps[min(s, self.depth)].sel)

    def span(self, s: int, x: Local) -> tuple[int, int, int]:
        """(earliest, latest decision time, earliest arrival) of state x at step s."""
        return self.layers.spans[min(s, len(self.layers.spans) - 1)][x]

    def cells(self, s: int) -> dict[int, z3.BoolRef]:
        """Per cell: the state selected at step s stands in it."""
        return self._grouped(s, "c", lambda x: self.enc.f.cell(x.g))

    def heads(self, s: int) -> dict[int, z3.BoolRef]:
        """Per heading: the state selected at step s has it."""
        return self._grouped(s, "h", lambda x: x.head)

    def _grouped(self, s: int, tag: str, key: Callable[[Local], int]
                 ) -> dict[int, z3.BoolRef]:
        """Per value of `key`: the state selected at step s has it (one named Boolean
        each, built once per step and tag)."""
        got = self._groups.get((tag, s))
        if got is None:
            by: dict[int, list[z3.BoolRef]] = {}
            for x, v in self.steps[s].sel.items():
                by.setdefault(key(x), []).append(v)
            got = self._groups[tag, s] = {
                k: self.enc.define(f"{self.p}{tag}{s}_{k}", fast_or(*vs))
                for k, vs in by.items()}
        return got

    def final(self, s: int) -> z3.BoolRef:
        return self.steps[s].where(lambda x: x.mode == FINAL)



class Formula:
    """A formula under construction, as both z3 encodings build one: its constraints,
    named subterms, and the deadline building it must stop at."""

    def __init__(self, deadline: float | None) -> None:
        self.deadline = deadline
        self.constraints: list[z3.BoolRef] = []
        self.defined = 0

    def tick(self) -> None:
        """Building the formula is work too: stop at the deadline (jitter makes it big)."""
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise OutOfTime

    def add(self, *cs: z3.BoolRef | bool) -> None:
        self.constraints.extend(z3.BoolVal(c) if isinstance(c, bool) else c for c in cs)

    def define(self, name: str, term: z3.BoolRef) -> z3.BoolRef:
        """A named Boolean equal to `term` (a constant or a literal is returned as is): a
        subterm many constraints read is then one solver variable, not one copy each."""
        if z3.is_true(term) or z3.is_false(term) or z3.is_const(term) or (
                z3.is_not(term) and z3.is_const(term.arg(0))):
            return term
        self.defined += 1
        v = z3.Bool(f"d{self.defined}_{name}")
        self.add(v == term)
        return v


class Encoding(Formula):
    """The whole fleet's unrolling in one solver, and the property queries over it."""

    def __init__(self, model: Model, f: FleetFacts, layers: dict[str, Layers],
                 depths: dict[str, int], horizon: int, deadline: float | None = None,
                 cells: DurationCells | None = None) -> None:
        super().__init__(deadline)
        self.model = model
        self.cells = cells or DurationCells(f.jitter)
        self.hits: list[Hit] = []
        self.f = f
        self.horizon = horizon
        self.dl = True  # every arithmetic atom a difference of two times (or a bound)
        self.robots = [RobotUnrolling(self, r, layers[r.id], depths[r.id]) for r in f.robots]
        self.big = horizon + 1
        self._window_cache: dict[tuple[int, int], dict[tuple[int, int], tuple[int, int]]] = {}
        self._stand_cache: dict[tuple[int, int], dict[int, tuple[int, int, int, int]]] = {}
        self._cells_cache: dict[int, list[set[int]]] = {}
        self._vis = [set(v) for v in f.vis]
        for u in self.robots:
            self._times(u)
        for u in self.robots:
            self._timing(u)
        for u in self.robots:
            self._decisions(u)
        self.min_valid = z3.Int("min_valid")
        for u in self.robots:
            self.add(z3.Implies(z3.Not(u.final(u.depth)), self.min_valid <= u.steps[u.depth].t))

    # -- per robot ----------------------------------------------------------------------
    def link(self, u: RobotUnrolling, s: int, outs: dict[Local, list[z3.BoolRef]],
             into: dict[Local, list[z3.BoolRef]]) -> None:
        """Step s takes exactly one edge, out of the state it selected (`outs`: the edges
        of each state with more than one; the others' one edge is their selector); the
        state of step s + 1 is the target of that edge (`into`)."""
        st, nx = u.steps[s], u.steps[s + 1]
        for x, vs in outs.items():
            self.add(st.sel[x] == fast_or(*vs))
        if len(st.edges) > 1:
            self.add(z3.AtMost(*[e.var for e in st.edges], 1))
        for y, vs in into.items():
            self.add(nx.sel[y] == fast_or(*vs))

    def _times(self, u: RobotUnrolling) -> None:
        """Each step's time within what the control graph allows for its state."""
        for s, st in enumerate(u.steps):
            if s > 0:
                self.add(st.t >= u.steps[s - 1].t)
            spans = {x: u.span(s, x) for x in st.sel}
            lo = min(v[0] for v in spans.values())
            hi = max(v[1] for v in spans.values())
            self.add(st.t >= lo, st.t <= hi)
            # the same bounds per state: implied, but they let the solver refute a
            # far-fetched timing from the selected state alone
            if len(spans) > 1:
                by_span: dict[tuple[int, int], list[z3.BoolRef]] = {}
                for x, (xlo, xhi, _since) in spans.items():
                    if xlo > lo or xhi < hi:
                        by_span.setdefault((xlo, xhi), []).append(st.sel[x])
                for (xlo, xhi), vs in by_span.items():
                    self.add(z3.Implies(fast_or(*vs), fast_and(st.t >= xlo, st.t <= xhi)))
        self.add(u.steps[0].t == u.phase)

    def _timing(self, u: RobotUnrolling) -> None:
        """Outcome-independent timing variables of each step (kinds come later)."""
        p = u.p
        for s in range(u.depth):
            st, nx = u.steps[s], u.steps[s + 1]
            by_kind: dict[int, list[z3.BoolRef]] = {}
            for e in st.edges:
                by_kind.setdefault(e.kind, []).append(e.var)
            for k in (DONE, MOVE, WAIT, RECOVER, BACK, REPLAN, STUCK, IDLE):
                st.kind[k] = fast_or(*by_kind.get(k, []))
            st.moving = fast_or(st.kind[MOVE], st.kind[BACK])
            moves = [e for e in st.edges if e.kind in (MOVE, BACK)]
            turned: list[z3.BoolRef] = []
            straight: list[z3.BoolRef] = []
            if moves:
                # crossing start and arrival as variables defined per edge, every
                # constraint a difference of two times (the solver's simplex then does
                # difference logic; measured 2-3x faster than tt/tc/jit terms, DESIGN-NOTES)
                st.cs, st.arr, st.ht = (z3.Int(f"{p}{n}{s}") for n in ("cs", "arr", "ht"))
                st.tc = st.arr - st.cs
                by_cross: dict[int, list[z3.BoolRef]] = {}
                by_turn: dict[int, list[z3.BoolRef]] = {}
                for e in moves:
                    turn, cross = self.move_times(u, e)
                    if e.kind == MOVE:
                        (straight if turn == 0 else turned).append(e.var)
                    by_cross.setdefault(cross, []).append(e.var)
                    by_turn.setdefault(turn, []).append(e.var)
                for turn, vs in by_turn.items():
                    self.add(z3.Implies(fast_or(*vs), st.cs - st.t == turn))
                self._durations(st, s, u, by_cross)
                self.add(z3.Implies(z3.Not(st.moving), fast_and(
                    st.ht == st.t, st.cs == st.t, st.arr == st.t)))
            else:
                st.ht = st.t
            st.turned, st.straight = fast_or(*turned), fast_or(*straight)
            # standing intervals (no_collision)
            final = fast_or(st.kind[DONE], st.kind[STUCK], st.kind[IDLE])
            st.sb = z3.Int(f"{p}sb{s}")
            self.add(z3.Implies(final, st.sb == self.big),
                     z3.Implies(fast_and(z3.Not(final), z3.Not(st.moving)), st.sb == nx.t))
            if st.cs is not None:
                self.add(z3.Implies(st.moving, st.sb == st.cs))
        for s, st in enumerate(u.steps):
            prev = u.steps[s - 1] if s > 0 else None
            if prev is None:
                st.sa = z3.IntVal(0)
            elif prev.arr is None:
                st.sa = prev.sa
            else:
                assert prev.sa is not None and prev.moving is not None
                st.sa = z3.Int(f"{p}sa{s}")
                self.add(z3.Implies(prev.moving, st.sa == prev.arr),
                         z3.Implies(z3.Not(prev.moving), st.sa == prev.sa))

    def _durations(self, st: Step, s: int, u: RobotUnrolling,
                   by_cross: dict[int, list[z3.BoolRef]]) -> None:
        """The crossing duration tc = arr - cs (table time +- jitter) and the half event
        ht = cs + (tc + 1) / 2 of a moving step. Every constraint is a difference of two
        times, so the formula stays in difference logic (`dl`): with jitter, one Boolean
        per jitter value (at most JITTER_ENUM of them), else the half event's `2 * ht`."""
        J = self.f.jitter
        assert st.tc is not None and st.ht is not None and st.cs is not None
        half = st.ht - st.cs
        if J == 0:
            for cross, vs in by_cross.items():
                self.add(z3.Implies(fast_or(*vs), fast_and(st.tc == cross,
                                                           half == (cross + 1) // 2)))
            return
        if 2 * J + 1 > JITTER_ENUM:
            self.dl = False
            for cross, vs in by_cross.items():
                self.add(z3.Implies(fast_or(*vs), fast_and(
                    st.tc >= cross - J, st.tc <= cross + J, 2 * half >= st.tc,
                    2 * half <= st.tc + 1)))
            return
        js = [z3.Bool(f"{u.p}jv{s}_{j + J}") for j in range(-J, J + 1)]
        self.add(z3.Implies(st.moving, z3.PbEq([(v, 1) for v in js], 1)))
        for cross, vs in by_cross.items():
            on = fast_or(*vs)
            for j, v in zip(range(-J, J + 1), js, strict=True):
                self.add(z3.Implies(fast_and(on, v), fast_and(
                    st.tc == cross + j, half == (cross + j + 1) // 2)))

    def move_times(self, u: RobotUnrolling, e: Edge) -> tuple[int, int]:
        """(turn, table crossing time) of a move or back-step edge."""
        f, r, x = self.f, u.r, e.src
        if e.kind == MOVE:
            return r.turn[rotation(x.head, f.rdir[x.g])], r.cross[f.rdir[x.g] % 2]
        return 0, r.cross[f.rdir[x.g - 1] % 2]

    def _scan(self, u: RobotUnrolling, s: int) -> z3.ArithRef:
        """The time of the latest scan of robot u at or before step s's time."""
        st = u.steps[s]
        lo, hi = self._t_bounds(u, s)
        sigma = self._scan_instant(u, f"sg{s}", lo - self.f.rate, hi)
        self.add(sigma <= st.t, st.t < sigma + self.f.rate)
        return sigma

    def _scan_instant(self, u: RobotUnrolling, name: str, lo: int, hi: int) -> z3.ArithRef:
        """A variable that is one of u's scan instants phase + k * rate, k with the instant
        in [lo, hi] (as far as the phase range lets one tell): one equality `sigma -
        phase = k * rate` per k, so the solver sees differences of times only."""
        sigma = z3.Int(f"{u.p}{name}")
        self.add(on_scan(self.f, u.phase, sigma, lo, hi))
        return sigma

    def _t_bounds(self, u: RobotUnrolling, s: int) -> tuple[int, int]:
        """Bounds of step s's time, from the control graph's time spans."""
        lo, hi = u.layers.times[min(s, len(u.layers.times) - 1)]
        return lo, hi

    def _perceived(self, v: RobotUnrolling, sigma: z3.ArithRef, sig_lo: int, sig_hi: int,
                   upto: int, relevant: Callable[[int], bool], head: bool = False
                   ) -> list[tuple[z3.BoolRef, int]]:
        """(indicator, q + 1) per candidate step q (-1: none) of robot v whose change is the
        latest at or before `sigma` among v's steps before `upto`: the state after step q
        is then what a scan at sigma perceives (its cell, or with `head` its heading: the
        half event `ht`, the heading change `he`). Steps whose change the asserted time
        bounds place surely before (after) every possible sigma are taken (dropped)
        outright, so only the few steps near the scan are candidates."""
        def taken(q: int) -> z3.BoolRef | bool:
            st = v.steps[q]
            lo, hi = self._ht_bounds(v, q)
            if head:
                # a turn ends at cs, before a scan at that instant; a straight move sets
                # the heading just after (the old 2 * time + 1 convention)
                if hi < sig_lo:
                    return True
                if lo > sig_hi:
                    return False
                if st.cs is None:
                    return False
                assert st.turned is not None and st.straight is not None
                return fast_or(fast_and(st.turned, st.cs <= sigma),
                               fast_and(st.straight, st.cs < sigma))
            assert st.ht is not None
            if hi <= sig_lo:
                return True
            if lo > sig_hi:
                return False
            return st.ht <= sigma

        cands: list[tuple[int, z3.BoolRef | bool]] = [(-1, True)]
        for q in range(upto):
            tk = taken(q)
            if tk is False:
                break
            if tk is True:
                cands = []
            cands.append((q, tk))
        out = []
        for i, (q, tk) in enumerate(cands):
            if not relevant(q + 1):
                continue
            nxt = cands[i + 1][1] if i + 1 < len(cands) else False
            ind = fast_and(tk if isinstance(tk, z3.BoolRef) else z3.BoolVal(tk),
                           z3.Not(nxt) if isinstance(nxt, z3.BoolRef) else z3.BoolVal(not nxt))
            if not z3.is_false(ind):
                out.append((self.define("at", ind), q + 1))
        return out

    def _sigma_bounds(self, u: RobotUnrolling, s: int) -> tuple[int, int]:
        """Bounds of the scan time step s reads (t - rate < sigma <= t)."""
        lo, hi = self._t_bounds(u, s)
        return lo - self.f.rate + 1, hi

    def _ht_bounds(self, u: RobotUnrolling, q: int) -> tuple[int, int]:
        """Bounds of step q's change time `ht` (and of `he` / 2, up to one), implied by the
        asserted bounds of t: t <= ht <= t + turn + (crossing + jitter + 1) / 2."""
        lo, hi = self._t_bounds(u, q)
        r = u.r
        return lo, hi + max(r.turn) + (max(r.cross) + self.f.jitter + 1) // 2 + 1

    def _neighbourhood(self, u: RobotUnrolling, s: int) -> set[int]:
        """Cells whose occupant can block step s (lane of the next move, or the cell behind),
        for the states with more than one outcome (the others do not read the record)."""
        out: set[int] = set()
        for x in u.steps[s].reading:
            if x.mode in (INIT, READY, WAITING):
                out.update(lane_cells(self.f, u.r, x.g))
            elif x.g > 0:
                out.add(self.f.cell(x.g - 1))
        return out

    def _record(self, u: RobotUnrolling, s: int, v: RobotUnrolling, sigma: z3.ArithRef,
                near_cells: set[int]) -> dict[int, z3.BoolRef]:
        """Per cell of `near_cells`: robot v's perceived cell at sigma is that cell."""
        f = self.f
        cached = self._cells_cache.get(v.r.k)
        if cached is None:
            cached = [{f.cell(x.g) for x in v.steps[q].sel} for q in range(v.depth + 1)]
            self._cells_cache[v.r.k] = cached
        sig_lo, sig_hi = self._sigma_bounds(u, s)
        cands = self._perceived(v, sigma, sig_lo, sig_hi, v.depth,
                                lambda q: bool(cached[q] & near_cells))
        return _at_scan(cands, v.cells, near_cells)

    def _decisions(self, u: RobotUnrolling) -> None:
        f = self.f
        for s in range(u.depth):
            self.tick()
            st, nx = u.steps[s], u.steps[s + 1]
            deciding = [x for x in st.sel if x.mode != FINAL]
            sigma = self._scan(u, s) if deciding else st.t
            if st.reading:
                self._guards(u, s, sigma)
            # next time, by kind of step (one implication per kind, not per edge)
            groups: dict[str, list[z3.BoolRef]] = {"move": [], "back": [], "scan": [],
                                                   "now": []}
            for e in st.edges:
                groups["move" if e.kind == MOVE else "back" if e.kind == BACK
                       else "scan" if e.kind == WAIT or (e.kind == REPLAN and f.scan_first)
                       else "now"].append(e.var)
            if f.scan_first and groups["move"]:
                assert st.arr is not None
                lo, hi = self._t_bounds(u, s + 1)
                arrival = self._scan_instant(u, f"ma{s}", lo, hi)
                self.add(z3.Implies(fast_or(*groups["move"]), fast_and(
                    nx.t == arrival, arrival >= st.arr, arrival - f.rate < st.arr)))
            elif groups["move"]:
                groups["back"] += groups["move"]
            if groups["back"]:
                assert st.arr is not None
                self.add(z3.Implies(fast_or(*groups["back"]), nx.t == st.arr))
            if groups["scan"]:
                self.add(z3.Implies(fast_or(*groups["scan"]), nx.t == sigma + f.rate))
            if groups["now"]:
                self.add(z3.Implies(fast_or(*groups["now"]), nx.t == st.t))

    def _guards(self, u: RobotUnrolling, s: int, sigma: z3.ArithRef) -> None:
        """The record decides the edge of every state with more than one outcome: a move
        (back step) iff no robot is recorded in its lane (the cell behind)."""
        f = self.f
        st = u.steps[s]
        near_cells = self._neighbourhood(u, s)
        recs = [self._record(u, s, v, sigma, near_cells) for v in self.robots if v is not u]
        recorded = {c: fast_or(*[rc[c] for rc in recs if c in rc])
                    for c in near_cells if any(c in rc for rc in recs)}
        seen: dict[int, z3.BoolRef] = {}
        if recorded:
            sig_lo, sig_hi = self._sigma_bounds(u, s)
            # the robot's own perceived cell and heading at sigma, one Boolean each
            by_cell = _at_scan(self._perceived(u, sigma, sig_lo, sig_hi, s, lambda q: True),
                               u.cells)
            by_head = _at_scan(self._perceived(u, sigma, sig_lo, sig_hi, s, lambda q: True,
                                               head=True), u.heads)
            seen = seen_cells(recorded, by_cell, by_head, self._vis, f.width, self.define)

        def any_seen(cells: Iterable[int]) -> z3.BoolRef:
            return fast_or(*[seen[c] for c in cells if c in seen])

        for e in st.edges:
            x = e.src
            if x not in st.reading:
                continue
            if x.mode in (INIT, READY, WAITING):
                blocked = any_seen(lane_cells(self.f, u.r, x.g))
                self.add(z3.Implies(e.var, blocked if e.kind in (WAIT, RECOVER)
                                    else z3.Not(blocked)))
            else:
                occupied = any_seen([f.cell(x.g - 1)]) if x.g > 0 else z3.BoolVal(False)
                self.add(z3.Implies(e.var, z3.Not(occupied) if e.kind == BACK else occupied))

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
                terms.append(fast_and(st.at(bad), when <= self.horizon,
                                    self.covered_by(when)))
        return fast_or(*terms) if terms else z3.BoolVal(False)

    def coverage(self) -> dict[str, z3.BoolRef]:
        """Per robot: some run leaves it unrolled short of the horizon."""
        out = {}
        for u in self.robots:
            last = u.steps[u.depth]
            out[u.r.id] = fast_and(z3.Not(u.final(u.depth)), last.t <= self.horizon)
        return out

    def no_collision(self) -> z3.BoolRef:
        """Some pair of robots that can meet collides: one disjunction over the pairs.
        Asked as one query, not one pair at a time: measured on random-32-32-10-n4's
        second round (depths 7/12/25/48, 257,903 constraints), 13.4 s for the whole Or
        against 8.6 + 16.8 + 9.0 s for its three pairs (each re-preprocesses the whole
        unrolling). With the integer-state encoding before it was the other way round."""
        self.hits = []  # re-tested by `spurious`: the terms are over the cells' hulls
        terms: list[z3.BoolRef] = []
        col = self.f.collision
        for ia in range(len(self.robots)):
            for ib in range(ia + 1, len(self.robots)):
                terms += self._pair(self.robots[ia], self.robots[ib], col.distance2[ia][ib])
        return fast_or(*terms)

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
        assert st.tc is not None
        if cell[0] <= base - self.f.jitter and cell[1] >= base + self.f.jitter:
            return z3.BoolVal(True)
        return st.tc == cell[0] if cell[0] == cell[1] else fast_and(st.tc >= cell[0],
                                                                      st.tc <= cell[1])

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
        # by cell, so each move is paired only with what is within reach of it
        moves_by_b = [_by_cell(ms, lambda m: xy(m[0])) for ms in moves_b]
        stand_by = {a.r.id: [_by_cell(gs, xy) for gs in stand_a],
                    b.r.id: [_by_cell(gs, xy) for gs in stand_b]}
        # standing at the start, too close
        (ax, ay), (bx, by) = xy(a.r.start_g), xy(b.r.start_g)
        if still_collides((bx - ax, by - ay), d2):
            out.append(z3.BoolVal(True))
            return out

        memo: dict[tuple[str, int, int, int], z3.BoolRef] = {}

        def crossing(u: RobotUnrolling, s: int, g: int, g2: int) -> z3.BoolRef:
            got = memo.get((u.r.id, s, g, g2))  # one term per move, shared by its pairs
            if got is None:
                got = memo[u.r.id, s, g, g2] = fast_or(*u.steps[s].moves().get((g, g2), []))
            return got

        # both crossing
        for sa in range(a.depth):
            for sb in range(b.depth):
                if not moves_a[sa] or not moves_b[sb]:
                    continue
                sta, stb = a.steps[sa], b.steps[sb]
                assert sta.cs is not None and stb.cs is not None
                delta = stb.cs - sta.cs
                when = fast_and(sta.cs <= h, stb.cs <= h, self.covered_by(sta.t, stb.t))
                cands = []
                for ga, ga2 in moves_a[sa]:
                    pa, pa2 = xy(ga), xy(ga2)
                    uvec = (pa2[0] - pa[0], pa2[1] - pa[1])
                    base_a = self._base(a, ga, ga2)
                    for gb, gb2 in _around(moves_by_b[sb], pa, r1):
                        pb, pb2 = xy(gb), xy(gb2)
                        e = (pb[0] - pa[0], pb[1] - pa[1])
                        if not self._meet(a, sa, (ga, ga2), b, sb, (gb, gb2)):
                            continue
                        self.tick()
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
        for (u, v, moves_u) in ((a, b, moves_a), (b, a, moves_b)):
            for su in range(u.depth):
                if not moves_u[su]:
                    continue
                stu = u.steps[su]
                assert stu.cs is not None and stu.arr is not None
                lo_u = min(w[0] for w in self._windows(u, su).values())
                hi_u = max(w[1] for w in self._windows(u, su).values())
                for sv in range(v.depth + 1):
                    # no standing segment of this step meets any crossing window of su
                    if not any(lo_u <= max(w[1], w[3]) and hi_u >= min(w[0], w[2])
                               for w in self._stands(v, sv).values()):
                        continue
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
                        for gv in _around(stand_by[v.r.id][sv], pu, r2):
                            pv = xy(gv)
                            e = (pv[0] - pu[0], pv[1] - pu[1])
                            if not self._passes(u, su, (gu, gu2), v, sv, gv):
                                continue
                            self.tick()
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
                        # in the crossing's clock: c0 = max(lo_t, cs) - cs is the start of
                        # the overlap, c1 = min(hi_t, arr, h) - cs its end; the comparisons
                        # below are the same, spelled out per argument of max and min (no
                        # ite terms)
                        c0 = zmax(lo_t, stu.cs) - stu.cs
                        c1 = zmin(zmin(hi_t, stu.arr), z3.IntVal(h)) - stu.cs
                        ends = (hi_t, stu.arr, z3.IntVal(h))
                        when = fast_and(*[a <= b for a in (lo_t, stu.cs) for b in ends],
                                        self.covered_by(stu.t, commit))
                        memo_w: dict[tuple[str, int], z3.BoolRef] = {}  # one atom per end
                        alts = []
                        for gu, gu2, gv, skey, base_u, uvec, e, wins in cands:
                            guard = fast_and(crossing(u, su, gu, gu2),
                                             stv.at({gv}))
                            alts.append(fast_and(guard, fast_or(*[
                                fast_and(self._in_cell(stu, base_u, cu),
                                         _meets(lo_t, stu.cs, ends, wlo, whi, memo_w))
                                for cu, (wlo, whi) in wins if whi >= 0])))
                            self.hits.append(Hit(skey, fast_and(guard, when), uvec, None, e, d2,
                                                 (stu, base_u), None, None, (c0, c1)))
                        out.append(fast_and(fast_or(*alts), when))
        return out

    def spurious(self, m: z3.ModelRef) -> list[tuple[Hit, tuple[int, ...]]]:
        return spurious_hits(self.hits, self.cells, m)


T = TypeVar("T")
K = TypeVar("K")


def seen_cells(recorded: dict[int, z3.BoolRef], own: dict[int, z3.BoolRef],
               heads: dict[int, z3.BoolRef], vis: list[set[tuple[int, int]]], width: int,
               define: Callable[[str, z3.BoolRef], z3.BoolRef]) -> dict[int, z3.BoolRef]:
    """Per recorded cell: the scan saw the robot recorded there — recorded, and visible
    from the scanning robot's own cell and heading at the scan (`own`, `heads`: one
    term per cell, per heading; `vis[h]`: the offsets visible with heading h)."""
    own_at = [(c % width, c // width, define("own", v)) for c, v in own.items()]
    head_at = [(h, define("head", v)) for h, v in heads.items()]
    out = {}
    for c, rec in recorded.items():
        cx, cy = c % width, c // width
        terms = []
        for h, hv in head_at:
            cells = [ov for ox, oy, ov in own_at if (cx - ox, cy - oy) in vis[h]]
            if cells:
                terms.append(fast_and(hv, fast_or(*cells)))
        out[c] = define("seen", fast_and(rec, fast_or(*terms)))
    return out


def spurious_hits(hits: list[Hit], cells: DurationCells, m: z3.ModelRef
                  ) -> list[tuple[Hit, tuple[int, ...]]]:
    """The collision candidates the model uses only through a duration cell's hull: each
    with the durations to isolate. Empty: the model's collision (if any) is exact."""
    def val(e: z3.ArithRef) -> int:
        return int(m.eval(e, model_completion=True).as_long())

    out: list[tuple[Hit, tuple[int, ...]]] = []
    for hit in hits:
        if not z3.is_true(m.eval(hit.guard, model_completion=True)):
            continue
        durations = hit.durations(val)
        bases = [base for _st, base in hit.sides()]
        got = [cells.cell(hit.key, axis, bases[axis], d) for axis, d in enumerate(durations)]
        if not hit.collides(got, val):
            continue
        if hit.collides([(d, d) for d in durations], val):  # one-duration hull: exact
            return []
        out.append((hit, durations))
    return out


def trees_free(f: FleetFacts) -> bool:
    """Every route position of every robot's route tree is a free cell (then no run
    leaves free space: positions change only along the tree)."""
    return all(f.free[f.cell(g)] for r in f.robots for route in r.routes
               for g in range(f.rbase[route], f.rbase[route] + f.rlen[route]))


def prove_free_space(f: FleetFacts, verdicts: dict[str, PropertyVerdict],
                     open_props: list[str]) -> None:
    """in_free_space, if it is open, proved from the route trees alone (`trees_free`)
    and taken off `open_props`; in place."""
    if "in_free_space" in open_props and trees_free(f):
        verdicts["in_free_space"] = PropertyVerdict(
            "in_free_space", "proved", None, "forever", detail="proved: every cell of "
            "every robot's route tree is free, and a robot stands only on its tree")
        open_props.remove("in_free_space")


def livelock_verdict(f: FleetFacts, deadline: float | None) -> PropertyVerdict:
    """no_livelock from the robots' control graphs: acyclic means no cycle exists."""
    graphs = {r.id: explore(f, r, 0, graph=True, deadline=deadline) for r in f.robots}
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


def _at_scan(cands: list[tuple[z3.BoolRef, int]],
             table: Callable[[int], dict[int, z3.BoolRef]],
             keep: set[int] | None = None) -> dict[int, z3.BoolRef]:
    """Per value (a cell, a heading; only those in `keep` if given): what a scan
    perceives has it — some candidate step's indicator (`Encoding._perceived`) and the
    state after that step having it (`table`, e.g. RobotUnrolling.cells)."""
    out: dict[int, list[z3.BoolRef]] = {}
    for ind, q in cands:
        for k, at in table(q).items():
            if keep is None or k in keep:
                out.setdefault(k, []).append(fast_and(ind, at))
    return {k: fast_or(*ts) for k, ts in out.items()}


def _meets(lo_t: z3.ArithRef, cs: z3.ArithRef, ends: tuple[z3.ArithRef, ...], wlo: int,
           whi: int, memo: dict[tuple[str, int], z3.BoolRef]) -> z3.BoolRef:
    """The overlap [max(lo_t, cs), min(ends)] - cs meets the still window [wlo, whi],
    spelled out per argument of max and min (no ite terms); one atom per window end."""
    if ("hi", whi) not in memo:
        memo["hi", whi] = lo_t - cs <= whi
    if ("lo", wlo) not in memo:
        memo["lo", wlo] = fast_and(*[b - cs >= wlo for b in ends])
    return fast_and(memo["hi", whi], memo["lo", wlo])


def _by_cell(items: Iterable[T], cell: Callable[[T], K]) -> dict[K, list[T]]:
    out: dict[K, list[T]] = {}
    for it in items:
        out.setdefault(cell(it), []).append(it)
    return out


def _around(index: dict[tuple[int, int], list[T]], p: tuple[int, int], r: int
            ) -> Iterator[T]:
    """The items of `index` in cells at most r from p (per axis)."""
    if len(index) < (2 * r + 1) ** 2:
        for (x, y), items in index.items():
            if abs(x - p[0]) <= r and abs(y - p[1]) <= r:
                yield from items
        return
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            yield from index.get((p[0] + dx, p[1] + dy), ())


class Crossing(Protocol):
    """What a collision candidate reads of a crossing: its duration term."""

    @property
    def tc(self) -> z3.ArithRef | None: ...


@dataclass
class Hit:
    """One collision candidate of the no_collision term, as the exact re-test needs it."""

    key: tuple[object, ...]
    guard: z3.BoolRef  # both moves (or the move and the standing cell), and covered
    u: tuple[int, int]
    v: tuple[int, int] | None  # None: the other robot stands still
    e: tuple[int, int]
    d2: object
    a: tuple[Crossing, int]  # the crossing (a step, a move) and its base duration
    b: tuple[Crossing, int] | None
    delta: z3.ArithRef | None
    clocks: tuple[z3.ArithRef, z3.ArithRef] | None = None  # (c0, c1) past a standing robot

    def sides(self) -> list[tuple[Crossing, int]]:
        return [self.a] if self.b is None else [self.a, self.b]

    def durations(self, val: Callable[[z3.ArithRef], int]) -> tuple[int, ...]:
        """The crossing durations a model gives the candidate's moves."""
        out = []
        for st, _base in self.sides():
            assert st.tc is not None
            out.append(val(st.tc))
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


class Refinable(Protocol):
    """An encoding whose no_collision models can be re-tested exactly (`spurious`)."""

    def spurious(self, m: z3.ModelRef) -> list[tuple[Hit, tuple[int, ...]]]: ...

    def tick(self) -> None: ...


class SolverCalls:
    """What both z3 encodings' engines share: one fresh solver per query, and the jitter
    hulls' refinement loop."""

    calls: int
    solver_s: float
    dl: bool  # the current formula is in difference logic
    cells: DurationCells
    progress: Callable[[str], None]

    def _check(self, base: list[z3.BoolRef], term: z3.BoolRef, deadline: float | None
               ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        """sat/unsat of `term` under `base` (None: out of time), and the solver."""
        solver = z3.SolverFor("QF_LIA")
        if self.dl:  # the dense difference-logic solver: measured 3-5x faster (DESIGN-NOTES)
            solver.set("arith.solver", 3)
        if z3.is_false(term):
            return z3.unsat, solver
        if deadline is not None and deadline <= time.monotonic():
            return None, solver
        solver.add(*base)
        solver.add(term)
        if deadline is not None:  # after the adds: 100k constraints take seconds to add
            left = deadline - time.monotonic()
            if left <= 0:
                return None, solver
            solver.set("timeout", max(1, int(left * 1000)))
        self.calls += 1
        ts = time.perf_counter()
        r = solver.check()
        self.solver_s += time.perf_counter() - ts
        return (None if r == z3.unknown else r), solver

    def _refined(self, enc: Refinable, base: list[z3.BoolRef], term: z3.BoolRef,
                 rebuild: Callable[[], z3.BoolRef], deadline: float | None
                 ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        """`_check` of a no_collision term, refined until its model's collision is exact
        (the cells of the durations it used only through a hull are cut, the term rebuilt
        by `rebuild`)."""
        r, solver = self._check(base, term, deadline)
        while r == z3.sat:
            spurious = enc.spurious(solver.model())
            if not spurious:
                break
            for hit, durations in spurious:
                for axis, d in enumerate(durations):
                    self.cells.isolate(hit.key, axis, d)
            self.progress(f"  no_collision: {len(spurious)} collision(s) only in a jitter "
                          f"hull; {self.cells.refinements} duration cut(s) so far, again")
            enc.tick()
            r, solver = self._check(base, rebuild(), deadline)
        return r, solver


class TimestampBmc(SolverCalls):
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
        self.dl = False  # the current formula is in difference logic
        self.spent: dict[str, float] = {}  # seconds per property query, this round

    def check_until(self, bound: int | None = None, timeout: float | None = None) -> CheckResult:
        t0 = time.monotonic()
        deadline = t0 + timeout if timeout else None
        f = self.facts
        verdicts: dict[str, PropertyVerdict] = {}
        open_props = [p for p in self.props]
        prove_free_space(f, verdicts, open_props)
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
        last_cost = 0.0  # what the last round spent on the properties still open
        while open_props and not stopped:
            rounds += 1
            tb = time.monotonic()
            if deadline is not None and deadline - tb < ROUND_GROWTH * last_cost:
                # a deeper round costs more than the last: it would end out of time, with
                # nothing decided (differential seed 31: 2.4 s left after a round that
                # spent 1.6 s on what is still open, and the next one timed out)
                stopped = "timeout"
                self.progress(f"z3 timestamps: {deadline - tb:.1f} s left, the next round "
                              f"needs more than {last_cost:.1f} s")
                break
            self.spent = {}
            try:
                # states past the horizon frozen: a robot whose every state is final or
                # past it within its depth needs no deeper unrolling
                layers = explore_fleet(f, {r.id: depths[r.id] + 1 for r in f.robots},
                                       deadline, cut=self.horizon)
                depths = {k: min(v, len(layers[k].states) - 1) for k, v in depths.items()}
                enc = Encoding(self.model, f, layers, depths, self.horizon, deadline,
                               self.cells)
                queries = self._queries(enc, open_props)
                self.dl = enc.dl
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
            cheap = [q for q in queries if q.name != "no_collision"]
            last = [q for q in queries if q.name == "no_collision"]
            starved = []
            for k, q in enumerate(cheap):
                if q.name not in open_props:  # answered by an earlier counterexample's run
                    continue
                tq = time.monotonic()
                self._ask(enc, q, None if deadline is None else
                          tq + (deadline - tq) / (len(queries) - k + 1),
                          verdicts, open_props, starved, deadline)
            if not open_props or (starved and set(starved) >= set(open_props)):
                stopped = "timeout" if starved else stopped
                break
            # one query for all robots: unsat = every run covered to the horizon; a model
            # names the robots that ran short in it (others, if any, show next round). It
            # comes before no_collision, which then may use all the time left when this
            # is the last round (measured on random-32-32-10-n4: no_collision needs 33 s
            # there, more than the share it had when asked before coverage)
            cov = enc.coverage()
            tq = time.monotonic()
            r, cov_solver = self._check(base, fast_or(*cov.values()), None if deadline is None
                                        else tq + (deadline - tq) / (1 + len(last)))
            self.progress(f"  coverage: {r} in {time.monotonic() - tq:.2f} s")
            for q in last:
                if q.name not in open_props:
                    continue
                tq = time.monotonic()
                self._ask(enc, q, None if deadline is None else deadline if r == z3.unsat
                          else tq + (deadline - tq) / 2, verdicts, open_props, starved,
                          deadline)
            if starved or r is None:
                stopped = "timeout"
            # a query that ran out of time does not waste the others' answers: with the
            # coverage query unsat every unsat one holds for the horizon
            if r == z3.unsat:
                covered = True
                break
            if stopped or not open_props:
                break
            last_cost = time.monotonic() - tb - sum(t for p, t in self.spent.items()
                                                    if p not in open_props)
            model = cov_solver.model()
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

    def _ask(self, enc: Encoding, q: Query, share: float | None,
             verdicts: dict[str, PropertyVerdict], open_props: list[str],
             starved: list[str], deadline: float | None) -> None:
        """One property query of a round: a model is a counterexample (replayed, then
        run on to the horizon, which may answer others by `deadline`), out of time is
        noted as starved."""
        tq = time.monotonic()
        r, solver = self._solve(enc, enc.constraints, q, share)
        self.spent[q.name] = time.monotonic() - tq
        self.progress(f"  {q.name}: {r} in {self.spent[q.name]:.2f} s")
        if r is None:
            starved.append(q.name)
        elif r == z3.sat:
            found = self._counterexample(enc, solver.model(), q.name,
                                         {u.r.id: u.depth for u in enc.robots})
            record_counterexample(self.model, found, verdicts, open_props, self.horizon,
                                  ENGINE, deadline)

    def _livelock(self, deadline: float | None) -> PropertyVerdict:
        return livelock_verdict(self.facts, deadline)

    def _start_depth(self, r: RobotFacts) -> int:
        f = self.facts
        route0 = next(rt for rt in r.routes if f.rbase[rt] == r.start_g)
        return f.rlen[route0] + 3

    def _queries(self, enc: Encoding, props: list[str]) -> list[Query]:
        make = {"no_stuck": enc.no_stuck, "all_reach": enc.all_reach,
                "in_free_space": enc.in_free_space}
        out = []
        for p in props:
            out.append(Query(p, enc.no_collision() if p == "no_collision" else make[p]()))
        return out

    def _solve(self, enc: Encoding, base: list[z3.BoolRef], q: Query, deadline: float | None
               ) -> tuple[z3.CheckSatResult | None, z3.Solver]:
        if q.name != "no_collision":
            return self._check(base, q.term, deadline)
        return self._refined(enc, base, q.term, enc.no_collision, deadline)

    def _counterexample(self, enc: Encoding, m: z3.ModelRef, name: str,
                        depths: dict[str, int]) -> PropertyVerdict:
        """The model's choices (phases, jitter, back-off), re-run in the interpreter."""
        def val(e: z3.ArithRef) -> int:
            return int(m.eval(e, model_completion=True).as_long())

        choices: list[Choice] = []
        f = self.facts
        for u in enc.robots:
            if u.free_phase:
                choices.append(Choice(0, u.r.scanner, "phase",
                                      {"ph": val(u.phase) // f.phase_step}))
            for st in u.steps[:u.depth]:
                t = val(st.t)
                if t > self.horizon:
                    break
                for e in st.edges:
                    if f.jitter and e.kind in (MOVE, BACK) and z3.is_true(
                            m.eval(e.var, model_completion=True)):
                        assert st.tc is not None
                        j = val(st.tc) - enc.move_times(u, e)[1]
                        choices.append(Choice(t, u.r.controller, "decide-move"
                                              if e.kind == MOVE else "back-step", {"j": j}))
                    if e.kind == RECOVER and z3.is_true(m.eval(e.var, model_completion=True)):
                        choices.append(Choice(t, u.r.controller, "recover", {"b": e.choice}))
        return replay_counterexample(self.model, name, max(depths.values()), choices,
                                     self.horizon, ENGINE)


__all__ = ["ENGINE", "SUPPORTED", "TimestampBmc", "DIRECTIONS"]
