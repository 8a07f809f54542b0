"""Engine benchmark: every engine change is measured against this table (run by hand).

    python benchmarks/bench_bmc.py [--timeout S] [--only NAME...] [--engines auto,explicit,z3]
    python benchmarks/bench_bmc.py --only thesis-nonworking-noisy --engines z3 --timeout 30 \
        --profile 10
    python benchmarks/bench_bmc.py --baseline e883c28   # every row before and after, one run

One row per (scenario, engine). Each row runs in a fresh Python subprocess, so rows
do not share caches, the Z3 context or the heap, and the peak memory of a row
(ru_maxrss of that process) is its own. It is a script and not a timed test because
the numbers depend on the machine; docs/performance.md records one run and reads it.

Columns: build = load the scenario + route trees + model network; time = wall time of
`check` to its last verdict (or to the timeout); depth = instants (steps) explored;
solver = share of `time` spent inside Z3 `check` calls (z3 engine only); states =
distinct states stored (explicit) or random runs made (search).
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import io
import json
import os
import platform
import pstats
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
NOISY_PROPS = ("no_collision", "all_reach")
# z3-linear: the z3 engine with DESIGN §7's precomputed collision windows instead of
# the exact polynomial test; k-induction, prove-explicit, prove-invariant: `tamodel
# prove --engine k-induction|explicit|invariant` (unbounded proofs)
ENGINE_NAMES = ("auto", "explicit", "z3", "search", "z3-linear", "k-induction",
                "prove-explicit", "prove-invariant")
SAFETY = ("no_collision", "no_stuck", "in_free_space")


@dataclass(frozen=True)
class Case:
    """One row: a scenario file, an engine, and the properties (None: the scenario's own)."""

    scenario: str
    engine: str
    properties: tuple[str, ...] | None = None


CASES: tuple[Case, ...] = (
    Case("thesis-working", "explicit"),
    Case("thesis-working", "z3"),
    Case("thesis-working", "z3-linear"),
    Case("thesis-nonworking", "explicit"),
    Case("thesis-nonworking", "z3"),
    Case("thesis-nonworking", "z3-linear"),
    Case("thesis-working-noisy", "auto", NOISY_PROPS),
    Case("thesis-working-noisy", "z3", NOISY_PROPS),
    Case("thesis-working-noisy", "z3-linear", NOISY_PROPS),
    Case("thesis-nonworking-noisy", "auto", NOISY_PROPS),
    Case("thesis-nonworking-noisy", "z3", NOISY_PROPS),
    Case("thesis-nonworking-noisy", "z3-linear", NOISY_PROPS),
    Case("corridor-headon", "auto"),
    Case("corridor-headon", "z3"),
    Case("merge-2", "auto"),
    Case("merge-2", "z3"),
    Case("merge-2", "z3-linear"),
    Case("follow-2", "k-induction", ("no_stuck",)),
    Case("follow-2", "prove-invariant", SAFETY),
    Case("merge-2", "prove-explicit", SAFETY),
    Case("merge-2", "prove-invariant", SAFETY),
    Case("thesis-working", "prove-explicit", SAFETY),
    Case("thesis-working", "prove-invariant", SAFETY),
    Case("thesis-nonworking", "prove-invariant", SAFETY),
    Case("warehouse-10-aisles", "prove-invariant", SAFETY),
    Case("small-merge", "k-induction", ("no_collision",)),
    Case("small-merge-any", "auto"),
    Case("small-merge-any", "z3"),
    Case("warehouse-10-aisles", "explicit"),
    Case("warehouse-10-aisles", "z3"),
    Case("warehouse-10", "auto"),
    Case("warehouse-20", "auto"),
)
# z3/explicit time ratios printed under the table (the deterministic thesis cases).
RATIO_SCENARIOS = ("thesis-working", "thesis-nonworking")


# -- the child: one case in this process ---------------------------------------------------
def verdict_text(v: Any) -> str:
    """`holds(horizon)`, `holds(depth)`, `violated@4800ms`, `unknown` — short enough for a row.

    A violation found by random search also names its seed: seed/runs of the row's
    time is roughly when it was found.
    """
    if v.verdict == "violated":
        seed = re.search(r"random search, seed (\d+)", v.detail)
        return f"violated@{v.time_ms}ms" + (f"(seed {seed.group(1)})" if seed else "")
    return f"{v.verdict}({v.scope})" if v.scope else v.verdict


def run_case(case: Case, timeout: float, profile: int) -> dict[str, Any]:
    """Load, build and check one case; the numbers the parent prints, as a JSON-able dict."""
    import tamodel
    from tamodel.engines.dispatch import check
    from tamodel.scenario_loader import load_scenario
    from tamodel.system import build_system

    t0 = time.perf_counter()
    sc = load_scenario(SCENARIOS / f"{case.scenario}.yaml")
    system = build_system(sc)
    build_s = time.perf_counter() - t0
    # engines take the model; a baseline from before the model layer takes the system
    model = getattr(system, "model", system)
    props = list(case.properties or sc.check.properties)
    prof = cProfile.Profile() if profile else None
    t1 = time.perf_counter()
    if prof is not None:
        prof.enable()
    if case.engine == "z3-linear":
        from tamodel.engines.bmc import Bmc

        engine = Bmc(model, props, collision="linear")
        # the engine interface; a baseline from before it has `run`
        result = (engine.check_until(None, timeout) if hasattr(engine, "check_until")
                  else engine.run(None, timeout))
    elif case.engine in ("k-induction", "prove-explicit", "prove-invariant"):
        from tamodel.engines.dispatch import prove

        result = prove(model, props, timeout, engine=case.engine.removeprefix("prove-"))
    else:
        result = check(model, props, case.engine, timeout)
    if prof is not None:
        prof.disable()
    wall = time.perf_counter() - t1
    out: dict[str, Any] = {
        "robots": system.n, "engine": result.engine, "props": len(props),
        "verdicts": " ".join(f"{n}={verdict_text(v)}" for n, v in result.properties.items()),
        "depth": result.depth, "covered": result.covered, "stopped": result.stopped,
        "build_s": build_s, "time_s": wall, "elapsed_s": result.elapsed_s,
        "solver_s": result.solver_s, "solver_calls": result.solver_calls,
        "stats": result.stats,
        "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "code": str(Path(tamodel.__file__).parent.parent),
    }
    if prof is not None:
        text = io.StringIO()
        pstats.Stats(prof, stream=text).sort_stats("cumulative").print_stats(profile)
        out["profile"] = text.getvalue()
    return out


# -- the parent: one subprocess per row, then the table -----------------------------------
def snapshot(rev: str | None = None) -> Path:
    """Copy tamodel/ aside so that every row runs the same code while the tree is edited
    (with `rev`: tamodel/ as committed at that revision, for a baseline)."""
    snap = Path(tempfile.mkdtemp(prefix="bench_bmc-"))
    if rev is None:
        shutil.copytree(ROOT / "tamodel", snap / "tamodel",
                        ignore=shutil.ignore_patterns("__pycache__"))
        return snap
    archive = subprocess.run(["git", "archive", rev, "tamodel"], capture_output=True, cwd=ROOT)
    if archive.returncode != 0:
        raise SystemExit(f"bench_bmc: cannot read tamodel/ at {rev!r}: "
                         f"{archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(snap)], input=archive.stdout, check=True)
    return snap


def spawn(case: Case, timeout: float, profile: int, code: Path) -> dict[str, Any]:
    """Run `case` in a fresh interpreter on the code in `code`; a crash or hang is an `error`."""
    spec = json.dumps({"scenario": case.scenario, "engine": case.engine,
                       "properties": case.properties, "timeout": timeout, "profile": profile})
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", spec]
    hard = 2 * timeout + 120  # engines stop themselves at `timeout`; this catches a hang
    try:
        env = {**os.environ, "PYTHONPATH": str(code)}
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=hard, cwd=ROOT,
                              env=env)
    except subprocess.TimeoutExpired:
        return {"error": f"killed after {hard:.0f} s"}
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"exit {done.returncode}: {last}"}
    data: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return data


