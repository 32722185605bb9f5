"""Radiance RGBE (.hdr / .pic) reader, NumPy only.

Why here: no package on PyPI reads .hdr without a compiled binary or a runtime download
(imageio's FreeImage plugin downloads a library; OpenCV is a 60 MB wheel for one reader), and
the format is small: a text header, a resolution line, then scanlines of RGBE pixels, flat or
with the "new" run-length encoding (Ward, "Real Pixels", Graphics Gems II, 1991).

Only the standard orientation ``-Y H +X W`` (rows top to bottom, columns left to right) and
``FORMAT=32-bit_rle_rgbe`` are accepted; the XYZE format and rotated images are refused with
an error that says so. Values come back as float32 linear RGB, (H, W, 3), row 0 = top of the
image, scaled by the header's EXPOSURE (the pixel values are divided by it, as the format says).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Largest file read, bytes: a 4k x 2k RLE map is ~25 MB; 64 MB leaves room and still refuses
#: files that would stall a request.
MAX_HDR_BYTES = 64 * 1024 * 1024
#: Largest side accepted, pixels.
MAX_SIDE_PX = 8192


class HDRFormatError(ValueError):
    """A .hdr file could not be read; the message names the file and the reason."""


def _fail(path: str, reason: str) -> None:
    raise HDRFormatError(f"{path}: {reason}")


def read_hdr(path: str | Path, max_bytes: int = MAX_HDR_BYTES) -> np.ndarray:
    """Read a Radiance .hdr file into float32 linear RGB (H, W, 3).

    Raises
    ------
    HDRFormatError
        Not a Radiance file, unsupported format or orientation, too large, or truncated.
    """
    path = Path(path)
    name = str(path)
    if not path.is_file():
        _fail(name, "no such file")
    size = path.stat().st_size
    if size > max_bytes:
        _fail(name, f"{size} bytes, at most {max_bytes}")
    data = path.read_bytes()
    return decode_hdr(data, name)


def decode_hdr(data: bytes, name: str = "<bytes>") -> np.ndarray:
    """Decode the bytes of a Radiance file (see :func:`read_hdr`)."""
    if not (data.startswith(b"#?RADIANCE") or data.startswith(b"#?RGBE")):
        _fail(name, "not a Radiance file (no '#?RADIANCE' or '#?RGBE' first line)")
    pos = 0
    exposure = 1.0
    fmt = None
    while True:
        end = data.find(b"\n", pos)
        if end < 0:
            _fail(name, "header has no end (no blank line before the resolution line)")
        line = data[pos:end].strip()
        pos = end + 1
        if not line:
            break
        if line.startswith(b"FORMAT="):
            fmt = line[7:].decode("ascii", "replace")
        elif line.startswith(b"EXPOSURE="):
            try:
                exposure *= float(line[9:])
            except ValueError:
                _fail(name, f"EXPOSURE is not a number: {line[9:]!r}")
    if fmt is not None and fmt != "32-bit_rle_rgbe":
        _fail(name, f"FORMAT {fmt!r} is not supported (only 32-bit_rle_rgbe)")
    end = data.find(b"\n", pos)
    if end < 0:
        _fail(name, "missing resolution line")
    parts = data[pos:end].split()
    pos = end + 1
    if len(parts) != 4 or parts[0] != b"-Y" or parts[2] != b"+X":
        _fail(name, f"resolution line {data[pos:end]!r}: only '-Y H +X W' orientation is supported")
    try:
        height, width = int(parts[1]), int(parts[3])
    except ValueError:
        _fail(name, "resolution line: sizes are not integers")
    if not (1 <= width <= MAX_SIDE_PX and 1 <= height <= MAX_SIDE_PX):
        _fail(name, f"size {width}x{height}: each side must be in [1, {MAX_SIDE_PX}]")
    buf = np.frombuffer(data, dtype=np.uint8, offset=pos)
    rgbe = _scanlines(buf, width, height, name)
    return _rgbe_to_float(rgbe) / np.float32(exposure)


def _scanlines(buf: np.ndarray, width: int, height: int, name: str) -> np.ndarray:
    out = np.empty((height, width, 4), dtype=np.uint8)
    pos = 0
    n = buf.size
    for row in range(height):
        if pos + 4 > n:
            _fail(name, f"truncated at scanline {row}")
        rle = 8 <= width < 32768 and buf[pos] == 2 and buf[pos + 1] == 2 and not (buf[pos + 2] & 0x80)
        if not rle:
            # flat (or old-RLE, which no current writer produces): the rest as plain RGBE
            need = (height - row) * width * 4
            if pos + need > n:
                _fail(name, f"truncated at scanline {row} (flat pixels)")
            out[row:] = buf[pos : pos + need].reshape(height - row, width, 4)
            return out
        if (int(buf[pos + 2]) << 8 | int(buf[pos + 3])) != width:
            _fail(name, f"scanline {row}: run-length width does not match {width}")
        pos += 4
        for ch in range(4):
            line = out[row, :, ch]
            x = 0
            while x < width:
                if pos >= n:
                    _fail(name, f"truncated at scanline {row}")
                count = int(buf[pos])
                pos += 1
                if count > 128:
                    count -= 128
                    if x + count > width or pos >= n:
                        _fail(name, f"scanline {row}: bad run length")
                    line[x : x + count] = buf[pos]
                    pos += 1
                else:
                    if count == 0 or x + count > width or pos + count > n:
                        _fail(name, f"scanline {row}: bad literal length")
                    line[x : x + count] = buf[pos : pos + count]
                    pos += count
                x += count
    return out


def _rgbe_to_float(rgbe: np.ndarray) -> np.ndarray:
    # Ward's RGBE: value = mantissa * 2^(E - 136), i.e. ldexp(m + 0.5?, E - 136); Radiance uses
    # (m + 0.5) / 256 * 2^(E - 128); we follow the reference reader (colr_color: m + 0.5).
    e = rgbe[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(np.float32(1.0), e - 136).astype(np.float32), np.float32(0.0))
    rgb = (rgbe[..., :3].astype(np.float32) + np.float32(0.5)) * scale[..., None]
    return np.where(e[..., None] > 0, rgb, np.float32(0.0)).astype(np.float32)


def encode_hdr(rgb: np.ndarray) -> bytes:
    """Write float RGB (H, W, 3) as a flat (not run-length) Radiance file, for tests and tools."""
    rgb = np.maximum(np.nan_to_num(np.asarray(rgb, dtype=np.float64)), 0.0)
    h, w = rgb.shape[:2]
    peak = rgb.max(axis=-1)
    mant, expo = np.frexp(peak)
    ok = peak > 1e-32
    scale = np.where(ok, mant * 256.0 / np.maximum(peak, 1e-300), 0.0)
    px = np.zeros((h, w, 4), dtype=np.uint8)
    px[..., :3] = np.clip(np.floor(rgb * scale[..., None]), 0, 255).astype(np.uint8)
    px[..., 3] = np.where(ok, expo + 128, 0).astype(np.uint8)
    header = f"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n".encode()
    return header + px.tobytes()
