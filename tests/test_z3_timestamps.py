"""Z3 with symbolic time (tamodel.engines.timestamps, paths) against the explicit engine.

The differential test draws seeded random small scenarios — two or three robots in a
room, with `phase: any` and/or move jitter, so that the choice tree has many runs — and
asks the explicit engine and both z3 engines (the step unrolling and the paths through
the timed control graphs) every property: wherever both decide, the verdicts must be equal,
and every z3 counterexample is replayed by the interpreter inside the engine (an
EngineError otherwise). The scenarios are plain `random.Random(seed)` draws, so a
failure names its seed.

The explicit side runs first, with a state budget (EXPLICIT_STATES, a count, not a
clock): a draw whose runs exceed it is replaced, not compared (z3 is not asked; the
test checks only that what is left unknown says the budget ended it). About one
draw in eight exceeds it, and those few cost most of the explicit engine's time (one
took 77,000 states and 13 s); with 12 more draws (66 instead of 54) the test compares
more verdicts than before, of both kinds, in half the time (docs/performance.md,
"Session 2026-12-17c").

The seeds are dealt into GROUPS interleaved groups (seed % GROUPS), each an xdist group
(one worker, in order) with its own tally test after it: each group must reach its
share of the thresholds (rounded up), so the whole run reaches at least the old
whole-run thresholds, and the groups run in parallel on the suite's workers.
"""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import pytest
import yaml

from tamodel.engines.dispatch import check
from tamodel.engines.local import explore
from tamodel.engines.paths import PathBmc
from tamodel.engines.robot_facts import StructureError, robot_facts
from tamodel.engines.timestamps import TimestampBmc
from tamodel.errors import InputError
from tamodel.scenario_loader import load_scenario
from tamodel.system import build_system

ROOT = Path(__file__).resolve().parent.parent
ROOM = (
    "@@@@@@@@@",
    "@.......@",
    "@..@@...@",
    "@.......@",
    "@....@..@",
    "@@@@@@@@@",
)
FREE = [(c, len(ROOM) - 1 - r) for r, row in enumerate(ROOM) for c, ch in enumerate(row)
        if ch == "."]
PROPS = ["no_collision", "in_free_space", "all_reach", "no_stuck", "no_livelock"]
SEEDS = range(66)
GROUPS = 3
EXPLICIT_STATES = 4000  # the explicit engine's state budget per exploration (--max-states)
# each z3 engine's time per draw (seed 31's step unrolling finds its collision at
# 4.7-5.6 s and decides nothing more; 6 s lost that verdict on a loaded run)
Z3_LIMIT_S = 8
# whole-run thresholds: draws compared (valid, within the budget), compared verdicts,
# and of them violated and holds/proved (measured: 58 draws, 287 compared, 35 violated,
# 252 holds; the margin is for z3's time limit on a loaded machine)
MIN_SCENARIOS, MIN_COMPARED, MIN_VIOLATED, MIN_HOLDS = 54, 250, 18, 210


