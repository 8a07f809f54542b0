"""Running the `tamodel` command line in-process, for tests that call it many times.

A subprocess costs an interpreter start and the imports (about a second) per call;
`tamodel.cli.main(argv)` with stdout and stderr captured answers the same question
in milliseconds. A few tests still run the real program to pin the exit codes a
shell sees. A guard (SIGALRM) turns a hang into a test failure instead of a stuck
suite; it is a hang detector, not a speed assertion.
"""

from __future__ import annotations

import contextlib
import io
import signal
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

from tamodel.cli import main

HANG_S = 120


@dataclass(frozen=True)
class Result:
    code: int
    stdout: str
    stderr: str
    traceback: str | None  # the repr of an exception that escaped main(), if any


class Hang(Exception):
    """The command did not return within HANG_S seconds."""


@contextlib.contextmanager
def _guard(seconds: int) -> Iterator[None]:
    def alarm(_sig: int, _frame: FrameType | None) -> None:
        raise Hang(f"no answer within {seconds} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run(*args: str | Path, hang_s: int = HANG_S) -> Result:
    """`tamodel ARGS` in this process: exit code, captured output, any escaped exception."""
    out, err = io.StringIO(), io.StringIO()
    escaped: str | None = None
    code = -1
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), _guard(hang_s):
        try:
            code = main([str(a) for a in args])
        except SystemExit as e:  # argparse: usage errors exit 2
            code = e.code if isinstance(e.code, int) else 2
        except Hang:
            raise
        except BaseException as e:  # noqa: BLE001 - a traceback is exactly what we look for
            escaped = f"{type(e).__name__}: {e}"[:2000]
    return Result(code, out.getvalue(), err.getvalue(), escaped)


def one_error(r: Result) -> str:
    """Assert exit 2, no traceback, and exactly one `tamodel: error:` line; return it."""
    assert r.traceback is None, r.traceback
    assert "Traceback" not in r.stderr, r.stderr
    assert r.code == 2, (r.code, r.stdout[-2000:], r.stderr[-2000:])
    lines = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1, r.stderr[-3000:]
    assert len(lines[0]) <= 700, len(lines[0])
    return lines[0]
