"""Every thesis verdict from every engine, one CLI run each (the README's thesis table).

    python benchmarks/thesis_verdicts.py [--timeout 60] [--out DIR] > verdicts.jsonl

Runs `tamodel bmc SCENARIO --engine E` for E in auto, explicit, z3, search and
`tamodel prove SCENARIO --engine E` for E in invariant, explicit, k-induction on the
four thesis scenarios, with --json, and prints one JSON line per run: scenario,
command, engine, exit code, wall time, and per property the verdict, the violation
time and the detail. Run it with PYTHONPATH pointing at another checkout (and
--root at its scenarios) to measure that version the same way.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

SCENARIOS = ("thesis-working", "thesis-nonworking", "thesis-working-noisy",
             "thesis-nonworking-noisy")
RUNS = [("bmc", e) for e in ("auto", "explicit", "z3", "search")] + [
    ("prove", e) for e in ("invariant", "explicit", "k-induction")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--root", default=str(Path(__file__).resolve().parent.parent))
    ap.add_argument("--out", default="tamodel-out/verdicts")
    ap.add_argument("--only", action="append", help="scenario names (default: all four)")
    args = ap.parse_args(argv)
    for name in args.only or SCENARIOS:
        scenario = Path(args.root) / "scenarios" / f"{name}.yaml"
        for command, engine in RUNS:
            cmd = [sys.executable, "-m", "tamodel", command, str(scenario), "--engine", engine,
                   "--timeout", str(args.timeout), "--out", f"{args.out}/{name}-{command}-{engine}",
                   "--json"]
            t0 = time.perf_counter()
            res = subprocess.run(cmd, capture_output=True, text=True, check=False)
            wall = time.perf_counter() - t0
            row: dict[str, object] = {"scenario": name, "command": command, "engine": engine,
                                      "exit": res.returncode, "wall_s": round(wall, 1)}
            try:
                data = json.loads(res.stdout)
            except json.JSONDecodeError:
                row["error"] = res.stderr.strip().splitlines()[-1:]
            else:
                row["properties"] = {
                    p: {k: v.get(k) for k in ("verdict", "time_ms", "detail", "trace", "scope")
                        if k in v}
                    for p, v in data.get("properties", {}).items()}
            print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
