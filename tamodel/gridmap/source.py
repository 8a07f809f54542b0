"""The number checks every map decoder shares (files are read by tamodel.files).

A map file is read whole, so its size is checked from the file system first; a
number is accepted only when it is a real YAML number that fits a float (an integer
of 400 digits is not a coordinate), so no decoder ever sees inf or an OverflowError.
"""

from __future__ import annotations

import math
from pathlib import Path

from tamodel.errors import InputError
from tamodel.files import read_bytes, read_text
from tamodel.limits import MAX_MAP_CELLS

__all__ = ["finite", "is_number", "read_bytes", "read_text"]  # the readers live in files


def is_number(value: object) -> bool:
    """A YAML/JSON number (bools are not numbers, though Python says they are ints)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def finite(value: object) -> float | None:
    """The value as a finite float, or None (not a number, nan, inf, or too large a float)."""
    if not is_number(value):
        return None
    try:
        result = float(value)  # type: ignore[arg-type]
    except OverflowError:
        return None
    return result if math.isfinite(result) else None


def ascii_int(text: str) -> int | None:
    """A decimal integer written in ASCII digits only; '5²' and '٥' are not integers."""
    if not text or len(text) > 18 or not all("0" <= c <= "9" for c in text):
        return None
    return int(text)


def check_cells(path: Path, key: str, width: int, height: int) -> None:
    """Refuse a map larger than MAX_MAP_CELLS before any pixel is decoded."""
    if width * height > MAX_MAP_CELLS:
        raise InputError(path, key, "map too large",
                         expected=f"at most {MAX_MAP_CELLS} cells (4096 x 4096)",
                         found=f"{width} x {height}")


def is_file(path: Path) -> bool:
    """Path.is_file that answers False, not an exception, for a NUL byte or a too-long name."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False
