"""What every `tamodel` command shares: exit codes, progress, output, argument types,
checked outputs, a scenario loaded and checked.

Exit codes (DESIGN §10): 0 every property holds, 1 a property is violated, 2 bad
input or usage, 3 unknown (timeout or budget). Bad input arrives as an InputError and
is printed as one line on stderr — never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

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
