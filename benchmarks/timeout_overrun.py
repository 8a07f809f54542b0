"""How far past --timeout a command runs, over small random scenarios like the fuzz suite's.

    python benchmarks/timeout_overrun.py [TIMEOUT_S] [SCENARIOS]   (default 8 s, 8)

Each scenario (two robots in the fuzz suite's 8x6 room, phase "any", back-off
choices, no_livelock included) runs under bmc explicit/z3/search and prove
invariant/k-induction as a real subprocess; prints wall time minus the timeout.
"""

from __future__ import annotations

import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from test_fuzz import FREE_CELLS, scenario_doc  # noqa: E402

COMMANDS = (["bmc", "--engine", "explicit"], ["bmc", "--engine", "z3"],
            ["bmc", "--engine", "search"], ["prove"], ["prove", "--engine", "k-induction"])


def main() -> None:
    timeout = float(sys.argv[1]) if len(sys.argv) > 1 else 8.0
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 8
    rng = random.Random(13)
    out = Path(tempfile.mkdtemp())
    overruns: dict[str, list[float]] = {}
    for i in range(count):
        doc = scenario_doc()
        cells = rng.sample(FREE_CELLS, 4)
        doc["robots"] = [{"id": r, "start": {"cell": list(cells[2 * k])},
                          "goal": {"cell": list(cells[2 * k + 1])},
                          "speed": rng.choice([0.3, 0.5, 0.8])} for k, r in enumerate("ab")]
        doc["laser"]["phase"] = "any"
        doc["timing"]["jitter"] = rng.choice([0, 20])
        doc["recovery"]["backoff_steps"] = [1, 2]
        doc["check"]["properties"] = ["no_collision", "no_stuck", "all_reach", "no_livelock"]
        path = out / f"s{i}.yaml"
        path.write_text(yaml.safe_dump(doc))
        for cmd in COMMANDS:
            t0 = time.monotonic()
            r = subprocess.run([sys.executable, "-m", "tamodel", cmd[0], str(path), *cmd[1:],
                                "--timeout", str(timeout), "--out", str(out)],
                               capture_output=True, text=True, cwd=ROOT, check=False)
            wall = time.monotonic() - t0
            overruns.setdefault(" ".join(cmd), []).append(wall - timeout)
            print(f"s{i} {' '.join(cmd):28} exit {r.returncode} wall {wall:6.2f} s", flush=True)
    for name, values in overruns.items():
        print(f"{name:28} max overrun {max(values):+.2f} s, mean "
              f"{sum(values) / len(values):+.2f} s over {len(values)} runs")


if __name__ == "__main__":
    main()
