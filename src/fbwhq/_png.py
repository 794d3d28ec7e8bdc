"""A small PNG writer for 8-bit pixel buffers (layer 1: numpy and zlib; imports only :mod:`fbwhq.errors`).

:func:`encode_png` writes what matplotlib's PNG save (``matplotlib.image.imsave`` -> Pillow's
``PngImagePlugin``) writes for the report's figures -- the signature, ``IHDR``, the text chunks of the
metadata (``tEXt`` for Latin-1 text, else an uncompressed ``iTXt``, as Pillow's ``PngInfo.add_text``),
``pHYs`` for the dpi (pixels per metre, rounded as Pillow rounds them), one ``IDAT`` and ``IEND`` -- with
a different encoding of the same pixels: every row given the PNG *Up* filter (the byte above subtracted,
modulo 256; computed in numpy, :data:`ROWS` rows at a time) and the stream deflated by the standard
library's zlib at :data:`LEVEL`. Pillow instead tries all five filters on every row and keeps the
one with the smallest sum of absolute values, which costs more than it saves here: on the report's
figures this writer is about 2.4x faster than Pillow at zlib level 2 (files +0.7 % in all;
benchmarks/results/figures-png.md). The same pixels give the same bytes (deflate is deterministic for a
given zlib, level and input). zlib-ng (PyPI ``zlib-ng``) would be ~2x faster again and 8 % smaller, but it
writes other bytes for the same pixels: the files would depend on whether an optional package is
installed, so it is not used.

PNG: ISO/IEC 15948:2004 (W3C "Portable Network Graphics (PNG) Specification (Second Edition)"):
chunk layout 5.3, CRC 5.5 (the CRC-32 of ``zlib.crc32``), IHDR 11.2.2, filter type 2 (Up) 9.2, pHYs
11.3.5.3, tEXt / iTXt 11.3.4.3-11.3.4.5.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import FbwhqError

__all__ = ["SIGNATURE", "LEVEL", "ROWS", "encode_png", "write_png"]

#: The 8-byte PNG signature (ISO/IEC 15948 5.2).
SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: zlib level of the image data with the standard library's zlib: 3 is the last of zlib's fast
#: (``deflate_fast``) levels; 1-3 take about the same time on the report's figures and 3 writes the
#: smallest files of the three (benchmarks/results/figures-png.md).
LEVEL = 3
#: Rows filtered and handed to zlib at once (a buffer of ``ROWS`` rows, reused: cache-sized work).
ROWS = 32
#: PNG colour type by the number of channels of an 8-bit buffer: grey, grey+alpha, RGB, RGBA.
_COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}
_MAX_SIDE = 2**31 - 1


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One chunk: length, type, data, CRC-32 of type and data (ISO/IEC 15948 5.3)."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


def _text_chunk(key, value) -> bytes:
    """``tEXt`` where key and value are Latin-1, else an uncompressed ``iTXt`` (UTF-8 value, no
    language, no translated key): what Pillow's ``PngInfo.add_text(key, value)`` writes."""
    name = key
    if not isinstance(key, bytes):
        try:
            key = key.encode("latin-1", "strict")
        except (UnicodeError, AttributeError):
            raise FbwhqError(f"PNG text key {name!r}: expected a Latin-1 string") from None
    if not 1 <= len(key) <= 79 or b"\0" in key:
        raise FbwhqError(f"PNG text key {name!r}: expected 1 to 79 Latin-1 characters without NUL")
    if isinstance(value, bytes):
        return _chunk(b"tEXt", key + b"\0" + value)
    if not isinstance(value, str):
        raise FbwhqError(f"PNG text value {value!r} of {name!r}: expected a string")
    try:
        return _chunk(b"tEXt", key + b"\0" + value.encode("latin-1", "strict"))
    except UnicodeError:
        return _chunk(b"iTXt", key + b"\0\0\0" + b"\0" + b"\0" + value.encode("utf-8", "strict"))


