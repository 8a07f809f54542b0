"""Expected verdicts of the bundled scenarios: run them, or print the table afresh.

    python tools/regression.py            # check tests/regression.expect (what the test does)
    python tools/regression.py --print    # the verdicts the code gives now, in the file's format

tests/regression.expect has one line per (scenario, property, engine): the verdict the
command line gives. `engine` is a `tamodel bmc --engine` name (explicit, z3, search) or
prove-<engine> for `tamodel prove --engine` (invariant, explicit). Adding a case is one
line; changing one is a visible diff. The test (tests/test_regression.py) and this
script share `expected`, `groups` and `run_group`.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXPECT = ROOT / "tests" / "regression.expect"
TIMEOUT_S = 120


def expected(path: Path = EXPECT) -> dict[tuple[str, str, str], str]:
    """(scenario, property, engine) -> verdict, from the regression file."""
    out: dict[tuple[str, str, str], str] = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) != 4:
            raise ValueError(f"{path}:{n}: want 'scenario property engine verdict', got {line!r}")
        scenario, prop, engine, verdict = parts
        out[(scenario, prop, engine)] = verdict
    return out


def groups(cases: dict[tuple[str, str, str], str]) -> dict[tuple[str, str], list[str]]:
    """The properties to ask for, per (scenario, engine): one command each."""
    out: dict[tuple[str, str], list[str]] = defaultdict(list)
    for scenario, prop, engine in cases:
        out[(scenario, engine)].append(prop)
    return dict(out)


def command(scenario: str, engine: str, props: list[str], out_dir: Path) -> list[str]:
    verb, _, name = engine.partition("-") if engine.startswith("prove-") else ("bmc", "", engine)
    args = [verb, str(ROOT / "scenarios" / f"{scenario}.yaml"), "--engine", name, "--json",
            "--timeout", str(TIMEOUT_S), "--out", str(out_dir)]
    for p in props:
        args += ["--property", p]
    return args


def run_group(scenario: str, engine: str, props: list[str], out_dir: Path) -> dict[str, str]:
    """Run one command in-process; property -> verdict."""
    from tamodel.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main(command(scenario, engine, props, out_dir))
    data = json.loads(buf.getvalue())
    return {p: data["properties"][p]["verdict"] for p in props}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--print", action="store_true", help="print the verdicts found")
    args = ap.parse_args()
    import tempfile

    cases = expected()
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        for (scenario, engine), props in groups(cases).items():
            t0 = time.monotonic()
            got = run_group(scenario, engine, props, Path(tmp))
            print(f"{scenario} {engine}: {time.monotonic() - t0:.1f} s", file=sys.stderr)
            for p in props:
                want = cases[(scenario, p, engine)]
                if args.print:
                    print(f"{scenario:<26} {p:<14} {engine:<16} {got[p]}")
                elif got[p] != want:
                    bad += 1
                    print(f"{scenario} {p} {engine}: expected {want}, got {got[p]}")
    if not args.print:
        print(f"{len(cases) - bad} passed, {bad} failed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
