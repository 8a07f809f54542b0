"""Which constant tables the UPPAAL export prints, exactly or as a sound hull.

The network's collision-window tables (tamodel.model.collision_tables) are indexed by
move *geometry* (direction, crossing ms). With timing jitter every millisecond of a
crossing is its own geometry: small-merge-any has 808 of them and 32.7 million window
entries, thesis-working-noisy 2,468 geometries and 305 million. Those tables are
`LazyValues` in the model (a run reads a few entries); a printer must write every entry,
and neither this exporter (about 0.5 ms per entry) nor UPPAAL (an array of 10^8 ints)
can take that. So, per export:

* `exact` — every table printed as the model has it (materialized): the default while
  the lazy tables hold at most `EXACT_LIMIT` entries;
* `hull` — past the limit (or when asked), the window tables are replaced by a sound
  over-approximation. Geometries of one direction whose crossing times overlap (one
  robot's nominal ± jitter, merged over robots) form one *class*; a class table
  `GCLASS[g]` maps each geometry to its class, and per class pair the window is the hull
  of the windows of every duration pair in the classes: `collision_windows.crossing_hull`
  and `still_hull` (two corner windows each, exact; the argument is in that module and
  DESIGN-NOTES "Jitter as duration cells"), the same hulls the z3 engine starts from.

  The export's header and the no_collision query's comment say so: a violation found by
  UPPAAL may be a false alarm, "satisfied" is sound. tests/test_uppaal.py checks the
  hull against the exact tables entry by entry on sampled duration pairs.

A refusal (`--exact` on a scenario past the limit) names the size and what to change.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from math import isqrt

from tamodel.collision_windows import DIRECTIONS, crossing_hull, segments_apart, still_hull
from tamodel.errors import InputError
from tamodel.model.model import Model, NoCollision
from tamodel.model.network import ConstTable, LazyValues

# lazy (window) table entries printed exactly; past it the hull is printed instead
EXACT_LIMIT = 1_000_000

Vec = tuple[int, int]


@dataclass(frozen=True)
class Rewrite:
    """How a read `NAME[I]` of a window table is printed in the hull: `NEW[index(I)]`.

    `I` is the exact table's index; `stride` splits it into geometry digits and the
    offset part: a crossing table (two geometries) has I = (ga*G + gb)*K + off, a still
    table (one geometry) I = g*K + off.
    """

    new_name: str
    pair: bool  # two geometry digits (crossing table) or one (still table)
    geometries: int  # G
    stride: int  # K, the offset digits' size
    classes: int  # G' (number of classes)


@dataclass(frozen=True)
class TablePlan:
    mode: str  # "exact" | "hull"
    tables: tuple[ConstTable, ...]  # what is declared, in order, values materialized
    rewrites: dict[str, Rewrite]  # exact table name -> its hull read (hull mode only)
    lazy_entries: int  # entries of the model's lazy tables (what exact would print)
    classes: tuple[tuple[int, int, int], ...] = ()  # (direction, lo ms, hi ms) per class


def lazy_entries(model: Model) -> int:
    return sum(len(t.values) for t in model.network.tables if isinstance(t.values, LazyValues))


def plan_tables(model: Model, mode: str, source: str) -> TablePlan:
    """The tables to print: `mode` is "exact", "hull" or "auto" (exact up to EXACT_LIMIT)."""
    lazy = lazy_entries(model)
    if mode == "auto":
        mode = "exact" if lazy <= EXACT_LIMIT else "hull"
    if mode == "exact":
        if lazy > EXACT_LIMIT:
            raise InputError(
                source, "timing.jitter",
                f"the exact UPPAAL export would print {lazy:,} collision-window table "
                f"entries (limit {EXACT_LIMIT:,}): every millisecond of crossing jitter is "
                "its own move geometry; set timing.jitter to 0 (or a few ms), or use "
                "--tables hull (a documented over-approximation of no_collision)")
        never = never_crossing(model)
        tables = tuple(materialize(t, never) for t in model.network.tables)
        return TablePlan("exact", tables, {}, lazy)
    return _hull(model, lazy)


def materialize(t: ConstTable,
                never: dict[str, tuple[list[bool], int]] | None = None) -> ConstTable:
    """Every entry of a table, read through the model's own entry function; an entry of a
    crossing table whose two segments never come close enough is its "never" value
    without asking (`segments_touch` is exact), which saves the per-delta scan of
    crossing_deltas on most entries. tests/test_uppaal.py compares the two."""
    if not isinstance(t.values, LazyValues):
        return t
    skip = (never or {}).get(t.name)
    if skip is None:
        return ConstTable(t.name, tuple(t.values[j] for j in range(len(t.values))), t.comment,
                          t.lo, t.hi)
    far, value = skip
    return ConstTable(t.name, tuple(value if far[j] else t.values[j]
                                    for j in range(len(t.values))), t.comment, t.lo, t.hi)


def never_crossing(model: Model) -> dict[str, tuple[list[bool], int]]:
    """Per crossing-window table: for each entry whether the two moves' segments never
    come close enough (then the entry is "never"), and the table's "never" value. Only
    the two directions and the offset decide it, so it is computed once per triple."""
    prop = _no_collision(model)
    if prop is None:
        return {}
    geos = geometry_list(prop)
    g = len(geos)
    tags = _distance_classes(prop)
    out: dict[str, tuple[list[bool], int]] = {}
    for t in model.network.tables:
        kind, tag = t.name[:4], t.name[4:]
        if kind not in ("CWLO", "CWHI") or not isinstance(t.values, LazyValues) \
                or tag not in tags:
            continue
        n = len(t.values)
        s = isqrt(n // (g * g))
        if g * g * s * s != n:
            continue
        r = s // 2
        memo: dict[tuple[int, int, int, int], bool] = {}
        far: list[bool] = []
        for da, _ in geos:
            for db, _ in geos:
                for ex in range(-r, r + 1):
                    for ey in range(-r, r + 1):
                        key = (da, db, ex, ey)
                        hit = memo.get(key)
                        if hit is None:
                            hit = memo[key] = segments_apart(
                                DIRECTIONS[da], DIRECTIONS[db], (ex, ey), tags[tag])
                        far.append(hit)
        out[t.name] = (far, 1 if kind == "CWLO" else 0)
    return out


def _no_collision(model: Model) -> NoCollision | None:
    for p in model.properties:
        if isinstance(p, NoCollision):
            return p
    return None


def geometry_list(prop: NoCollision) -> list[tuple[int, int]]:
    """Every move geometry (direction index, crossing ms), in the window tables' order."""
    found = {(DIRECTIONS.index(m.step), t) for b in prop.bodies for m in b.moves
             for t in range(m.ms_lo, m.ms_hi + 1)}
    return sorted(found) or [(0, 1)]


