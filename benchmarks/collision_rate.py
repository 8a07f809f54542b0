"""Collision rate of a scenario over seeded random runs (`tamodel simulate --seed S`).

The same runs `tamodel simulate SCENARIO --seed S` makes, one per seed, in one
process (the model is built once). Prints one JSON object: the scenario, the seeds,
how many runs violated each property, and the seeds and robot pairs of the
collisions, so a rate can be checked run by run with the command line.

    python benchmarks/collision_rate.py scenarios/thesis-working-noisy.yaml --runs 200

Run it with PYTHONPATH pointing at another checkout to measure that version's routes
(the script uses only Interpreter, RandomChooser and verdicts).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tamodel.scenario_loader import load_scenario
from tamodel.simulate import Interpreter, RandomChooser, verdicts
from tamodel.system import build_system


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--first-seed", type=int, default=0)
    args = ap.parse_args(argv)
    sc = load_scenario(Path(args.scenario))
    system = build_system(sc)
    interp = Interpreter(system.model)
    props = list(sc.check.properties)
    counts = {p: 0 for p in props}
    collisions = []
    for seed in range(args.first_seed, args.first_seed + args.runs):
        run = interp.run(RandomChooser(seed))
        result = verdicts(run, props)
        for p in props:
            if result[p]["verdict"] == "violated":
                counts[p] += 1
        nc = result.get("no_collision", {})
        if nc.get("verdict") == "violated":
            collisions.append({"seed": seed, "time_ms": nc["time_ms"], "robots": nc["robots"],
                               "detail": nc["detail"]})
        print(f"seed {seed}: " + " ".join(f"{p}={result[p]['verdict']}" for p in props),
              file=sys.stderr)
    print(json.dumps({
        "scenario": sc.name,
        "runs": args.runs,
        "first_seed": args.first_seed,
        "violated": counts,
        "collision_rate": counts.get("no_collision", 0) / args.runs,
        "collisions": collisions,
    }, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
