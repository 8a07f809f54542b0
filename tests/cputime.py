"""CPU seconds per test, for comparing two runs of the suite on a shared machine.

Not loaded by default. `CPUTIME_DIR=DIR python -m pytest -q -p tests.cputime` writes,
per worker, one line per test into DIR/<worker>.txt: this process's CPU seconds
(`time.process_time`, setup + call + teardown), the CPU seconds of child processes that
ended meanwhile (gcc, pan, subprocess tests: `RUSAGE_CHILDREN`), the wall seconds, and
the node id. `python -m tests.cputime DIR` sums them per file. Wall time per test
(`--durations`) doubles when other engineers load the 2 cores; CPU seconds move much
less, so a before/after pair in one sitting compares CPU (docs/performance.md).
"""

from __future__ import annotations

import collections
import os
import resource
import sys
import time
from collections.abc import Generator
from pathlib import Path

import pytest


def _children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None
                            ) -> Generator[None, None, None]:
    own, children, wall = time.process_time(), _children(), time.perf_counter()
    yield
    where = os.environ.get("CPUTIME_DIR")
    if where:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        with open(Path(where) / f"{worker}.txt", "a") as out:
            out.write(f"{time.process_time() - own:.3f} {_children() - children:.3f} "
                      f"{time.perf_counter() - wall:.3f} {item.nodeid}\n")


def summary(where: Path) -> str:
    """Per file: CPU seconds (own + children) and summed wall seconds, largest first."""
    cpu: dict[str, float] = collections.defaultdict(float)
    wall: dict[str, float] = collections.defaultdict(float)
    for path in where.glob("*.txt"):
        for line in path.read_text().splitlines():
            own, children, w, node = line.split(" ", 3)
            name = node.split("::")[0]
            cpu[name] += float(own) + float(children)
            wall[name] += float(w)
    rows = [f"{sum(cpu.values()):8.1f} CPU s {sum(wall.values()):8.1f} wall s  (all)"]
    rows += [f"{cpu[f]:8.1f} CPU s {wall[f]:8.1f} wall s  {f}"
             for f in sorted(cpu, key=lambda f: -cpu[f])]
    return "\n".join(rows)


if __name__ == "__main__":
    print(summary(Path(sys.argv[1])))
