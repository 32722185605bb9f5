"""The binary frame message of the stream: a fixed little-endian header, then the JPEG bytes.

Layout (``docs/api.md`` documents the same table; all little-endian, no padding, 44 bytes):

======  ======  ===============  =============================================================
offset  type    field            meaning
======  ======  ===============  =============================================================
0       4s      magic            ``b"CCF1"``
4       u16     header_bytes     length of this header (44); the JPEG starts here
6       u8      quality          0 = interactive tier, 1 = still tier
7       u8      flags            bit 0 (``FLAG_PENDING``): a stand-in; the state's new paint is still
                                 baking, so the frame shows the paint shown before in its place
                                 (a frame of the state itself follows); bit 1 (``FLAG_DEPTH``): a
                                 depth block follows the JPEG; other bits 0
8       u32     frame_id         1, 2, ... per stream; acknowledge with {"type": "ack", "frame_id"}
12      u32     state_version    the session state version this frame shows
16      u32     client_seq       the ``seq`` of the last state message merged into that state
20      u16     width            JPEG width, pixels
22      u16     height           JPEG height, pixels
24      f32     render_ms        GL render + readback time
28      f32     encode_ms        JPEG encode time
32      f64     server_time_ms   Unix time when the frame was sent, milliseconds
40      u32     jpeg_bytes       length of the JPEG that follows
======  ======  ===============  =============================================================

With ``FLAG_DEPTH`` (interactive frames of a stream opened with ``?depth=1``, for the page's
reprojection, webui/js/reproject.js) a depth block follows the JPEG (156-byte header, then data):

======  =========  ==============  ==========================================================
offset  type       field           meaning
======  =========  ==============  ==========================================================
0       4s         magic           ``b"CCD1"``
4       u16        block_bytes     length of this block header (156); the data starts here
6       u8         encoding        2: zlib (RFC 1950) of the codes' row deltas as two byte planes
                                   (:func:`pack_codes`); 1: zlib of little-endian u16 codes
7       u8         stride          frame pixels per depth sample, each way
8       u16        width           depth samples per row
10      u16        height          depth rows (top row first)
12      u16        frame_width     the frame's pixels (sample (i, j) lies at the centre of pixel
14      u16        frame_height    (j * stride + stride // 2, i * stride + stride // 2))
16      f32        z_min_m         eye depth of code 0, metres along the view axis
20      f32        z_max_m         eye depth of code 65534 (codes linear between)
24      f32[16]    view            world -> eye of the frame's camera, column-major (GL order)
88      f32[16]    projection      eye -> clip, column-major (gluPerspective: near/far inside)
152     u32        data_bytes      length of the compressed codes that follow
======  =========  ==============  ==========================================================

Code 65535 marks a sample where nothing was drawn (the background or the stage's backdrop).

Encoding 2, what the server sends: per row, each code minus the one to its left (the first minus
0), modulo 2**16; then the low bytes of all those deltas, top row first, then the high bytes;
zlib of that. A car's surface changes smoothly from sample to sample, so the deltas are small (the
high-byte plane almost all 0x00 / 0xFF) and the background's runs stay runs. The bench car's
orbit: median 13.3 KiB -> 8.4 KiB a frame (-37 %; tools/depth_block_bytes.py). Decoding is exact
(integer arithmetic modulo 2**16).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import simplejpeg

MAGIC = b"CCF1"
HEADER = struct.Struct("<4sHBBIIIHHffdI")
HEADER_BYTES = HEADER.size
QUALITY_FLAGS = {"interactive": 0, "still": 1}
#: ``flags`` bit: the frame stands in for its state while a paint of it bakes (never "Still")
FLAG_PENDING = 1
#: ``flags`` bit: a depth block follows the JPEG (:class:`DepthBlock`)
FLAG_DEPTH = 2

DEPTH_MAGIC = b"CCD1"
DEPTH_HEADER = struct.Struct("<4sHBBHHHHff16f16fI")
#: depth code of a sample where nothing was drawn
DEPTH_BACKGROUND = 65535
#: ``encoding`` of the depth codes: zlib of little-endian u16 (the page inflates it with
#: DecompressionStream('deflate')); level 1: 1-2 ms for a 640 x 360 frame's samples
DEPTH_ZLIB = 1
#: ``encoding``: zlib of the row deltas as two byte planes (:func:`pack_codes`), what is sent
DEPTH_ROW_DELTA = 2
DEPTH_ENCODING = DEPTH_ROW_DELTA
DEPTH_ZLIB_LEVEL = 1


def pack_codes(codes: np.ndarray, encoding: int = DEPTH_ENCODING) -> bytes:
    """(height, width) uint16 depth codes -> the block's compressed data in ``encoding``."""
    codes = np.ascontiguousarray(codes, np.uint16)
    if encoding == DEPTH_ZLIB:
        return zlib.compress(codes.astype("<u2").tobytes(), DEPTH_ZLIB_LEVEL)
    if encoding != DEPTH_ROW_DELTA:
        raise ValueError(f"depth encoding must be {DEPTH_ZLIB} or {DEPTH_ROW_DELTA}, got {encoding}")
    delta = codes.copy()
    delta[:, 1:] -= codes[:, :-1]  # uint16: modulo 2**16
    planes = delta.astype("<u2").view(np.uint8).reshape(-1, 2).T  # (low bytes, high bytes)
    return zlib.compress(np.ascontiguousarray(planes).tobytes(), DEPTH_ZLIB_LEVEL)


