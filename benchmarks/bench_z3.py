"""Issue 14's measurements: the z3 engine with symbolic time, before and after, in one run.

    python benchmarks/bench_z3.py                     # the issue's cases, current code
    python benchmarks/bench_z3.py --baseline 6e13c87  # each row also on tamodel/ at REV
    python benchmarks/bench_z3.py --table --timeout 30 --baseline 6e13c87
                                                      # every bundled scenario x z3
    python benchmarks/bench_z3.py --first-round 60 --baseline 7b1cc42 --only warehouse-10
                                                      # the timestamp engine's first round

Each row runs in a fresh subprocess through benchmarks/bench_bmc.py's child (the same
`check` call, caches and heap of its own); a baseline row runs the same case on a
snapshot of tamodel/ at REV, interleaved with the current one, so both see the same
machine load. Rows carry their own time limit: the issue's bound for that case.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_bmc  # noqa: E402
from bench_bmc import Case, machine, snapshot, spawn, table  # noqa: E402

SCENARIOS = bench_bmc.SCENARIOS
ALL4 = ("no_collision", "in_free_space", "all_reach", "no_stuck")
# (case, seconds): what issue 14 asks of each, with its bound
ISSUE: tuple[tuple[Case, float], ...] = (
    (Case("thesis-nonworking-noisy", "z3", ("no_collision",)), 60),
    (Case("thesis-working-noisy", "z3", ("no_collision", "all_reach")), 120),
    (Case("thesis-safe-noisy", "z3", ("no_collision",)), 120),
    (Case("thesis-follow-noisy", "z3", ALL4), 120),
    (Case("small-merge-any", "z3", ("no_collision",)), 120),
    (Case("small-perceive", "z3", ALL4), 120),
    (Case("small-perceive", "explicit", ALL4), 120),
    (Case("warehouse-10", "z3", None), 120),
    (Case("random-32-32-10-n4", "z3", None), 120),
    (Case("random-32-32-10-n8", "z3", None), 120),
    (Case("random-32-32-10-n16", "z3", None), 120),
    (Case("random-32-32-10-n2-any", "z3", None), 60),
    (Case("corridor-headon", "z3", ("no_livelock",)), 60),
    (Case("livelock-f0005", "z3", ("no_livelock",)), 60),
    (Case("livelock-f0068", "z3", ("no_livelock",)), 60),
)


def every_scenario(timeout: float) -> list[tuple[Case, float]]:
    """Every bundled scenario with the z3 engine and the explicit one, its own properties."""
    names = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))
    return [(Case(n, e), timeout) for n in names for e in ("z3", "explicit")]


# The timestamp engine's first round alone (no dispatch, no deepening): the formula's
# size and build time and each query's answer, on the start depths. Run as a child with
# PYTHONPATH at the code to measure (the current tree or a baseline snapshot).
FIRST_ROUND = """
import json, sys, time
import z3
from tamodel.scenario_loader import load_scenario
from tamodel.system import build_system
from tamodel.engines import local, timestamps as ts
model = build_system(load_scenario(sys.argv[1])).model
bmc = ts.TimestampBmc(model, sys.argv[3].split(","))
f = bmc.facts
depths = {r.id: bmc._start_depth(r) for r in f.robots}
t0 = time.monotonic()
d1 = {r.id: depths[r.id] + 1 for r in f.robots}
if hasattr(local, "explore_fleet"):
    layers = local.explore_fleet(f, d1)
else:
    layers = {r.id: local.explore(f, r, d1[r.id]) for r in f.robots}
enc = ts.Encoding(model, f, layers, depths, bmc.horizon)
queries = bmc._queries(enc, list(bmc.props))
out = {"build_s": round(time.monotonic() - t0, 2), "constraints": len(enc.constraints)}
budget = float(sys.argv[2])
bmc.dl = getattr(enc, "dl", False)  # the solver setting the engine would pick
for q in queries:
    tq = time.monotonic()
    check = getattr(bmc, "_check_query", None)
    r, _s = check(enc.constraints, q, tq + budget) if check else \
        bmc._check(enc.constraints, q.term, tq + budget)
    out[q.name] = f"{r} {time.monotonic() - tq:.1f}s"
print(json.dumps(out))
"""


def first_round(names: list[str], budget: float, codes: list[tuple[str, Path]]) -> int:
    """`--first-round`: per scenario, the first round on each code, interleaved."""
    import json
    import os
    import subprocess

    for name in names:
        for label, code in codes:
            cmd = [sys.executable, "-c", FIRST_ROUND, str(SCENARIOS / f"{name}.yaml"),
                   str(budget), ",".join(ALL4)]
            try:
                # cwd = the code itself: `-c` puts the cwd first on sys.path
                done = subprocess.run(cmd, capture_output=True, text=True,
                                      timeout=6 * budget + 300, cwd=code,
                                      env={**os.environ, "PYTHONPATH": str(code)})
                last = (done.stdout.strip().splitlines() or [done.stderr.strip()[-200:]])[-1]
                got = json.loads(last) if last.startswith("{") else {"error": last}
            except subprocess.TimeoutExpired:
                got = {"error": "hung"}
            print(f"{name}  {label}  {got}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--first-round", type=float, metavar="S",
                   help="only the timestamp engine's first round, S s per query (--only names)")
    p.add_argument("--baseline", metavar="REV", help="also run each row on tamodel/ at REV")
    p.add_argument("--table", action="store_true",
                   help="every bundled scenario x {z3, explicit} instead of the issue's cases")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds per --table row")
    p.add_argument("--only", nargs="+", metavar="NAME", help="scenario names to keep")
    args = p.parse_args(argv)
    cases = every_scenario(args.timeout) if args.table else list(ISSUE)
    if args.only:
        cases = [(c, t) for c, t in cases if c.scenario in args.only]
    now = snapshot()
    before = snapshot(args.baseline) if args.baseline else None
    print(machine(), flush=True)
    if args.first_round:
        codes = [("after", now)] + ([("before", before)] if before else [])
        return first_round(args.only or [c.scenario for c, _ in ISSUE], args.first_round, codes)
    rows = [("scenario", "engine", "props", "limit s", "after s", "after verdicts")
            + (("before s", "before verdicts") if before else ())]
    for case, limit in cases:
        a = spawn(case, limit, 0, now)
        b = spawn(case, limit, 0, before) if before is not None and case.engine == "z3" \
            else None
        props = ",".join(case.properties) if case.properties else "scenario's"

        def text(r: dict[str, object]) -> tuple[str, str]:
            if "error" in r:
                return "-", f"ERROR {r['error']}"
            stopped = f" [stopped: {r['stopped']}]" if r.get("stopped") else ""
            return f"{r['time_s']:.2f}", f"{r['verdicts']}{stopped}"

        row = (case.scenario, case.engine, props, f"{limit:.0f}", *text(a))
        if before is not None:
            row += text(b) if b is not None else ("-", "(explicit: unchanged code)")
        rows.append(row)
        print("  ".join(row), flush=True)
    print()
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
