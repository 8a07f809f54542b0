"""`tamodel bmc` and `tamodel prove`: run the engines, write traces and pictures, report.

The parser (tamodel/cli/__init__.py) stays a table of commands; this room holds what
a verification run prints.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from tamodel.cli.common import (
    EXIT_OK,
    EXIT_UNKNOWN,
    EXIT_VIOLATED,
    check_outputs,
    emit,
    load_checked_scenario,
    positive_float,
    positive_int,
    progress,
)
from tamodel.engines.dispatch import ENGINES, PROVE_ENGINES, check, prove
from tamodel.engines.results import CheckResult, EngineError
from tamodel.errors import InputError
from tamodel.run_report import collision_text
from tamodel.scenario import PROPERTIES
from tamodel.trace_view import TraceView


def _setup(args: argparse.Namespace) -> tuple[Any, list[str]]:
    from tamodel.system import build_system

    check_outputs(args, ("png", "gif"), directory="out")
    sc = load_checked_scenario(Path(args.scenario))
    props = list(args.property or sc.check.properties)
    for p in props:
        if p not in PROPERTIES:
            raise InputError(None, "--property", "unknown property",
                             expected=" | ".join(PROPERTIES), found=p)
    if getattr(args, "horizon", None) is not None:
        from tamodel.limits import check_horizon

        check_horizon(sc, args.horizon, "--horizon")
    progress("building route trees and the model network")
    return build_system(sc), props


def _write_outputs(args: argparse.Namespace, system: Any, result: CheckResult) -> dict[str, str]:
    """Trace files for every counterexample; pictures of the first (collisions first)."""
    out_dir = Path(args.out)
    traces: dict[str, str] = {}
    runs = [(n, v) for n, v in result.properties.items() if v.run is not None]
    for name, verdict in runs:
        assert verdict.run is not None
        verdict.run.trace.properties = {n: v.to_json() for n, v in result.properties.items()}
        path = out_dir / f"{system.scenario.name}.{name}.trace.json"
        try:
            verdict.run.trace.write(path)
        except OSError as e:
            raise InputError(path, "--out", "cannot write the trace", found=e.strerror) from None
        traces[name] = str(path)
    runs.sort(key=lambda nv: nv[0] != "no_collision")
    if runs and (args.png or args.gif):
        from tamodel.trace_pictures import run_gif, run_png

        trace = runs[0][1].run.trace  # type: ignore[union-attr]
        if args.png:
            run_png(system, trace, Path(args.png))
        if args.gif:
            run_gif(system, trace, Path(args.gif))
    return traces


def _report(args: argparse.Namespace, system: Any, result: CheckResult, what: str) -> int:
    traces = _write_outputs(args, system, result)
    props: dict[str, Any] = {}
    for name, v in result.properties.items():
        entry = v.to_json()
        if name in traces:
            entry["trace"] = traces[name]
        props[name] = entry
    # per-robot outcome (DESIGN §10 `robots`): of the first counterexample, or else of one
    # run of the model (seed 0; with no choices in the scenario it is the only run)
    first = next((v.run for v in result.properties.values() if v.run is not None), None)
    if first is None:
        from tamodel.simulate import Interpreter, RandomChooser

        # bounded by what is left of --timeout; a run cut short reports the modes it reached
        first = Interpreter(system.model).run(RandomChooser(0), result.horizon, record_steps=False,
                                        deadline=getattr(args, "deadline", None))
    robots = [r.to_json() for r in first.robots]
    data = {
        "properties": props,
        "robots": robots,
        "engine": result.engine,
        "depth": result.depth,
        "horizon_ms": result.horizon,
        "covered": result.covered,
        "elapsed_s": round(result.elapsed_s, 3),
        "solver_calls": result.solver_calls,
        "solver_s": round(result.solver_s, 3),
        "stopped": result.stopped or None,
        "stats": result.stats,
    }

    def text() -> str:
        lines = [f"{what} {system.scenario.name}: engine {result.engine}, depth {result.depth}, "
                 f"horizon {result.horizon} ms, {result.elapsed_s:.2f} s "
                 f"({result.solver_calls} solver calls, {result.solver_s:.2f} s in the solver)"]
        for name, v in result.properties.items():
            line = f"  {name:<14} {v.verdict.upper():<9}"
            if v.verdict == "violated":
                line += f" at {v.time_ms} ms (depth {v.depth}): {v.detail}"
                if name in traces:
                    line += f"\n  {'':<14} trace {traces[name]}"
            else:
                line += f" {v.detail}"
            lines.append(line)
        hit = result.witness("no_collision") if "no_collision" in result.properties else None
        if hit is not None:  # the report reads the typed trace view, like the pictures
            contact = TraceView.of(hit.trace, system.scenario.robots).collision
            if contact is not None:
                lines.append(f"  {collision_text(contact)}")
        if result.stopped:
            lines.append(f"  stopped: {result.stopped}")
        return "\n".join(lines)

    emit(args, data, text)
    verdicts = [v.verdict for v in result.properties.values()]
    if "violated" in verdicts:
        return EXIT_VIOLATED
    if "unknown" in verdicts:
        return EXIT_UNKNOWN
    return EXIT_OK


# seconds of --timeout kept back for writing traces and pictures after the engines stop
OUTPUT_RESERVE_S = 3.0


def _budget(args: argparse.Namespace, started: float) -> float:
    """What is left of --timeout for the engines: the timeout is for the whole command."""
    return max(1.0, float(args.timeout) - (time.monotonic() - started) - OUTPUT_RESERVE_S)


def cmd_bmc(args: argparse.Namespace) -> int:
    started = time.monotonic()
    args.deadline = started + float(args.timeout) - 0.5
    system, props = _setup(args)
    try:
        result = check(system.model, props, args.engine, _budget(args, started), args.depth,
                       args.horizon, progress, max_states=args.max_states)
    except EngineError as e:
        # a disagreement between engine and interpreter is a tamodel bug: say so, exit 3
        print(f"tamodel: internal engine error (please report): {e}", file=sys.stderr)
        return 3
    return _report(args, system, result, "bmc")


def cmd_prove(args: argparse.Namespace) -> int:
    started = time.monotonic()
    args.deadline = started + float(args.timeout) - 0.5
    system, props = _setup(args)
    try:
        result = prove(system.model, props, _budget(args, started), progress, args.engine,
                       max_states=args.max_states)
    except EngineError as e:
        print(f"tamodel: internal engine error (please report): {e}", file=sys.stderr)
        return 3
    return _report(args, system, result, "prove")


def add_commands(sub: Any) -> None:
    b = sub.add_parser("bmc", help="bounded model checking of the scenario's properties")
    b.add_argument("scenario")
    b.add_argument("--depth", type=positive_int, default=None,
                   help="steps (instants) to unroll; default: up to the horizon")
    b.add_argument("--property", action="append", choices=PROPERTIES,
                   help="check this property (repeatable; default: the scenario's)")
    b.add_argument("--engine", choices=ENGINES, default="auto")
    b.add_argument("--timeout", type=positive_float, default=120.0,
                   help="seconds for the whole command, model build and pictures included "
                   "(default 120)")
    b.add_argument("--horizon", type=positive_int, default=None,
                   help="ms (default: the scenario's)")
    b.add_argument("--max-states", type=positive_int, default=None,
                   help="explicit engine: states to store before answering unknown (default: "
                   "what fits 512 MB, from the size of one state)")
    b.add_argument("--out", default="tamodel-out", help="directory for counterexample traces")
    b.add_argument("--png", help="picture of the first counterexample")
    b.add_argument("--gif", help="animation of the first counterexample")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=cmd_bmc)

    p = sub.add_parser("prove", help="unbounded proof of the scenario's properties")
    p.add_argument("scenario")
    p.add_argument("--property", action="append", choices=PROPERTIES)
    p.add_argument("--engine", choices=PROVE_ENGINES, default="invariant",
                   help="invariant: exhaustive state space, checked inductive in Z3 "
                   "(default); explicit: the state space alone; k-induction: Z3 from an "
                   "arbitrary state, experimental (finds counterexamples, rarely proves)")
    p.add_argument("--timeout", type=positive_float, default=300.0,
                   help="seconds for the whole command (default 300)")
    p.add_argument("--max-states", type=positive_int, default=None,
                   help="states to store before answering unknown (default: what fits 512 MB)")
    p.add_argument("--out", default="tamodel-out")
    p.add_argument("--png")
    p.add_argument("--gif")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_prove)