def unpack_codes(data: bytes, width: int, height: int, encoding: int) -> np.ndarray:
    """The inverse of :func:`pack_codes`: (height, width) uint16; ValueError on a wrong size."""
    if encoding not in (DEPTH_ZLIB, DEPTH_ROW_DELTA):
        raise ValueError(f"depth block: encoding {encoding}, expected {DEPTH_ZLIB} or {DEPTH_ROW_DELTA}")
    raw = zlib.decompress(data)
    if len(raw) != 2 * width * height:
        raise ValueError(f"depth block: {len(raw)} bytes of codes for {width} x {height} samples")
    if encoding == DEPTH_ZLIB:
        return np.frombuffer(raw, "<u2").reshape(height, width).astype(np.uint16)
    planes = np.frombuffer(raw, np.uint8).reshape(2, height * width)
    delta = (planes[0].astype(np.uint16) | (planes[1].astype(np.uint16) << 8)).reshape(height, width)
    return np.cumsum(delta, axis=1, dtype=np.uint16)  # modulo 2**16, as the deltas were taken


class FrameHeader(NamedTuple):
    quality: int
    frame_id: int
    state_version: int
    client_seq: int
    width: int
    height: int
    render_ms: float
    encode_ms: float
    server_time_ms: float
    jpeg_bytes: int
    flags: int = 0


@dataclass(frozen=True)
class DepthBlock:
    """The depth of one frame as the page unprojects it.

    ``codes`` (height, width) uint16, top row first: eye depth z = z_min_m + code / 65534 *
    (z_max_m - z_min_m) metres, :data:`DEPTH_BACKGROUND` where nothing was drawn; ``view`` and
    ``projection`` (4, 4) row-major, the frame's camera (server/plan/camera.py).
    """

    width: int
    height: int
    stride: int
    frame_width: int
    frame_height: int
    z_min_m: float
    z_max_m: float
    view: np.ndarray
    projection: np.ndarray
    codes: np.ndarray

    def depth_m(self) -> np.ndarray:
        """(height, width) float64 eye depth in metres, inf where nothing was drawn."""
        z = self.z_min_m + self.codes.astype(np.float64) / (DEPTH_BACKGROUND - 1) * (self.z_max_m - self.z_min_m)
        return np.where(self.codes == DEPTH_BACKGROUND, np.inf, z)

    def pack(self, encoding: int = DEPTH_ENCODING) -> bytes:
        data = pack_codes(self.codes, encoding)
        head = DEPTH_HEADER.pack(
            DEPTH_MAGIC, DEPTH_HEADER.size, encoding, self.stride, self.width, self.height,
            self.frame_width, self.frame_height, self.z_min_m, self.z_max_m,
            *np.asarray(self.view, np.float64).T.reshape(16), *np.asarray(self.projection, np.float64).T.reshape(16),
            len(data),
        )  # fmt: skip
        return head + data


