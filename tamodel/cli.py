"""The `tamodel` command line: parse arguments, run one job, print, choose the exit code.

Exit codes (DESIGN §10): 0 every property holds, 1 a property is violated, 2 bad
input or usage, 3 unknown (timeout or limit). Bad input arrives here as an
InputError and is printed as one line on stderr — never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tamodel.errors import InputError
from tamodel.files import check_output
from tamodel.limits import MAX_HORIZON_MS, MAX_TIMEOUT_S
from tamodel.scenario import Scenario

EXIT_OK, EXIT_VIOLATED, EXIT_INPUT, EXIT_UNKNOWN = 0, 1, 2, 3


def progress(msg: str) -> None:
    """Progress lines for long work go to stderr so --json output stays clean."""
    print(f"tamodel: {msg}", file=sys.stderr, flush=True)


def emit(args: argparse.Namespace, data: dict[str, Any], text: Callable[[], str]) -> None:
    """Print the result; a reader that went away (`| head`) must not change the exit code."""
    out = json.dumps(data, indent=2) if getattr(args, "json", False) else text()
    try:
        print(out, flush=True)
    except BrokenPipeError:
        # later flushes (at interpreter exit) would raise again: point stdout at devnull
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def positive_float(text: str) -> float:
    """argparse type for seconds: a timeout of 0 or less is a usage error, not 'no limit'."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:  # also rejects nan
        raise argparse.ArgumentTypeError(f"must be > 0, found {text}")
    if not value <= MAX_TIMEOUT_S:  # inf is not a timeout: the engines need a deadline
        raise argparse.ArgumentTypeError(f"must be at most {MAX_TIMEOUT_S:g} s, found {text}")
    return value