def engine_cell(case: Case, row: dict[str, Any]) -> str:
    """The engine asked for, and for `auto` the one that actually ran."""
    ran = row.get("engine", "?")
    return f"auto->{ran}" if case.engine == "auto" else case.engine


def states_cell(row: dict[str, Any]) -> str:
    stats = row.get("stats", {})
    if "states" in stats:
        return str(stats["states"])
    if "runs" in stats:
        return f"{stats['runs']} runs"
    return "-"


def solver_cell(row: dict[str, Any]) -> str:
    if row.get("engine") not in ("z3", "k-induction", "invariant") or not row.get("elapsed_s"):
        return "-"
    share = 100 * row["solver_s"] / row["elapsed_s"]
    return f"{share:.0f}% ({row['solver_calls']})"


def depth_cell(row: dict[str, Any]) -> str:
    if row.get("engine") == "search":
        return "-"
    return str(row["depth"])


HEADER = ("scenario", "robots", "engine", "props", "depth", "time s", "build s",
          "solver", "states", "peak MB", "verdicts")


def cells(case: Case, row: dict[str, Any]) -> tuple[str, ...]:
    """One table row as strings (an `error` row keeps only the message)."""
    if "error" in row:
        return (case.scenario, "-", case.engine, "-", "-", "-", "-", "-", "-", "-",
                f"ERROR {row['error']}")
    verdicts = row["verdicts"] + (f" [stopped: {row['stopped']}]" if row["stopped"] else "")
    return (case.scenario, str(row["robots"]), engine_cell(case, row), str(row["props"]),
            depth_cell(row), f"{row['time_s']:.2f}", f"{row['build_s']:.2f}",
            solver_cell(row), states_cell(row), f"{row['maxrss_mb']:.0f}", verdicts)