def unpack_depth(block: bytes) -> DepthBlock:
    """A depth block (the bytes after a frame's JPEG) -> :class:`DepthBlock`; ValueError if it is not one."""
    if len(block) < DEPTH_HEADER.size:
        raise ValueError(f"depth block of {len(block)} bytes is shorter than its {DEPTH_HEADER.size}-byte header")
    fields = DEPTH_HEADER.unpack_from(block)
    magic, head_bytes, encoding, stride, width, height, fw, fh, z_min, z_max = fields[:10]
    view = np.asarray(fields[10:26], np.float64).reshape(4, 4).T
    projection = np.asarray(fields[26:42], np.float64).reshape(4, 4).T
    data_bytes = fields[42]
    if magic != DEPTH_MAGIC:
        raise ValueError(f"depth block: magic {magic!r}, expected {DEPTH_MAGIC!r}")
    codes = unpack_codes(block[head_bytes : head_bytes + data_bytes], width, height, encoding)
    return DepthBlock(width, height, stride, fw, fh, z_min, z_max, view, projection, codes)


def pack_frame(header: FrameHeader, jpeg: bytes, depth: DepthBlock | None = None) -> bytes:
    """One binary websocket message: header + JPEG (+ the depth block, flags bit 1)."""
    flags = (header.flags | FLAG_DEPTH) if depth is not None else (header.flags & ~FLAG_DEPTH)
    h = header._replace(jpeg_bytes=len(jpeg), flags=flags)
    message = HEADER.pack(MAGIC, HEADER_BYTES, h.quality, h.flags, *h[1:10]) + jpeg
    return message + depth.pack() if depth is not None else message


def unpack_frame(message: bytes) -> tuple[FrameHeader, bytes]:
    """Split a frame message into its header and JPEG bytes; ValueError if it is not one."""
    if len(message) < HEADER_BYTES:
        raise ValueError(f"frame of {len(message)} bytes is shorter than the {HEADER_BYTES}-byte header")
    magic, header_bytes, quality, flags, *rest = HEADER.unpack_from(message)
    if magic != MAGIC:
        raise ValueError(f"bad magic {magic!r}, expected {MAGIC!r}")
    header = FrameHeader(quality, *rest)._replace(flags=flags)
    jpeg = message[header_bytes : header_bytes + header.jpeg_bytes]
    if len(jpeg) != header.jpeg_bytes:
        raise ValueError(f"header says {header.jpeg_bytes} JPEG bytes, message holds {len(jpeg)}")
    return header, jpeg


def frame_depth(message: bytes) -> DepthBlock | None:
    """The depth block of a frame message (None without ``FLAG_DEPTH``)."""
    header, _ = unpack_frame(message)
    if not header.flags & FLAG_DEPTH:
        return None
    return unpack_depth(message[HEADER_BYTES + header.jpeg_bytes :])


def encode_jpeg(rgb: np.ndarray, quality: int, subsampling: str = "420") -> bytes:
    """(H, W, 3) uint8 sRGB -> baseline JPEG.

    ``subsampling`` '420' while the user drags (half the bytes of 4:4:4 for a car on grey);
    the still frame uses '444' at quality 95 (``Settings.frame_quality_still``): on the car at
    1280x720 its p95 ΔE00 against the supersampled reference is 2.78, against 2.96 at quality 92
    and 3.58 at 92 with 4:2:0 (docs/speed-error.md section 2, ``python -m server bench pareto``).
    """
    jpeg: bytes = simplejpeg.encode_jpeg(
        np.ascontiguousarray(rgb[..., :3]), quality=quality, colorspace="RGB", colorsubsampling=subsampling
    )
    return jpeg
