"""The `tamodel` command line: parse arguments, run one command, choose the exit code.

The commands live in rooms of their own (`commands`: map, check, plan, simulate;
`verify`: bmc, prove), sharing `common` (exit codes, output, argument types); this
module holds only the parser and the entry points, so no room imports another in a
circle.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
from collections.abc import Sequence

from tamodel.cli import export, spin, sweep, verify
from tamodel.cli import program as program_cli
from tamodel.cli.commands import cmd_check, cmd_map, cmd_plan, cmd_simulate
from tamodel.cli.common import EXIT_INPUT, EXIT_UNKNOWN, positive_int
from tamodel.errors import InputError
from tamodel.limits import BudgetExceeded


# -- parser -----------------------------------------------------------------------
def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tamodel",
        description="Verify fleets of mobile robots on occupancy-grid maps.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    m = sub.add_parser("map", help="decode a map and print its size and cell counts")
    m.add_argument("file")
    m.add_argument("--resolution", type=float, default=None,
                   help="metres per cell for a MovingAI .map (default 1.0)")
    m.add_argument("--cell-size", type=float, default=None, metavar="S",
                   help="coarsen to S m cells (a whole multiple of the resolution), as "
                   "map.cell_size does")
    m.add_argument("--png", help="write a picture of the map")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_map)

    c = sub.add_parser("check", help="validate a scenario, print routes and timings")
    c.add_argument("scenario")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_check)

    pl = sub.add_parser("plan", help="draw the map, inflated cells and every robot's route")
    pl.add_argument("scenario")
    pl.add_argument("--png", required=True)
    pl.add_argument("--compare", choices=("astar", "study"), default=None,
                    help="draw this planner's routes in a second panel beside the scenario's")
    pl.add_argument("--json", action="store_true")
    pl.set_defaults(func=cmd_plan)

    s = sub.add_parser("simulate", help="one concrete run of the model")
    s.add_argument("scenario")
    s.add_argument("--seed", type=int, default=0, help="seed for the random choices")
    s.add_argument("--choices", help="take the choices from this trace file (no checking)")
    s.add_argument("--replay", help="re-run this trace and check it is reproduced")
    s.add_argument("--horizon", type=positive_int, default=None,
                   help="ms (default: the scenario's)")
    s.add_argument("--trace", help="write the run's trace (JSON) here")
    s.add_argument("--png", help="picture of the run")
    s.add_argument("--gif", help="animation of the run")
    s.add_argument("--rosbag", metavar="DIR", help="write the run as a rosbag2 directory")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_simulate)

    verify.add_commands(sub)
    sweep.add_command(sub)
    program_cli.add_commands(sub)
    export.add_commands(sub)
    spin.add_commands(sub)
    return p


@functools.cache
def _parser() -> argparse.ArgumentParser:
    """One parser per process: a test suite (or a sweep worker) runs many commands in
    one, and building the parser took 5 ms each time; parsing leaves it unchanged."""
    return parser()


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except InputError as e:
        print(f"tamodel: error: {e.message()}", file=sys.stderr)
        return EXIT_INPUT
    except BudgetExceeded as e:  # a budget of the build ran out: unknown, not bad input
        print(f"tamodel: error: {e.message()}", file=sys.stderr)
        return EXIT_UNKNOWN
    except KeyboardInterrupt:
        print("tamodel: interrupted", file=sys.stderr)
        return EXIT_UNKNOWN
    return code


def run_and_exit() -> None:
    """The program's entry point: main(), then exit without tearing the heap down.

    After a z3 run, freeing millions of solver terms one reference at a time took
    longer than the run's last minute (results printed at 29 s, exit at 52 s); the
    output is complete and flushed by then, so skip interpreter teardown.
    """
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (BrokenPipeError, ValueError):
        pass
    os._exit(code)


if __name__ == "__main__":
    run_and_exit()
