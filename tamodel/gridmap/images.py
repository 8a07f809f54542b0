"""Map images: PGM (P5, P2) decoded here, every other format through Pillow.

PGM is read here so the common map_saver output does not depend on an image
library. Both paths learn the image size from its header and refuse a map larger
than MAX_MAP_CELLS before decoding a single pixel: a 32 KB PNG can claim
12000 x 12000 pixels, and decoding it first would take gigabytes.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from PIL import Image

from tamodel.errors import InputError
from tamodel.gridmap.source import ascii_int, check_cells, read_bytes
from tamodel.limits import MAX_IMAGE_BYTES

FloatArray = npt.NDArray[np.float64]


def read_image(image: Path, yaml_path: Path) -> tuple[FloatArray, FloatArray | None]:
    """Brightness 0..1 per pixel (row 0 at the top) and alpha 0..1 if any pixel is not opaque."""
    data = read_bytes(image, "map image", MAX_IMAGE_BYTES)
    if data[:2] in (b"P5", b"P2"):
        return read_pgm(data, image), None
    if image.suffix.lower() == ".pgm":
        raise InputError(
            image,
            "header",
            "bad magic number",
            expected="P5 or P2",
            found=data[:2].decode("latin-1"),
        )
    return _read_pillow(image, yaml_path)


def _pgm_tokens(data: bytes, count: int, start: int, image: Path) -> tuple[list[bytes], int]:
    """The next `count` whitespace-separated tokens from `start`, skipping `#` comments."""
    tokens: list[bytes] = []
    i, n = start, len(data)
    while len(tokens) < count:
        while i < n and data[i : i + 1].isspace():
            i += 1
        if i < n and data[i : i + 1] == b"#":
            while i < n and data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        if i >= n:
            raise InputError(
                image,
                "header",
                "truncated PGM header",
                expected=f"{count} more numbers",
                found=len(tokens),
            )
        j = i
        while j < n and not data[j : j + 1].isspace() and data[j : j + 1] != b"#":
            j += 1
        tokens.append(data[i:j])
        i = j
    return tokens, i


def _pgm_int(token: bytes, key: str, image: Path, low: int, high: int) -> int:
    text = token.decode("latin-1")
    value = ascii_int(text)
    if value is None or not low <= value <= high:
        raise InputError(
            image, key, "bad PGM header value", expected=f"{low} .. {high}", found=text
        )
    return value


def read_pgm(data: bytes, image: Path) -> FloatArray:
    """Decode a binary (P5, 8 or 16 bit big-endian) or plain (P2) PGM to brightness 0..1."""
    tokens, end = _pgm_tokens(data, 3, 2, image)
    width = _pgm_int(tokens[0], "width", image, 1, 1 << 20)
    height = _pgm_int(tokens[1], "height", image, 1, 1 << 20)
    maxval = _pgm_int(tokens[2], "maxval", image, 1, 65535)
    check_cells(image, "header", width, height)
    count = width * height
    if data[:2] == b"P5":
        values = _p5_pixels(data, end + 1, count, maxval, image)
    else:
        values = _p2_pixels(data, end, count, maxval, image)
    if int(values.max()) > maxval:
        raise InputError(
            image,
            "pixel data",
            "pixel value above maxval",
            expected=f"<= {maxval}",
            found=int(values.max()),
        )
    shade: FloatArray = values.reshape(height, width).astype(np.float64) / float(maxval)
    return shade


def _p5_pixels(data: bytes, start: int, count: int, maxval: int, image: Path) -> npt.NDArray[Any]:
    size = 2 if maxval > 255 else 1
    raster = data[start : start + count * size]
    if len(raster) < count * size:
        raise InputError(
            image,
            "pixel data",
            "truncated PGM: fewer pixels than the header says",
            expected=f"{count} pixels",
            found=len(raster) // size,
        )
    return np.frombuffer(raster, dtype=">u2" if size == 2 else np.uint8)


def _p2_pixels(data: bytes, start: int, count: int, maxval: int, image: Path) -> npt.NDArray[Any]:
    lines = data[start:].decode("latin-1").splitlines()
    words = [w for line in lines for w in line.split("#", 1)[0].split()]
    if len(words) < count:
        raise InputError(
            image,
            "pixel data",
            "truncated PGM: fewer pixels than the header says",
            expected=f"{count} pixels",
            found=len(words),
        )
    values = [ascii_int(w) if len(w) <= 5 else None for w in words[:count]]
    bad = next((w for w, v in zip(words, values, strict=False) if v is None), None)
    if bad is not None:
        raise InputError(
            image, "pixel data", "bad P2 pixel value", expected="an integer", found=bad
        )
    return np.array(values, dtype=np.int64)


_PILLOW_ERRORS = (
    OSError, ValueError, SyntaxError, EOFError, TypeError, Image.DecompressionBombError,
)


def _read_pillow(image: Path, yaml_path: Path) -> tuple[FloatArray, FloatArray | None]:
    """Any other image format: mean of R, G, B (as nav2 does) and alpha when not all opaque."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(image) as img:
                check_cells(image, "size", img.width, img.height)  # from the header alone
                img.load()
                return _pillow_channels(img, image)
    except _PILLOW_ERRORS as exc:
        raise InputError(
            image,
            None,
            "cannot decode the map image",
            found=str(exc),
            hint=f"named by {yaml_path}: image",
        ) from None


def _pillow_channels(img: Image.Image, image: Path) -> tuple[FloatArray, FloatArray | None]:
    if img.mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        values = np.asarray(img).astype(np.float64)
        if values.size and (values.min() < 0 or values.max() > 65535):
            raise InputError(image, None, "unsupported 32-bit image", expected="8 or 16 bit")
        return values / 65535.0, None
    has_alpha = "A" in img.mode or "a" in img.mode or "transparency" in img.info
    rgba = np.asarray(img.convert("RGBA" if has_alpha else "RGB"))
    # the same sums as mean(rgba / 255, axis=2), channel by channel: no 4-channel float copy
    shade: FloatArray = (rgba[:, :, 0] / 255.0 + rgba[:, :, 1] / 255.0
                         + rgba[:, :, 2] / 255.0) / 3.0
    if not has_alpha:
        return shade, None
    alpha: FloatArray = rgba[:, :, 3] / 255.0
    return shade, (alpha if bool((alpha < 1.0).any()) else None)
