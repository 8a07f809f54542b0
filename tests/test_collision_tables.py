"""no_collision as model data (tamodel.model.collision_tables) against the exact oracle.

At every delay of seeded random runs the model's per-pair predicate (window tables
and Window atoms, read in integer arithmetic) must flag every pair that the exact
rational segment test finds colliding in that delay, and for a pair that is not two
crossing robots nothing else: there the windows are exact per delay. Two crossing
robots are flagged for their whole overlap (their clock difference is constant), so
a flag there must be followed by a contact before either crossing ends.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from tamodel.model.compiled import CompiledNetwork, State
from tamodel.model.expr import Clock, Const, Var, Window
from tamodel.model.model import NoCollision
from tamodel.model.network import ClockDecl, LazyValues, Network
from tamodel.properties import PropertyChecker
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import RandomChooser
from tamodel.system import RobotSystem, build_system

ROOT = Path(__file__).resolve().parent.parent


@cache
def system(name: str) -> RobotSystem:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))


def _delays(sys_: RobotSystem, seed: int) -> list[tuple[State, int]]:
    """(state, delay) after every instant of one seeded run, to the horizon."""
    model = sys_.model
    cn = model.compiled
    chooser = RandomChooser(seed)
    names = [p.name for p in model.network.processes]
    out = []
    s = cn.initial()
    while s.time <= model.horizon:
        (s, _), = cn.instant(s, lambda st, k, options: [chooser.choose(
            st.time, names[k], options[0][0].edge.label, options[0][0].select_names,
            [v for _, v in options])])
        d = cn.max_delay(s)
        out.append((s, d or 0))
        if d is None:
            break
        s = cn.delay(s, d)
    return out


@pytest.mark.parametrize("name,seeds", [
    ("small-merge", range(2)),
    ("small-stale", range(2)),
    ("small-merge-any", range(24, 28)),
    ("corridor-headon", range(2)),
    ("merge-2", range(3)),
    ("thesis-nonworking-noisy", range(3)),  # jitter: lazy tables, 800 geometries
    ("thesis-working", range(1)),
])
def test_the_predicate_flags_what_the_exact_test_finds(name: str, seeds: range) -> None:
    sys_ = system(name)
    model = sys_.model
    cn = model.compiled
    checker = PropertyChecker(model, cn)
    collisions = model.prop("no_collision")
    assert isinstance(collisions, NoCollision)
    crossing = [cn.function(b.crossing) for b in collisions.bodies]
    contacts = flags = 0
    for seed in seeds:
        # per pair, while both cross the same moves: was it flagged, did it touch
        episode: dict[tuple[int, int], list[bool]] = {}
        for s, d in _delays(sys_, seed):
            for a, b, bad in checker.pairs:
                flagged = bool(bad(s.v, s.c, s.loc, d))
                hit = checker.exact_collision(s, d, [(a, b)]) is not None
                both = crossing[a](s.v, s.c, s.loc) and crossing[b](s.v, s.c, s.loc)
                assert flagged or not hit, (name, seed, s.time, a, b, "missed contact")
                contacts += hit
                flags += flagged
                if both:
                    seen = episode.setdefault((a, b), [False, False])
                    seen[0] |= flagged
                    seen[1] |= hit
                    continue
                assert flagged == hit, (name, seed, s.time, a, b)
                was = episode.pop((a, b), None)
                assert was is None or was[0] == was[1], (
                    f"{name} seed {seed}: {a},{b} crossing together up to {s.time} ms: "
                    f"flagged {was[0]}, touched {was[1]}")
    if name in ("small-merge", "small-stale", "small-merge-any", "thesis-nonworking-noisy"):
        assert contacts and flags


@pytest.mark.xdist_group("thesis-nonworking-noisy")  # the worker that builds it
def test_window_tables_are_lazy_and_bounded() -> None:
    net = system("thesis-nonworking-noisy").network
    windows = {t.name: t for t in net.tables if t.name.startswith(("CW", "SW"))}
    assert windows and all(isinstance(t.values, LazyValues) for t in windows.values())
    cw = windows["CWLO_0"]
    assert len(cw.values) > 10**6  # every pair of 808 geometries: too many to build
    assert isinstance(cw.values, LazyValues) and len(cw.values.known) < len(cw.values)
    assert cw.lo is not None and cw.hi is not None


def _network() -> Network:
    return Network("w", (), (ClockDecl("x"),), (), (), ())


@pytest.mark.parametrize("lo,hi,c,d,expected", [
    (10, 20, 0, 9, False),   # the delay ends before the window opens
    (10, 20, 0, 10, True),   # reaches it
    (10, 20, 20, 5, True),   # starts on its last ms
    (10, 20, 21, 5, False),  # starts after it
    (11, 10, 9, 3, True),    # an empty integer window: only a delay spanning it collides
    (11, 10, 10, 0, False),  # a state on its own never touches it
])
def test_a_window_atom_reads_the_delay_that_follows(lo: int, hi: int, c: int, d: int,
                                                    expected: bool) -> None:
    cn = CompiledNetwork(_network())
    atom = Window(Clock("x"), Const(lo), Const(hi))
    fn = cn.function(atom, delay=True)
    assert bool(fn([], [c], [], d)) == expected
    state_only = cn.function(atom)
    assert bool(state_only([], [c], [])) == (lo <= c <= hi)


def _placer(sys_: RobotSystem):  # type: ignore[no-untyped-def]
    """A function that builds a state with robots 0 and 1 placed and moving as asked."""
    model = sys_.model
    cn = model.compiled
    collisions = model.prop("no_collision")
    assert isinstance(collisions, NoCollision)
    bodies = collisions.bodies

    def slot(var: object) -> int:
        assert isinstance(var, (Var, Clock)) and isinstance(var.index, Const)
        table = cn.var_slot if isinstance(var, Var) else cn.clock_slot
        return table[var.name][0] + var.index.value

    def place(moves: list[tuple[tuple[int, int], tuple[int, int] | None, int, int]]) -> State:
        s = cn.initial()
        for k, (cell, step, t, clock) in enumerate(moves):
            body, view = bodies[k], model.robots[k]
            p = cn.proc_index[view.mover]
            s.v[slot(body.source[0])], s.v[slot(body.source[1])] = cell
            end = cell if step is None else (cell[0] + step[0], cell[1] + step[1])
            s.v[slot(body.target[0])], s.v[slot(body.target[1])] = end
            s.v[slot(body.duration)] = t
            s.c[slot(body.clock)] = clock
            s.loc[p] = cn.loc_index[p]["Idle" if step is None else "Crossing2"]
        return s

    return place


@pytest.mark.xdist_group("thesis-working")  # the worker that builds it
def test_the_predicate_is_exact_on_every_geometry_of_a_pair() -> None:
    """Robots 0 and 1 of thesis-working placed at every offset, in every move geometry
    their route trees have, at sampled clocks: the predicate of the pair against the
    exact test (per delay, or over the whole overlap when both cross)."""
    sys_ = system("thesis-working")
    model = sys_.model
    checker = PropertyChecker(model, model.compiled)
    a, b, bad = checker.pairs[0]
    assert (a, b) == (0, 1)
    collisions = model.prop("no_collision")
    assert isinstance(collisions, NoCollision)
    geos = [sorted({(m.step, m.ms_lo) for m in body.moves})
            for body in collisions.bodies[:2]]
    place = _placer(sys_)
    home = (20, 20)
    checked = hits = 0
    offsets = [(x, y) for x in range(-3, 4) for y in range(-3, 4)]
    for ex, ey in offsets:
        other = (home[0] + ex, home[1] + ey)
        s = place([(home, None, 1, 0), (other, None, 1, 0)])
        assert bool(bad(s.v, s.c, s.loc, 5)) == (checker.exact_collision(s, 5, [(0, 1)])
                                                   is not None)
        for mover in (0, 1):
            for step, t in geos[mover]:
                for c in sorted({0, 1, t // 3, t // 2, t - 1, t}):
                    for d in sorted({0, 1, (t - c) // 2, t - c}):
                        cells = [(home, step, t, c), (other, None, 1, 0)]
                        if mover == 1:
                            cells = [(home, None, 1, 0), (other, step, t, c)]
                        s = place(cells)
                        want = checker.exact_collision(s, d, [(0, 1)]) is not None
                        assert bool(bad(s.v, s.c, s.loc, d)) == want, (mover, step, t, c, d,
                                                                        ex, ey)
                        checked += 1
                        hits += want
        for (ua, ta) in geos[0]:
            for (ub, tb) in geos[1]:
                for delta in sorted({-tb, -tb // 2, -1, 0, 1, ta // 3, ta // 2, ta}):
                    start = max(0, delta)  # a's clock when both begin to cross together
                    length = min(ta, tb + delta) - start
                    s = place([(home, ua, ta, start), (other, ub, tb, start - delta)])
                    want = checker.exact_collision(s, length, [(0, 1)]) is not None
                    # the flag is the same at any moment of the overlap
                    mid = place([(home, ua, ta, start + length // 2),
                                 (other, ub, tb, start + length // 2 - delta)])
                    assert bool(bad(mid.v, mid.c, mid.loc, 0)) == want, (ua, ta, ub, tb, delta,
                                                                          ex, ey)
                    checked += 1
                    hits += want
    assert checked > 5000 and hits > 100