def positive_int(text: str) -> int:
    """argparse type for depths and horizons (steps, ms): at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 1 <= value <= MAX_HORIZON_MS:
        raise argparse.ArgumentTypeError(f"must be 1..{MAX_HORIZON_MS}, found {value}")
    return value


def check_outputs(args: argparse.Namespace, files: Sequence[str] = ("png", "gif", "trace"),
                  directory: str | None = None) -> None:
    """Refuse unusable output paths before any work, so a failure writes nothing at all.

    Checked up front because the outputs are written one after another: a picture that
    cannot be written after the trace was would leave half the results behind.
    """
    for name in files:
        value = getattr(args, name, None)
        if value:
            check_output(Path(value), f"--{name}", make_parents=name == "trace")
    value = getattr(args, directory, None) if directory else None
    if value:
        check_output(Path(value), f"--{directory}", directory=True)


def load_checked_scenario(path: Path) -> Scenario:
    """Load a scenario and stop at the first blocked or unreachable start/goal.

    Without this, model building fails later with a message that names neither the
    file nor the robots[i] key; `tamodel check` reports the same errors.
    """
    from tamodel.checks import check_endpoints
    from tamodel.scenario_loader import load_scenario

    sc = load_scenario(path)
    errors, _ = check_endpoints(sc)
    if errors:
        raise errors[0]
    return sc


# -- map --------------------------------------------------------------------------
def cmd_map(args: argparse.Namespace) -> int:
    from tamodel.gridmap import load_map, map_summary

    check_outputs(args, ("png",))
    m = load_map(Path(args.file), args.resolution)
    data = map_summary(m)
    if args.png:
        from tamodel.pictures import map_image, save_png

        save_png(map_image(m), Path(args.png))
        data["png"] = args.png

    def text() -> str:
        ox, oy, oyaw = m.origin
        lines = [
            f"map {args.file}",
            f"  size        {m.width} x {m.height} cells",
            f"  resolution  {m.resolution:g} m/cell",
            f"  origin      ({ox:g}, {oy:g}, yaw {oyaw:g})",
            f"  free        {data['free']}",
            f"  occupied    {data['occupied']}",
            f"  unknown     {data['unknown']}",
        ]
        if args.png:
            lines.append(f"  picture     {args.png}")
        return "\n".join(lines)

    emit(args, data, text)
    return EXIT_OK


# -- check / plan -----------------------------------------------------------------
def cmd_check(args: argparse.Namespace) -> int:
    from tamodel.checks import check_scenario
    from tamodel.routes import tree_size
    from tamodel.scenario_loader import load_scenario

    sc = load_scenario(Path(args.scenario))
    report = check_scenario(sc)
    if not report.errors:
        from tamodel.system import build_system

        progress("building route trees and the model network")
        try:
            system = build_system(sc)
        except InputError as e:
            report.errors.append(e)
        else:
            report.horizon = system.horizon
            for k, (rid, (routes, cells)) in enumerate(tree_size(system.trees).items()):
                report.route_trees[rid] = {"routes": routes, "cells": cells}
                report.robots[k]["undisturbed_ms"] = system.undisturbed_ms[k]

    def text() -> str:
        lines = [f"scenario {sc.name} ({args.scenario}): {len(sc.robots)} robots on "
                 f"{sc.map.width}x{sc.map.height} map, {sc.map.resolution:g} m/cell"]
        lines.append("  robot  speed  start     goal      moves  length  edge/diag ms  "
                     "undisturbed  route tree")
        for r in report.robots:
            tree = report.route_trees.get(r["id"])
            lines.append(
                f"  {r['id']:<6} {r['speed']:<5g}  {_cell(r['start']):<9} {_cell(r['goal']):<9} "
                f"{_opt(r['route_length']):>5}  {_opt(r['route_m']):>5} m "
                f"{r['edge_ms']:>5}/{r['diagonal_ms']:<6}  "
                f"{_opt(r.get('undisturbed_ms')):>8} ms  "
                + (f"{tree['routes']} routes, {tree['cells']} cells" if tree else "-")
            )
        if report.horizon is not None:
            lines.append(f"  horizon {report.horizon} ms")
        lines += [f"warning: {w}" for w in report.warnings]
        if not report.errors:
            lines.append("ok")
        return "\n".join(lines)

    emit(args, report.to_json(), text)
    for err in report.errors:  # bad input: one line each on stderr, as every command does
        print(f"tamodel: error: {err.message()}", file=sys.stderr)
    return EXIT_INPUT if report.errors else EXIT_OK


def _cell(c: Sequence[int]) -> str:
    return f"({c[0]},{c[1]})"


def _opt(x: object) -> str:
    return "-" if x is None else str(x)


def cmd_plan(args: argparse.Namespace) -> int:
    from tamodel.checks import check_endpoints
    from tamodel.plan_picture import plan_png
    from tamodel.scenario_loader import load_scenario

    check_outputs(args, ("png",))
    sc = load_scenario(Path(args.scenario))
    errors, routes = check_endpoints(sc)
    if errors:
        raise errors[0]
    compare = None
    if args.compare:
        errors, other = check_endpoints(sc, args.compare)
        if errors:
            raise errors[0]
        compare = (args.compare, other)
    plan_png(sc, routes, Path(args.png), compare)
    data: dict[str, Any] = {
        "png": args.png, "robots": [{"id": rid, "route": [list(c) for c in cells]}
                                    for rid, cells in routes.items()]}
    if compare is not None:
        data["compare"] = {"algorithm": compare[0], "robots": [
            {"id": rid, "route": [list(c) for c in cells]} for rid, cells in compare[1].items()]}
    emit(args, data, lambda: "\n".join(
        [f"{rid}: {len(cells) - 1} moves" for rid, cells in routes.items()]
        + [f"picture {args.png}"]))
    return EXIT_OK


# -- simulate ---------------------------------------------------------------------
def cmd_simulate(args: argparse.Namespace) -> int:
    from tamodel.run_report import run_json, run_text
    from tamodel.simulate import (
        Interpreter,
        ListChooser,
        RandomChooser,
        ReplayError,
        verdicts,
    )
    from tamodel.system import build_system
    from tamodel.trace import load_trace

    check_outputs(args)
    scenario_path = Path(args.scenario)
    sc = load_checked_scenario(scenario_path)
    progress("building the model network")
    system = build_system(sc)
    interp = Interpreter(system.model)
    replayed = None
    if args.replay:
        replayed = load_trace(Path(args.replay))
        if replayed.digest != sc.digest:
            raise InputError(args.replay, "digest",
                             "the trace was made for a different scenario (scenario hash "
                             "mismatch): it cannot replay here",
                             expected=sc.digest[:16], found=replayed.digest[:16])
        chooser: Any = ListChooser(replayed.choices)
        horizon = replayed.horizon
        stop_on: list[str] | None = replayed.stop_on
    elif args.choices:
        chooser = ListChooser(load_trace(Path(args.choices)).choices, strict=False)
        horizon = args.horizon
        stop_on = None
    else:
        chooser = RandomChooser(args.seed)
        horizon = args.horizon
        stop_on = None
    if horizon is not None:  # --horizon, or the replayed trace's
        from tamodel.limits import check_horizon

        check_horizon(sc, horizon, "--horizon" if replayed is None else "horizon of the trace")
    progress("running")
    t0 = time.perf_counter()
    try:
        run = interp.run(chooser, horizon, stop_on=stop_on)
    except ReplayError as e:
        raise InputError(args.replay or args.choices, "choices", str(e)) from None
    elapsed = time.perf_counter() - t0
    props = list(sc.check.properties)
    if "no_livelock" not in props:
        props.append("no_livelock")
    run.trace.properties = verdicts(run, props)
    mismatch = None
    if replayed is not None:
        from tamodel.replay import first_difference

        mismatch = first_difference(replayed, run.trace)
        left = chooser.unused()
        if mismatch is None and left:
            mismatch = f"{len(left)} recorded choices were never asked for (first: {left[0]})"
    trace_path = Path(args.trace) if args.trace else None
    if trace_path:
        try:
            run.trace.write(trace_path)
        except OSError as e:
            raise InputError(trace_path, "--trace", "cannot write the trace",
                             found=e.strerror) from None
    if args.png:
        from tamodel.trace_pictures import run_png

        run_png(system, run.trace, Path(args.png))
    if args.gif:
        from tamodel.trace_pictures import run_gif

        run_gif(system, run.trace, Path(args.gif))
    data = run_json(run, trace_path)
    data["elapsed_s"] = round(elapsed, 3)
    if replayed is not None:
        data["replay"] = {"reproduced": mismatch is None, "difference": mismatch}
    emit(args, data, lambda: run_text(system, run, trace_path, elapsed, mismatch, replayed))
    if mismatch is not None:
        return EXIT_VIOLATED
    verdict_codes = [p["verdict"] for p in run.trace.properties.values()]
    return EXIT_VIOLATED if "violated" in verdict_codes else EXIT_OK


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
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_simulate)

    from tamodel.verify_cli import add_commands

    add_commands(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except InputError as e:
        print(f"tamodel: error: {e.message()}", file=sys.stderr)
        return EXIT_INPUT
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
