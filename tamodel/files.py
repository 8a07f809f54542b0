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