COMPARE_HEADER = ("scenario", "engine", "before s", "after s", "after/before", "build before",
                  "build after", "states before", "states after", "verdicts")


def compare_cells(case: Case, b: dict[str, Any], a: dict[str, Any]) -> tuple[str, ...]:
    """One row of the before/after table; the verdicts column says whether they agree."""
    if "error" in a or "error" in b:
        return (case.scenario, case.engine, "-", "-", "-", "-", "-", "-", "-",
                f"ERROR {a.get('error') or b.get('error')}")
    same = a["verdicts"] == b["verdicts"]
    ratio = a["time_s"] / b["time_s"] if b["time_s"] > 0 else float("nan")
    return (case.scenario, engine_cell(case, a), f"{b['time_s']:.2f}", f"{a['time_s']:.2f}",
            f"{ratio:.2f}", f"{b['build_s']:.2f}", f"{a['build_s']:.2f}", states_cell(b),
            states_cell(a), ("same: " if same else f"CHANGED from {b['verdicts']}: ")
            + a["verdicts"])


def table(rows: list[tuple[str, ...]]) -> str:
    """Plain-text table, columns padded to their widest cell (the last one is not padded)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for r in rows:
        parts = [c.rjust(w) if c[:1].isdigit() or c == "-" else c.ljust(w)
                 for c, w in zip(r[:-1], widths, strict=False)]
        lines.append("  ".join(parts + [r[-1]]))
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def ratios(results: list[tuple[Case, dict[str, Any]]]) -> list[str]:
    """z3 time over explicit time for the cases run with both engines."""
    out = []
    for name in RATIO_SCENARIOS:
        times = {c.engine: r["time_s"] for c, r in results
                 if c.scenario == name and "error" not in r}
        if "z3" in times and "explicit" in times and times["explicit"] > 0:
            out.append(f"{name}: z3/explicit = {times['z3']:.2f} s / {times['explicit']:.2f} s"
                       f" = {times['z3'] / times['explicit']:.1f}x")
    return out


def machine() -> str:
    """nproc, CPU model, Python and Z3 versions, date: what a reader needs to compare."""
    import z3

    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"machine: nproc {os.cpu_count()}, {cpu}, Python {platform.python_version()}, "
            f"z3 {z3.get_version_string()}, {datetime.date.today().isoformat()}")


def code_version() -> str:
    """The commit measured, and whether tamodel/ had uncommitted changes (rows differ then)."""
    def git(*args: str) -> str:
        done = subprocess.run(["git", *args], capture_output=True, text=True, cwd=ROOT)
        return done.stdout.rstrip() if done.returncode == 0 else ""

    head = git("rev-parse", "--short", "HEAD") or "unknown"
    dirty = [line[3:] for line in git("status", "--porcelain", "--", "tamodel").splitlines()]
    return f"code: commit {head}" + (f" + uncommitted {', '.join(dirty)}" if dirty else "")


def selected(only: list[str] | None, engines: list[str]) -> list[Case]:
    names = {c.scenario for c in CASES}
    for n in only or []:
        if n not in names:
            known = ", ".join(sorted(names))
            raise SystemExit(f"bench_bmc: unknown scenario {n!r}; known: {known}")
    return [c for c in CASES if (not only or c.scenario in only) and c.engine in engines]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--timeout", type=float, default=120.0, help="seconds per case (default 120)")
    p.add_argument("--only", nargs="+", metavar="NAME", help="scenario names to run")
    p.add_argument("--engines", default=",".join(ENGINE_NAMES),
                   help="comma list of the rows' engines to keep (auto rows say what ran)")
    p.add_argument("--profile", type=int, default=0, metavar="N",
                   help="cProfile each case and print its top N cumulative entries")
    p.add_argument("--baseline", metavar="REV",
                   help="also run every row on tamodel/ at git revision REV, interleaved "
                   "with the current code, and print both with their time ratio")
    p.add_argument("--child", help=argparse.SUPPRESS)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.child:
        spec = json.loads(args.child)
        props = tuple(spec["properties"]) if spec["properties"] else None
        case = Case(spec["scenario"], spec["engine"], props)
        print(json.dumps(run_case(case, spec["timeout"], spec["profile"])))
        return 0
    engines = [e.strip() for e in args.engines.split(",") if e.strip()]
    bad = [e for e in engines if e not in ENGINE_NAMES]
    if bad:
        raise SystemExit(f"bench_bmc: unknown engine {bad[0]!r}; known: {', '.join(ENGINE_NAMES)}")
    cases = selected(args.only, engines)
    print(machine(), flush=True)
    print(code_version(), flush=True)
    print(f"timeout {args.timeout:g} s per case; one subprocess per row, all on a snapshot of "
          "tamodel/ taken at the start", flush=True)
    code = snapshot()
    base = snapshot(args.baseline) if args.baseline else None
    results = []
    before: list[dict[str, Any]] = []
    try:
        for case in cases:
            print(f"  running {case.scenario} / {case.engine} ...", file=sys.stderr, flush=True)
            if base is not None:  # interleaved, so both see the same machine load
                before.append(spawn(case, args.timeout, args.profile, base))
            results.append((case, spawn(case, args.timeout, args.profile, code)))
    finally:
        shutil.rmtree(code, ignore_errors=True)
        if base is not None:
            shutil.rmtree(base, ignore_errors=True)
    for _, row in results:
        if row.get("code", str(code)) != str(code):
            raise SystemExit(f"bench_bmc: a row ran the code in {row['code']}, not the snapshot")
    print(table([HEADER] + [cells(c, r) for c, r in results]))
    for line in ratios(results):
        print(line)
    if before:
        print(f"\nbefore ({args.baseline}) and after, same rows, interleaved in this run:")
        print(table([COMPARE_HEADER] + [compare_cells(c, b, r)
                                        for (c, r), b in zip(results, before, strict=True)]))
    for case, row in results:
        if row.get("profile"):
            print(f"\nprofile of {case.scenario} / {case.engine} (top {args.profile} cumulative):")
            print(row["profile"].rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
