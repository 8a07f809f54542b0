"""Closest approach of every robot pair over one run of the model (exact, for reports).

    python benchmarks/closest_pairs.py scenarios/thesis-nonworking.yaml [--seed S]
    python benchmarks/closest_pairs.py SCENARIO --replay TRACE.json

Runs the interpreter like `tamodel simulate` (seeded random choices, or a trace's
choices) and, for every pair, the smallest centre distance over the run with its time
and both robots' cells then: between two events every robot moves on a straight line,
so each delay is one segment of relative motion (properties.closest_approach, exact in
rationals). The run stops at the first collision, like simulate; pairs are listed
closest first. Used for the "disagreements with the study" notes in DESIGN-NOTES.md.
"""

from __future__ import annotations

import argparse
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any

from tamodel.properties import closest_approach
from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, ListChooser, RandomChooser
from tamodel.system import build_system
from tamodel.trace import load_trace


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--replay", help="a trace whose choices to follow")
    ap.add_argument("--top", type=int, default=10)
    args = ap.parse_args(argv)
    sc = load_scenario(Path(args.scenario))
    system = build_system(sc)
    interp = Interpreter(system.model)
    props, cn = interp.props, interp.cn
    ids = interp.ids
    res = sc.map.resolution
    best: dict[tuple[int, int], tuple[Fraction, float, Any]] = {}
    original = props.collision

    def spy(s: Any, delay: int) -> Any:
        end = cn.delay(s, delay)
        p0 = [props.position(s, k) for k in range(len(ids))]
        p1 = [props.position(end, k) for k in range(len(ids))]
        for a in range(len(ids)):
            for b in range(a + 1, len(ids)):
                r0 = (p0[a][0] - p0[b][0], p0[a][1] - p0[b][1])
                r1 = (p1[a][0] - p1[b][0], p1[a][1] - p1[b][1])
                u, d2 = closest_approach(r0, r1)
                if (a, b) not in best or d2 < best[(a, b)][0]:
                    t = s.time + float(u) * delay
                    cells = [(cn.read(s, "fx", k), cn.read(s, "fy", k), cn.read(s, "tx", k),
                              cn.read(s, "ty", k)) for k in (a, b)]
                    best[(a, b)] = (d2, t, cells)
        return original(s, delay)

    props.collision = spy  # type: ignore[method-assign]
    if args.replay:
        trace = load_trace(Path(args.replay))
        run = interp.run(ListChooser(trace.choices), trace.horizon, stop_on=trace.stop_on)
    else:
        run = interp.run(RandomChooser(args.seed))
    last = run.trace.steps[-1].time if run.trace.steps else 0
    print(f"{sc.name}: run ends '{run.trace.end}' at {last} ms;"
          f" violations: {[v.detail for v in run.violations] or 'none'}")
    rows = sorted(best.items(), key=lambda kv: kv[1][0])[: args.top]
    for (a, b), (d2, t, cells) in rows:
        (fa, ga, ta, ua), (fb, gb, tb, ub) = cells
        print(f"  {ids[a]}-{ids[b]}: {float(d2) ** 0.5 * res:.3f} m at {t:.1f} ms; "
              f"{ids[a]} ({fa},{ga})->({ta},{ua}), {ids[b]} ({fb},{gb})->({tb},{ub})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