@pytest.fixture(scope="module")
def room(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("room")
    pixels = bytes(0 if ch == "@" else 254 for row in ROOM for ch in row)
    (d / "room.pgm").write_bytes(b"P5\n%d %d\n255\n" % (len(ROOM[0]), len(ROOM)) + pixels)
    (d / "room.yaml").write_text(yaml.safe_dump({
        "image": "room.pgm", "resolution": 0.255, "origin": [0.0, 0.0, 0.0], "negate": 0,
        "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}))
    return d


def random_doc(seed: int, map_path: Path) -> dict[str, Any]:
    """A small scenario with symbolic timing: any phase (a few values), jitter, or both."""
    rng = random.Random(seed)
    n = 3 if rng.random() < 0.2 else 2
    cells: list[tuple[int, int]] = []
    while len(cells) < 2 * n:  # short routes (at most 3 cells apart): small depths
        start = rng.choice([c for c in FREE if c not in cells])
        near = [c for c in FREE if c not in cells and c != start
                and max(abs(c[0] - start[0]), abs(c[1] - start[1])) <= 3]
        cells += [start, rng.choice(near)]
    kind = rng.choice(["phase", "jitter", "both"])
    phase: Any = "any" if kind in ("phase", "both") else rng.randrange(140)
    jitter = rng.choice([1, 2]) if kind == "jitter" else 1 if kind == "both" else 0
    return {
        "name": f"ts{seed}",
        "map": str(map_path),
        "defaults": {"length": 0.2, "width": 0.2, "safe_margin": 0.02,
                     "stop_zone": rng.choice([0.0, 0.1, 0.3]),
                     "collision_margin": rng.choice([0.0, 0.05]),
                     "turn_rate": rng.choice([360, 180]),
                     "max_waiting_time": rng.choice([300, 450]),
                     "scan_first": rng.random() < 0.3, "tolerance": rng.choice([0, 0, 1])},
        "laser": {"rate": 140, "fov": rng.choice([180, 180, 90]), "angle_increment": 2,
                  "max_range": 3.0, "phase": phase,
                  "phase_step": rng.choice([47, 70]) if n == 2 else 70},
        "timing": {"jitter": jitter if n == 2 else min(jitter, 1)},
        "planner": {"inflation": 0, "combine_zigzag": True},
        "recovery": {"backoff_steps": rng.choice([[1], [1, 2]]), "max_replans": 1},
        "robots": [{"id": f"r{k}", "start": {"cell": list(cells[2 * k])},
                    "goal": {"cell": list(cells[2 * k + 1])},
                    "speed": rng.choice([0.5, 0.8, 1.2])} for k in range(n)],
        "check": {"properties": PROPS, "horizon": rng.choice([1500, 2500, 4000])},
    }


def load(doc: dict[str, Any], d: Path) -> Any:
    path = d / f"{doc['name']}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return build_system(load_scenario(path))


ENGINES = {"steps": TimestampBmc, "paths": PathBmc}  # both z3 engines, one explicit answer
TALLY: dict[tuple[str, int], dict[str, int]] = {
    (name, g): {"scenarios": 0, "compared": 0, "violated": 0, "holds": 0, "over_budget": 0}
    for name in ENGINES for g in range(GROUPS)}


def group(g: int) -> pytest.MarkDecorator:
    return pytest.mark.xdist_group(f"z3-differential-{g}")


@pytest.mark.parametrize("seed", [pytest.param(s, marks=group(s % GROUPS)) for s in SEEDS])
def test_z3_equals_explicit(seed: int, room: Path, tmp_path: Path) -> None:
    doc = random_doc(seed, room / "room.yaml")
    try:
        system = load(doc, tmp_path)
    except InputError:  # e.g. an unreachable goal: not a scenario to compare on
        pytest.skip("invalid draw")
    model = system.model
    assert model.choice_size > 1  # symbolic timing: more than one run
    explicit = check(model, PROPS, "explicit", timeout=30, max_states=EXPLICIT_STATES)
    if "state budget" in explicit.stopped:  # replaced by the next draws: not compared
        for name in ENGINES:
            TALLY[name, seed % GROUPS]["over_budget"] += 1
        cut = [v for v in explicit.properties.values() if v.verdict == "unknown"]
        assert cut and all("state budget" in v.detail for v in cut), explicit.properties
        return
    for name, engine in ENGINES.items():
        tally = TALLY[name, seed % GROUPS]
        z3 = engine(model, PROPS).check_until(None, Z3_LIMIT_S)
        tally["scenarios"] += 1
        for p in PROPS:
            e, z = explicit.properties[p].verdict, z3.properties[p].verdict
            if e != "unknown" and z != "unknown":
                tally["compared"] += 1
                tally["violated" if z == "violated" else "holds"] += 1
                assert z == e or {z, e} == {"holds", "proved"}, (name, seed, p, z, e, doc)
            if z == "violated":  # replayed by the interpreter inside the engine
                assert z3.properties[p].run is not None
                assert any(v.property == p for v in z3.properties[p].run.violations)


def share(total: int) -> int:
    return -(-total // GROUPS)


@pytest.mark.parametrize("name", list(ENGINES))
@pytest.mark.parametrize("g", [pytest.param(g, marks=group(g)) for g in range(GROUPS)])
def test_tally(g: int, name: str) -> None:
    """Group g of the differential test compared enough verdicts of each z3 engine, of
    both kinds (runs after the group's seeds, on the same worker: the xdist group keeps
    the order)."""
    tally = TALLY[name, g]
    if tally["scenarios"] == 0:
        pytest.skip("run with the differential test")
    print(f"z3 differential, {name}, group {g}:", tally)  # shown by `pytest -rP`
    assert tally["scenarios"] >= share(MIN_SCENARIOS), tally
    assert tally["compared"] >= share(MIN_COMPARED), tally
    assert tally["violated"] >= share(MIN_VIOLATED), tally
    assert tally["holds"] >= share(MIN_HOLDS), tally


def scenario(name: str) -> Any:
    return build_system(load_scenario(ROOT / "scenarios" / f"{name}.yaml")).model


def test_small_perceive_holds_for_the_horizon() -> None:
    """Two robots with free phases: holds, complete for the horizon, in one round
    (in_free_space proved outright from the route trees, as the paths engine does)."""
    r = TimestampBmc(scenario("small-perceive"), PROPS[:4]).check_until(None, 60)
    assert (r.properties["in_free_space"].verdict, r.properties["in_free_space"].scope) == \
        ("proved", "forever")
    for p in ("no_collision", "all_reach", "no_stuck"):
        assert r.properties[p].verdict == "holds"
        assert r.properties[p].scope == "horizon"
    assert r.covered


def test_collision_found_and_replayed_with_phases() -> None:
    r = TimestampBmc(scenario("small-merge"), ["no_collision"]).check_until(None, 60)
    v = r.properties["no_collision"]
    assert v.verdict == "violated" and v.run is not None
    assert v.run.trace.end == "violation"


def test_no_livelock_is_proved_from_acyclic_control_graphs() -> None:
    """The old lasso bug (DESIGN-NOTES): on these the instant unrolling reported a lasso
    the interpreter did not reproduce; the control graphs are acyclic, so no cycle exists."""
    for name in ("corridor-headon", "livelock-f0005", "livelock-f0068"):
        model = scenario(name)
        r = TimestampBmc(model, ["no_livelock"]).check_until(None, 30)
        assert r.properties["no_livelock"].verdict == "proved", name
        facts = robot_facts(model)
        assert all(explore(facts, rf, 0).acyclic for rf in facts.robots)


def test_structure_check_fails_loudly() -> None:
    """A network without the shape the encoding relies on is refused, not misread."""
    from dataclasses import replace

    model = scenario("small-merge")
    net = model.network
    bad = replace(net, templates=tuple(t for t in net.templates if t.name != "Scanner"))
    with pytest.raises(StructureError, match="Scanner"):
        robot_facts(replace(model, network=bad))


def test_jitter_hull_hit_is_refined_to_the_exact_window() -> None:
    """A collision that only a duration cell's hull allows is found spurious and cut away.

    small-merge-any has +-50 ms jitter. Take a pair of crossings whose hull's lowest
    Delta (attained at the shortest a, longest b) is outside the exact window of the
    opposite corner (longest a, shortest b); a model that puts the crossings there is
    spurious: `spurious` names it with those durations, and once they are isolated the
    same point is no longer a collision, while the corner that attains it still is.
    """
    import z3 as z3lib

    from tamodel.collision_windows import crossing_deltas, crossing_hull
    from tamodel.engines.timestamps import Encoding

    model = scenario("small-merge-any")
    bmc = TimestampBmc(model, ["no_collision"])
    f = bmc.facts
    depths = {r.id: 8 for r in f.robots}
    layers = {r.id: explore(f, r, 9) for r in f.robots}
    enc = Encoding(model, f, layers, depths, bmc.horizon, None, bmc.cells)
    enc.no_collision()
    j = f.jitter
    for hit in enc.hits:
        if hit.v is None or hit.delta is None or hit.b is None:
            continue
        (sta, base_a), (stb, base_b) = hit.a, hit.b
        lo, _ = crossing_hull(hit.u, base_a - j, base_a + j, hit.v, base_b - j, base_b + j,
                              hit.e, hit.d2) or (None, None)
        far = crossing_deltas(hit.u, base_a + j, hit.v, base_b - j, hit.e, hit.d2)
        if lo is not None and far and not far[0][0] <= lo <= far[0][1]:
            break
    else:
        pytest.fail("no crossing pair with a loose hull corner")
    others = [z3lib.Not(h.guard) for h in enc.hits if h is not hit]

    def at(ja: int, jb: int, term: z3lib.BoolRef) -> z3lib.Solver:
        s = z3lib.Solver()
        assert sta.tc is not None and stb.tc is not None and hit.delta is not None
        s.add(hit.guard, sta.tc == base_a + ja, stb.tc == base_b + jb, hit.delta == lo, term,
              *others)
        return s

    s = at(j, -j, enc.no_collision())
    assert s.check() == z3lib.sat  # the hull says "collides"
    spurious = enc.spurious(s.model())
    # (no_collision() rebuilt the candidates: the same one is a new object)
    assert [(h.key == hit.key and h.guard.eq(hit.guard), d) for h, d in spurious] == \
        [(True, (base_a + j, base_b - j))]
    for h, durations in spurious:
        for axis, d in enumerate(durations):
            bmc.cells.isolate(h.key, axis, d)
    assert at(j, -j, enc.no_collision()).check() == z3lib.unsat  # exact there now
    assert at(-j, j, enc.no_collision()).check() == z3lib.sat  # the corner that attains it


def test_fast_and_or_build_the_same_terms_as_z3py() -> None:
    import z3 as z3lib

    from tamodel.engines.z3fast import fast_and, fast_or

    a, b, c = z3lib.Bools("a b c")
    x = z3lib.Int("x")
    assert fast_and(a, b, x >= 2).eq(z3lib.And(a, b, x >= 2))
    assert fast_or(a, c).eq(z3lib.Or(a, c))
    assert fast_and(a, True).eq(z3lib.And(a, True))
    assert fast_and().eq(z3lib.BoolVal(True)) and fast_or().eq(z3lib.BoolVal(False))
    assert fast_or(b).eq(b)


def linear(e: Any, memo: dict[int, tuple[Any, dict[str, int]]] | None = None
           ) -> dict[str, int]:
    """The variables and integer coefficients of a linear integer term (constant dropped).

    By the node's operator, one API call, and once per distinct node (Z3 shares equal
    terms, so `memo` by ast id): the formulas hold thousands of atoms over the same
    timestamp sums, and a walk through z3py's `is_add`, `is_sub`, ... predicates per node
    was most of this test's time). The memo keeps each node alive: Z3 reuses the id of a
    freed term."""
    import z3 as z3lib

    memo = {} if memo is None else memo
    key = e.get_id()
    hit = memo.get(key)
    if hit is not None:
        return hit[1]
    kind = e.decl().kind()
    out: dict[str, int] = {}
    if kind == z3lib.Z3_OP_ANUM:
        pass
    elif kind == z3lib.Z3_OP_UNINTERPRETED and e.num_args() == 0:
        out = {str(e): 1}
    elif kind in (z3lib.Z3_OP_ADD, z3lib.Z3_OP_SUB):
        for i, c in enumerate(e.children()):
            sign = -1 if kind == z3lib.Z3_OP_SUB and i > 0 else 1
            for k, v in linear(c, memo).items():
                out[k] = out.get(k, 0) + sign * v
        out = {k: v for k, v in out.items() if v}
    elif kind == z3lib.Z3_OP_MUL and e.num_args() == 2 and (
            z3lib.is_int_value(e.arg(0)) or z3lib.is_int_value(e.arg(1))):
        a, b = e.children()
        c, x = (a, b) if z3lib.is_int_value(a) else (b, a)
        out = {k: c.as_long() * v for k, v in linear(x, memo).items()}
    elif kind == z3lib.Z3_OP_UMINUS:
        out = {k: -v for k, v in linear(e.arg(0), memo).items()}
    else:
        raise AssertionError(f"not a linear term: {e}")
    memo[key] = (e, out)
    return out


def atoms(terms: list[Any]) -> list[Any]:
    """Every integer comparison in the terms (each distinct node looked at once)."""
    import z3 as z3lib

    compare = {z3lib.Z3_OP_LE, z3lib.Z3_OP_LT, z3lib.Z3_OP_GE, z3lib.Z3_OP_GT, z3lib.Z3_OP_EQ}
    seen: set[int] = set()
    out = []
    todo = list(terms)
    while todo:
        e = todo.pop()
        key = e.get_id()
        if key in seen:
            continue
        seen.add(key)
        if e.decl().kind() in compare and e.num_args() == 2 and z3lib.is_int(e.arg(0)):
            out.append(e)
        else:
            todo.extend(e.children())
    return out


@pytest.mark.parametrize("name", ["small-merge-phases", "small-follow-jitter"])
def test_the_formula_is_in_difference_logic(name: str) -> None:
    """With fixed or small jitter every arithmetic atom the engine asks is `x - y ~ c` or a
    bound (what lets the dense difference-logic solver run, DESIGN-NOTES "Selected states
    and difference logic"), and the engine says so; the formula of a large jitter is not."""
    from tamodel.engines.timestamps import JITTER_ENUM, Encoding

    model = scenario(name)
    bmc = TimestampBmc(model, PROPS[:4])
    f = bmc.facts
    assert 2 * f.jitter + 1 <= JITTER_ENUM
    depths = {r.id: bmc._start_depth(r) for r in f.robots}
    layers = {r.id: explore(f, r, depths[r.id] + 1) for r in f.robots}
    enc = Encoding(model, f, layers, depths, bmc.horizon, None, bmc.cells)
    terms = [*enc.constraints, *[q.term for q in bmc._queries(enc, PROPS[:4])]]
    found = atoms(terms)
    assert len(found) > 100
    memo: dict[int, tuple[Any, dict[str, int]]] = {}
    for a in found:
        lin = linear(a.arg(0) - a.arg(1), memo)
        assert len(lin) <= 2 and all(abs(v) == 1 for v in lin.values()), a
        assert len(lin) < 2 or sum(lin.values()) == 0, a  # x - y, not x + y
    assert enc.dl
    wide = scenario("small-merge-any")  # +-50 ms: the half event keeps a 2 * ht atom
    wb = TimestampBmc(wide, ["no_collision"])
    wd = {r.id: wb._start_depth(r) for r in wb.facts.robots}
    wl = {r.id: explore(wb.facts, r, wd[r.id] + 1) for r in wb.facts.robots}
    assert not Encoding(wide, wb.facts, wl, wd, wb.horizon, None, wb.cells).dl
