"""A small PNG encoder (and a decoder for the same subset), zlib + struct only.

The service reads colour images as RGB8 PNG or JPEG and disparity / depth maps as
16-bit greyscale PNG (disparity·256, depth in millimetres; 0 = invalid). This module
writes exactly those, so a robot can send numpy arrays without Pillow or OpenCV:

- ``encode_png(data, width, height, kind)`` from raw bytes (``kind`` is ``"rgb8"``,
  ``"grey8"`` or ``"grey16"``; grey16 samples are big-endian, as PNG stores them);
- ``png_from_array(a)`` from a numpy array: ``uint8`` HxWx3 (RGB), HxWx4 (RGBA, the
  alpha is dropped), HxW (grey), or ``uint16`` HxW (16-bit grey).

``decode_png`` reads non-interlaced 8/16-bit grey, grey+alpha, RGB and RGBA PNGs with
any filter (all of what the service and this encoder write). It is pure Python with
a numpy fast path for the cheap filters; fine for tests and tools, not for video.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any, NamedTuple

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# kind -> (colour type, bit depth, bytes per pixel)
_KINDS = {
    "grey8": (0, 8, 1),
    "grey16": (0, 16, 2),
    "rgb8": (2, 8, 3),
}


def _chunk(tag: bytes, data: bytes) -> bytes:
    return (
        struct.pack(">I", len(data))
        + tag
        + data
        + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
    )


def _assemble(width: int, height: int, colour_type: int, bit_depth: int, scanlines: bytes,
              level: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    return (
        PNG_SIGNATURE
        + _chunk(b"IHDR", ihdr)
        + _chunk(b"IDAT", zlib.compress(scanlines, level))
        + _chunk(b"IEND", b"")
    )


def encode_png(data: bytes, width: int, height: int, kind: str = "rgb8", level: int = 6) -> bytes:
    """A PNG from raw, row-major pixel bytes (no filtering; see ``png_from_array``).

    ``kind``: ``"rgb8"`` (3 bytes a pixel), ``"grey8"`` (1) or ``"grey16"`` (2,
    big-endian).
    """
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {sorted(_KINDS)}, got {kind!r}")
    if width <= 0 or height <= 0:
        raise ValueError(f"image has no pixels ({width}x{height})")
    colour_type, bit_depth, bpp = _KINDS[kind]
    stride = width * bpp
    data = bytes(data)
    if len(data) != stride * height:
        raise ValueError(
            f"{kind} {width}x{height} needs {stride * height} bytes, got {len(data)}")
    rows = b"".join(b"\x00" + data[r * stride:(r + 1) * stride] for r in range(height))
    return _assemble(width, height, colour_type, bit_depth, rows, level)


def png_from_array(a: Any, level: int = 6) -> bytes:
    """A PNG from a numpy array (needs numpy): ``uint8`` HxWx3 / HxWx4 (alpha
    dropped) / HxW, or ``uint16`` HxW. Rows use PNG's "up" filter, which compresses
    smooth images (disparity, depth) several times better than none."""
    import numpy as np

    a = np.asarray(a)
    if a.ndim == 3 and a.shape[2] == 4:
        a = a[:, :, :3]
    if a.dtype == np.uint8 and a.ndim == 3 and a.shape[2] == 3:
        kind = "rgb8"
    elif a.dtype == np.uint8 and a.ndim == 2:
        kind = "grey8"
    elif a.dtype == np.uint16 and a.ndim == 2:
        kind = "grey16"
    else:
        raise ValueError(
            "expected uint8 HxWx3 (RGB), HxWx4 (RGBA), HxW (grey) or uint16 HxW, "
            f"got {a.dtype} with shape {a.shape}")
    height, width = a.shape[:2]
    if width == 0 or height == 0:
        raise ValueError(f"image has no pixels ({width}x{height})")
    colour_type, bit_depth, bpp = _KINDS[kind]
    if kind == "grey16":
        a = a.astype(">u2", copy=False)
    rows = np.ascontiguousarray(a).view(np.uint8).reshape(height, width * bpp)
    filtered = np.empty((height, width * bpp + 1), dtype=np.uint8)
    filtered[:, 0] = 2  # "up": each byte minus the byte above it (row 0: minus 0)
    filtered[0, 1:] = rows[0]
    filtered[1:, 1:] = rows[1:] - rows[:-1]  # uint8 arithmetic wraps, as PNG wants
    return _assemble(width, height, colour_type, bit_depth, filtered.tobytes(), level)


class PngInfo(NamedTuple):
    width: int
    height: int
    bit_depth: int
    colour_type: int


def png_info(data: bytes) -> PngInfo | None:
    """Width, height, bit depth and colour type from a PNG's header; None if ``data``
    is not a PNG."""
    if len(data) < 33 or not data.startswith(PNG_SIGNATURE) or data[12:16] != b"IHDR":
        return None
    width, height, bit_depth, colour_type = struct.unpack(">IIBB", data[16:26])
    return PngInfo(width, height, bit_depth, colour_type)


class DecodedPng(NamedTuple):
    width: int
    height: int
    channels: int
    bit_depth: int
    # row-major samples; 16-bit samples big-endian, as in the file
    data: bytes

    def to_array(self) -> Any:
        """The pixels as a numpy array: uint8 or uint16, HxW or HxWxC."""
        import numpy as np

        dtype = np.uint8 if self.bit_depth == 8 else np.dtype(">u2")
        a = np.frombuffer(self.data, dtype=dtype)
        shape = (self.height, self.width) if self.channels == 1 else (
            self.height, self.width, self.channels)
        return a.reshape(shape).astype(np.uint8 if self.bit_depth == 8 else np.uint16)


_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


def decode_png(data: bytes) -> DecodedPng:
    """Decode a non-interlaced 8- or 16-bit grey / grey+alpha / RGB / RGBA PNG."""
    if not data.startswith(PNG_SIGNATURE):
        raise ValueError("not a PNG (bad signature)")
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        tag = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(tag + body) & 0xFFFFFFFF != crc:
            raise ValueError(f"PNG chunk {tag!r}: bad CRC")
        if tag == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        elif tag == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise ValueError("PNG without IHDR")
    width, height, bit_depth, colour_type, _, _, interlace = header
    if interlace or bit_depth not in (8, 16) or colour_type not in _CHANNELS:
        raise ValueError(
            f"unsupported PNG (bit depth {bit_depth}, colour type {colour_type}, "
            f"interlace {interlace})")
    channels = _CHANNELS[colour_type]
    bpp = channels * bit_depth // 8
    stride = width * bpp
    raw = zlib.decompress(b"".join(idat))
    if len(raw) != (stride + 1) * height:
        raise ValueError("PNG image data has the wrong length")
    return DecodedPng(width, height, channels, bit_depth, _unfilter(raw, height, stride, bpp))


def _unfilter(raw: bytes, height: int, stride: int, bpp: int) -> bytes:
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - exercised without numpy
        np = None
    out = bytearray(stride * height)
    prev = bytearray(stride)
    for r in range(height):
        kind = raw[r * (stride + 1)]
        line = bytearray(raw[r * (stride + 1) + 1:(r + 1) * (stride + 1)])
        if kind == 0:
            pass
        elif kind == 2:
            if np is not None:
                line = bytearray((np.frombuffer(line, np.uint8)
                                  + np.frombuffer(prev, np.uint8)).tobytes())
            else:
                for i in range(stride):
                    line[i] = (line[i] + prev[i]) & 0xFF
        elif kind == 1 and np is not None:
            # "sub": a running sum along the row, per channel byte (uint8 wraps)
            sums = np.cumsum(np.frombuffer(line, np.uint8).reshape(-1, bpp), axis=0, dtype=np.uint8)
            line = bytearray(sums.tobytes())
        elif kind == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 0xFF
        elif kind == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif kind == 4:
            for i in range(stride):
                a = line[i - bpp] if i >= bpp else 0
                b = prev[i]
                c = prev[i - bpp] if i >= bpp else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 0xFF
        else:
            raise ValueError(f"PNG row {r}: unknown filter type {kind}")
        out[r * stride:(r + 1) * stride] = line
        prev = line
    return bytes(out)
