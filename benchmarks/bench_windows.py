"""Collision windows: the binary search and the two-corner hull against what they replace.

    python benchmarks/bench_windows.py            # the table, one run
    python benchmarks/bench_windows.py --export   # also the exports on old and new code

Rows, each timed in this one process (caches cleared before each):
- `crossing_deltas` by binary search (tamodel.collision_windows) against the scan of
  every Delta in [-tb, ta] it replaced (`scan_deltas` below, the old code verbatim),
  on the same random geometries and thesis-like durations; the results are compared.
- the hull of a +-J jitter box from two corner windows (`crossing_hull`) against the
  hull of all (2J+1)^2 windows, for J = 20 and 50.
With `--export`, `tamodel export promela|uppaal` of thesis-working and the UPPAAL
export of thesis-working-noisy, in fresh subprocesses, on the current tree and on tamodel/ +
exporters/ at `--baseline REV` (default 7b1cc42, the commit before the binary search).
Timings on a shared machine are noisy: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_bmc import machine, table  # noqa: E402

from tamodel.collision_windows import (  # noqa: E402
    DIRECTIONS,
    _check_move,
    _ratio,
    crossing_deltas,
    crossing_hull,
)

ROOT = Path(__file__).resolve().parent.parent
D2 = (Fraction(repr(0.2)) / Fraction(repr(0.255))) ** 2 * Fraction(121, 100)


def scan_deltas(u: tuple[int, int], ta: int, v: tuple[int, int], tb: int,
                e: tuple[int, int], d2: Fraction) -> tuple[tuple[int, int], ...]:
    """The windows as computed before: one closest-point test per Delta."""
    _check_move(u, ta)
    _check_move(v, tb)
    n, m = _ratio(d2)
    q = ta * tb
    wx, wy = tb * u[0] - ta * v[0], tb * u[1] - ta * v[1]
    ww = wx * wx + wy * wy
    lim = n * q * q
    lim_ww = lim * ww
    sx, sy = ta * v[0], ta * v[1]
    cx, cy = -q * e[0], -q * e[1]
    out: list[tuple[int, int]] = []
    start: int | None = None
    for delta in range(-tb, ta + 1):
        lo = delta if delta > 0 else 0
        hi = tb + delta if tb + delta < ta else ta
        px, py = cx + sx * delta, cy + sy * delta
        r0x, r0y = px + wx * lo, py + wy * lo
        if r0x * wx + r0y * wy >= 0:
            hit = m * (r0x * r0x + r0y * r0y) < lim
        else:
            r1x, r1y = px + wx * hi, py + wy * hi
            if r1x * wx + r1y * wy <= 0:
                hit = m * (r1x * r1x + r1y * r1y) < lim
            else:
                cross = px * wy - py * wx
                hit = m * cross * cross < lim_ww
        if hit:
            if start is None:
                start = delta
        elif start is not None:
            out.append((start, delta - 1))
            start = None
    if start is not None:
        out.append((start, ta))
    return tuple(out)


def geometries(k: int) -> list[tuple[tuple[int, int], tuple[int, int], tuple[int, int],
                                     int, int]]:
    rng = random.Random(1)
    return [(rng.choice(DIRECTIONS), rng.choice(DIRECTIONS),
             (rng.randint(-2, 2), rng.randint(-2, 2)),
             rng.choice((159, 225, 364, 515)), rng.choice((159, 225, 364, 515)))
            for _ in range(k)]


def windows_rows() -> list[tuple[str, ...]]:
    rows = []
    geoms = geometries(400)
    t0 = time.perf_counter()
    old = [scan_deltas(u, ta, v, tb, e, D2) for u, v, e, ta, tb in geoms]
    t_old = time.perf_counter() - t0
    crossing_deltas.cache_clear()
    t0 = time.perf_counter()
    new = [crossing_deltas(u, ta, v, tb, e, D2) for u, v, e, ta, tb in geoms]
    t_new = time.perf_counter() - t0
    assert old == new, "the binary search disagrees with the scan"
    rows.append(("crossing_deltas, 400 geometries", f"{t_old:.3f}", f"{t_new:.3f}",
                 f"{t_old / t_new:.1f}x", "same windows"))
    for j in (20, 50):
        few = geoms[:8 if j == 50 else 20]
        crossing_deltas.cache_clear()
        crossing_hull.cache_clear()
        t0 = time.perf_counter()
        full = []
        for u, v, e, ta, tb in few:
            ws = [w for a in range(ta - j, ta + j + 1) for b in range(tb - j, tb + j + 1)
                  for w in crossing_deltas(u, a, v, b, e, D2)]
            full.append((min(w[0] for w in ws), max(w[1] for w in ws)) if ws else None)
        t_old = time.perf_counter() - t0
        crossing_deltas.cache_clear()
        t0 = time.perf_counter()
        hull = [crossing_hull(u, ta - j, ta + j, v, tb - j, tb + j, e, D2)
                for u, v, e, ta, tb in few]
        t_new = time.perf_counter() - t0
        assert full == hull, "the two-corner hull is not the hull of all windows"
        rows.append((f"hull of a +-{j} ms box, {len(few)} geometries "
                     f"({(2 * j + 1) ** 2} windows each)", f"{t_old:.3f}", f"{t_new:.2g}",
                     f"{t_old / t_new:.0f}x", "same hulls"))
    return rows


def code_at(rev: str | None) -> Path:
    """tamodel/ and exporters/ (the exporters import the windows) as in the tree, or at rev."""
    snap = Path(tempfile.mkdtemp(prefix="bench_windows-"))
    if rev is None:
        for pkg in ("tamodel", "exporters"):
            shutil.copytree(ROOT / pkg, snap / pkg, ignore=shutil.ignore_patterns("__pycache__"))
        return snap
    archive = subprocess.run(["git", "archive", rev, "tamodel", "exporters"],
                             capture_output=True, cwd=ROOT, check=True)
    subprocess.run(["tar", "-x", "-C", str(snap)], input=archive.stdout, check=True)
    return snap


def export_rows(baseline: str) -> list[tuple[str, ...]]:
    now, before = code_at(None), code_at(baseline)
    rows = []
    # (Promela refuses the noisy case: its exact tables would be too large)
    for scenario, fmt in (("thesis-working", "promela"), ("thesis-working", "uppaal"),
                          ("thesis-working-noisy", "uppaal")):
        times = []
        for code in (before, now):
            out = Path("/tmp") / f"bench_windows.{fmt}"
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "tamodel", "export", fmt,
                            str(ROOT / "scenarios" / f"{scenario}.yaml"), "-o", str(out)],
                           cwd=code, check=True, capture_output=True,
                           env={**os.environ, "PYTHONPATH": str(code)})
            times.append(time.perf_counter() - t0)
        rows.append((f"export {fmt} {scenario}", f"{times[0]:.2f}", f"{times[1]:.2f}",
                     f"{times[0] / times[1]:.1f}x", f"before = {baseline}"))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--export", action="store_true", help="also time the exports")
    p.add_argument("--baseline", default="7b1cc42", help="code for the export 'before'")
    args = p.parse_args(argv)
    print(machine(), flush=True)
    rows = [("what", "before s", "after s", "speed-up", "check")]
    rows += windows_rows()
    if args.export:
        rows += export_rows(args.baseline)
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
