"""Image payloads that lie about their size: decompression bombs and truncated bodies.

:func:`png_bomb` makes a real, complete PNG of ``width x height`` zero pixels in about a
thousandth of its decoded size (30000 x 30000 RGB: 2.7 GB of pixels in 2.6 MB) without
holding the pixels: the zlib stream is one deflate block of zeros, ended by a full flush
(which resets the compressor, so the block's bytes are the same every time), repeated.
"""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_ADLER_MOD = 65521


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(kind + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def _ihdr(width: int, height: int, channels: int) -> bytes:
    color = {1: 0, 3: 2}[channels]
    return _png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, color, 0, 0, 0))


def _zeros_stream(total: int, block: int) -> bytes:
    """A zlib stream of ``total`` zero bytes (``block`` must divide it)."""
    if total % block:
        raise ValueError(f"{block} does not divide {total}")
    packer = zlib.compressobj(9, zlib.DEFLATED, -15)
    piece = packer.compress(bytes(block)) + packer.flush(zlib.Z_FULL_FLUSH)
    end = zlib.compressobj(9, zlib.DEFLATED, -15).flush(zlib.Z_FINISH)  # an empty last block
    adler = ((total % _ADLER_MOD) << 16) | 1  # zeros: a stays 1, b adds 1 per byte
    return b"\x78\xda" + piece * (total // block) + end + struct.pack(">I", adler)


def png_bomb(width: int, height: int, channels: int = 3, *, complete: bool = True) -> bytes:
    """A PNG of zero pixels that declares ``width x height``; ``complete=False`` keeps only
    its first four rows (the header still declares the whole size)."""
    row = 1 + width * channels  # filter byte + pixels
    if complete:
        rows_per_block = next(
            n for n in (100, 60, 50, 40, 30, 20, 10, 5, 4, 2, 1) if height % n == 0
        )
        body = _zeros_stream(row * height, row * rows_per_block)
    else:
        body = zlib.compress(bytes(row * min(4, height)))
    idat = b"".join(
        _png_chunk(b"IDAT", body[i : i + (1 << 20)]) for i in range(0, len(body), 1 << 20)
    )
    return _PNG_SIGNATURE + _ihdr(width, height, channels) + idat + _png_chunk(b"IEND", b"")


def jpeg_declaring(width: int, height: int) -> bytes:
    """A small valid JPEG whose frame header (SOF0) is rewritten to ``width x height``: the
    entropy-coded body covers 16 x 16 pixels, a decoder fills the rest."""
    ok, buf = cv2.imencode(".jpg", np.full((16, 16, 3), 128, np.uint8))
    if not ok:
        raise RuntimeError("OpenCV cannot encode a JPEG")
    data = bytearray(buf.tobytes())
    sof = data.find(b"\xff\xc0")
    struct.pack_into(">HH", data, sof + 5, height, width)
    return bytes(data)


def jpeg(pixels: np.ndarray, quality: int = 80) -> bytes:
    """JPEG bytes of RGB or grey ``uint8`` pixels."""
    arr = cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR) if pixels.ndim == 3 else pixels
    ok, buf = cv2.imencode(".jpg", arr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("OpenCV cannot encode a JPEG")
    return buf.tobytes()