def _pixels(pixels) -> np.ndarray:
    a = np.asarray(pixels)
    if a.dtype != np.uint8:
        raise FbwhqError(f"PNG pixels of dtype {a.dtype}: expected uint8")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] not in _COLOUR_TYPE:
        raise FbwhqError(f"PNG pixels of shape {a.shape}: expected (height, width) or (height, width, 1-4)")
    if not (1 <= a.shape[0] <= _MAX_SIDE and 1 <= a.shape[1] <= _MAX_SIDE):
        raise FbwhqError(f"PNG pixels of shape {a.shape}: expected a height and width of at least 1")
    return np.ascontiguousarray(a)


def _image_data(a: np.ndarray, level: int) -> bytes:
    """The zlib stream of ``a``'s rows, each as filter type 2 (Up: ``Raw(x) - Prior(x)`` mod 256, the
    first row against zeros, ISO/IEC 15948 9.2) followed by its filtered bytes."""
    h = a.shape[0]
    x = a.reshape(h, -1)
    n = x.shape[1]
    rows = min(ROWS, h)
    buf = np.empty((rows, n + 1), np.uint8)
    buf[:, 0] = 2
    z = zlib.compressobj(level)
    parts = []
    for i in range(0, h, rows):
        k = min(rows, h - i)
        b = buf[:k]
        if i == 0:
            b[0, 1:] = x[0]
            np.subtract(x[1:k], x[: k - 1], out=b[1:, 1:])
        else:
            np.subtract(x[i:i + k], x[i - 1:i + k - 1], out=b[:, 1:])
        parts.append(z.compress(b))
    parts.append(z.flush())
    return b"".join(parts)


def encode_png(pixels, *, dpi: float | None = None, text: Mapping | None = None, level: int = LEVEL) -> bytes:
    """The PNG file of an 8-bit pixel buffer.

    Parameters
    ----------
    pixels : array-like of uint8, shape (height, width, channels) or (height, width)
        Rows top to bottom; 4 channels RGBA (an Agg canvas's ``buffer_rgba()``), 3 RGB, 2 grey and
        alpha, 1 (or none) grey.
    dpi : float, optional
        Resolution written as ``pHYs`` [dots per inch] (``int(dpi / 0.0254 + 0.5)`` pixels per metre,
        as Pillow writes it); None: no ``pHYs``.
    text : mapping, optional
        Text chunks in order, key -> value (a value of None is left out, as matplotlib leaves it out).
    level : int
        zlib level, 0-9 (default :data:`LEVEL`).

    Returns
    -------
    bytes
    """
    a = _pixels(pixels)
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)) or not 0 <= level <= 9:
        raise FbwhqError(f"zlib level {level!r}: expected an integer from 0 to 9")
    h, w, c = a.shape
    out = [SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, _COLOUR_TYPE[c], 0, 0, 0))]
    for key, value in (text or {}).items():
        if value is not None:
            out.append(_text_chunk(key, value))
    if dpi is not None:
        try:
            ppm = int(float(dpi) / 0.0254 + 0.5)
        except (TypeError, ValueError, OverflowError):
            ppm = -1
        if not 0 < ppm <= 2**32 - 1:
            raise FbwhqError(f"PNG dpi {dpi!r}: expected a positive number of dots per inch")
        out.append(_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
    out.append(_chunk(b"IDAT", _image_data(a, int(level))))
    out.append(_chunk(b"IEND", b""))
    return b"".join(out)


def write_png(path: str | os.PathLike, pixels, *, dpi: float | None = None, text: Mapping | None = None,
              level: int = LEVEL) -> Path:
    """Write :func:`encode_png`'s file to ``path``; returns the path.

    The file is opened and written as matplotlib's writer (Pillow) writes it -- not through
    :func:`fbwhq._io.atomic_write`, whose temporary file and ``fsync`` cost ~0.3 ms CPU and ~0.8 ms wall a
    figure: a report's figures are drawn into a build folder that is renamed as a whole. An OS error is
    raised as ``open`` raises it (as matplotlib's writer let it through)."""
    data = encode_png(pixels, dpi=dpi, text=text, level=level)
    path = Path(os.fspath(path))
    with open(path, "wb") as fh:
        fh.write(data)
    return path