def _classes(prop: NoCollision) -> list[tuple[int, int, int]]:
    """Per direction, the crossing-time ranges of every move merged where they overlap."""
    ranges: dict[int, list[tuple[int, int]]] = {}
    for b in prop.bodies:
        for m in b.moves:
            ranges.setdefault(DIRECTIONS.index(m.step), []).append((m.ms_lo, m.ms_hi))
    out: list[tuple[int, int, int]] = []
    for d in sorted(ranges):
        merged: list[list[int]] = []
        for lo, hi in sorted(ranges[d]):
            if merged and lo <= merged[-1][1] + 1:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        out += [(d, lo, hi) for lo, hi in merged]
    return out or [(0, 1, 1)]


def _hull(model: Model, lazy: int) -> TablePlan:
    prop = _no_collision(model)
    net = model.network
    lazy_names = [t.name for t in net.tables if isinstance(t.values, LazyValues)]
    if prop is None or not lazy_names:
        return TablePlan("exact", tuple(materialize(t) for t in net.tables), {}, lazy)
    geos = geometry_list(prop)
    g = len(geos)
    geo_table = net.table("GEO").values
    if sorted(x for x in geo_table if x >= 0) != list(range(g)):
        raise ValueError("GEO does not number the geometries of the bodies' moves")
    classes = _classes(prop)
    cls_of = [next(c for c, (d, lo, hi) in enumerate(classes) if d == gd and lo <= t <= hi)
              for gd, t in geos]
    gc = len(classes)
    out: list[ConstTable] = []
    rewrites: dict[str, Rewrite] = {}
    d2_of_tag = _distance_classes(prop)
    for t in net.tables:
        if not isinstance(t.values, LazyValues):
            out.append(t)
            continue
        kind, tag = t.name[:4], t.name[4:]
        d2 = d2_of_tag[tag]
        n = len(t.values)
        if kind in ("CWLO", "CWHI"):
            s = isqrt(n // (g * g))
            if g * g * s * s != n:
                raise ValueError(f"{t.name}: size {n} is not G*G*S*S")
            values = _cross_hull(classes, s, d2, low=kind == "CWLO")
            rewrites[t.name] = Rewrite(t.name + "X", True, g, s * s, gc)
            comment = (f"((GCLASS[ga]*{gc}+GCLASS[gb])*{s}+ex+{s // 2})*{s}+ey+{s // 2} -> "
                       + ("least" if kind == "CWLO" else "greatest") + " clock difference a-b "
                       "at which two crossing robots of these move classes collide, over "
                       "every crossing time of the classes (a hull: OVER-APPROXIMATION)")
        elif kind in ("SWLO", "SWHI"):
            s = isqrt(n // g)
            if g * s * s != n:
                raise ValueError(f"{t.name}: size {n} is not G*S*S")
            values = _still_hull(classes, s, d2, low=kind == "SWLO")
            rewrites[t.name] = Rewrite(t.name + "X", False, g, s * s, gc)
            comment = (f"(GCLASS[g]*{s}+ex+{s // 2})*{s}+ey+{s // 2} -> "
                       + ("first" if kind == "SWLO" else "last (-1 = never)") + " clock value "
                       "at which a robot crossing in this move class collides with one "
                       "standing at (ex,ey), over every crossing time of the class "
                       "(a hull: OVER-APPROXIMATION)")
        else:
            raise ValueError(f"lazy table {t.name} is not a collision-window table")
        out.append(ConstTable(t.name + "X", values, comment, t.lo, t.hi))
    out.append(ConstTable("GCLASS", tuple(cls_of),
                          "geometry (GEO value) -> its move class: one direction, crossing "
                          "times merged over robots and jitter"))
    return TablePlan("hull", tuple(out), rewrites, lazy, tuple(classes))


def _distance_classes(prop: NoCollision) -> dict[str, Fraction]:
    """The tag `_c` of each collision-distance class, numbered as collision_tables does."""
    tags: dict[Fraction, str] = {}
    n = len(prop.bodies)
    for a in range(n):
        for b in range(a + 1, n):
            d2 = prop.distance2[a][b]
            if d2 not in tags:
                tags[d2] = f"_{len(tags)}"
    return {tag: d2 for d2, tag in tags.items()}


def _cross_hull(classes: Sequence[tuple[int, int, int]], s: int, d2: Fraction,
                low: bool) -> tuple[int, ...]:
    r = s // 2
    out: list[int] = []
    for da, la, ha in classes:
        for db, lb, hb in classes:
            u, v = DIRECTIONS[da], DIRECTIONS[db]
            for ex in range(-r, r + 1):
                for ey in range(-r, r + 1):
                    out.append(_cross_bound((u, la, ha), (v, lb, hb), (ex, ey), d2, low))
    return tuple(out)


def _cross_bound(a: tuple[Vec, int, int], b: tuple[Vec, int, int], e: Vec, d2: Fraction,
                 low: bool) -> int:
    """One end of the class pair's window hull (collision_windows.crossing_hull: exact,
    from two corner windows); "never" is LO > HI, as the exact tables write it."""
    (u, la, ha), (v, lb, hb) = a, b
    w = crossing_hull(u, la, ha, v, lb, hb, e, d2)
    if w is None:
        return 1 if low else 0
    return w[0] if low else w[1]


def _still_hull(classes: Sequence[tuple[int, int, int]], s: int, d2: Fraction,
                low: bool) -> tuple[int, ...]:
    r = s // 2
    out: list[int] = []
    for d, lo, hi in classes:
        for ex in range(-r, r + 1):
            for ey in range(-r, r + 1):
                w = still_hull(DIRECTIONS[d], lo, hi, (ex, ey), d2)
                if w is None:  # the move never passes close: never, as the exact tables
                    out.append(0 if low else -1)
                else:
                    out.append(w[0] if low else w[1])
    return tuple(out)
