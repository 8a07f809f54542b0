"""Writing output files atomically: a reader never sees half a file.

Every file tamodel writes (traces, pictures) goes through a temporary file in the
target directory and a rename, so a crash, a full disk or Ctrl-C leaves either the
old file or none. A write that fails is bad input (the path), reported as one line.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from tamodel.errors import InputError


def read_bytes(path: Path, what: str, limit: int) -> bytes:
    """Read a whole file of at most `limit` bytes; every OS failure is an InputError."""
    try:
        size = path.stat().st_size
        if size > limit:
            raise InputError(path, None, f"the {what} is too large",
                             expected=f"at most {limit} bytes", found=size)
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, None, f"{what} not found") from None
    except IsADirectoryError:
        raise InputError(path, None, f"is a directory, not a {what}") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read the {what}", found=exc.strerror) from None


def read_text(path: Path, what: str, limit: int) -> str:
    """A text file (UTF-8, ASCII included) of at most `limit` bytes: scenarios, map
    YAML, MovingAI files and traces all come through here."""
    raw = read_bytes(path, what, limit)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(path, None, f"{what} is not text (UTF-8/ASCII)",
                         found=f"byte {exc.start}") from None


def write_atomic(path: Path, write: Callable[[BinaryIO], object], what: str = "file") -> None:
    path = Path(path)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                        dir=path.parent or Path("."))
    except OSError as exc:
        raise InputError(path, None, f"cannot write the {what}", found=exc.strerror) from None
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "wb") as out:
            write(out)
        tmp.chmod(0o644)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise InputError(path, None, f"cannot write the {what}", found=exc.strerror) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def check_output(path: Path, key: str, *, directory: bool = False,
                 make_parents: bool = False) -> None:
    """Refuse, before any work, an output that could not be written after an hour's run.

    `path` is a file to write (or, with `directory`, a directory to write files into,
    created with its parents). The nearest existing directory on the way must accept
    a new file: that is tried for real (a temporary file made and removed), because
    permission bits do not tell a read-only mount or a root-owned directory apart.
    """
    path = Path(path)
    what = "a directory for the output files" if directory else "a file path"
    try:
        if path.exists() and path.is_dir() != directory:
            problem = "exists and is not a directory" if directory else "is a directory"
            raise InputError(path, key, problem, expected=what)
        if directory:
            nearest = path
        else:
            nearest = path.parent if str(path.parent) else Path(".")
            if not make_parents and not nearest.is_dir():
                raise InputError(path, key, "its directory does not exist", found=str(nearest))
        while not nearest.exists():
            nearest = nearest.parent
        if not nearest.is_dir():
            raise InputError(path, key, f"{nearest} is a file, not a directory", expected=what)
        with tempfile.TemporaryFile(dir=nearest, prefix=".tamodel-check."):
            pass
    except InputError:
        raise
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(path, key, "cannot write here", found=reason, expected=what) from None
