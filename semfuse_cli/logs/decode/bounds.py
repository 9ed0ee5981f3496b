"""What an image message may declare before its pixels are decoded.

A compressed image states its size in a few header bytes (PNG ``IHDR``, JPEG ``SOF``), and
the decoder allocates that size before it reads a pixel: a 2.6 MB PNG that declares
30000 x 30000 takes gigabytes. The sizes are read from the bytes here and checked against
the camera's ``CameraInfo`` and a pixel cap first; nothing is decoded for that.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass, field

from semfuse_cli.logs.errors import DecodeError

#: The default cap on the pixels of one image (``resolution.max_image_megapixels``).
DEFAULT_MAX_PIXELS = 50_000_000

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
_JPEG_MAGIC = b"\xff\xd8"
# Start-of-frame markers (baseline, progressive, lossless, arithmetic): they carry the size.
_JPEG_SOF = frozenset(
    (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF)
)
# Markers without a length field: TEM, RST0-7, SOI.
_JPEG_BARE = frozenset((0x01, *range(0xD0, 0xD9)))
_JPEG_SOS = 0xDA


@dataclass(frozen=True, slots=True)
class ImageBounds:
    """The largest image a message may declare.

    Attributes:
        max_pixels: at most this many pixels (width x height) per image.
        sizes: ``(width, height)`` by camera frame id, from its ``CameraInfo``: an image of
            such a frame must have exactly that size (or one of a set of sizes, for a
            camera whose calibration changes its size during the log).
    """

    max_pixels: int = DEFAULT_MAX_PIXELS
    sizes: Mapping[str, tuple[int, int] | frozenset[tuple[int, int]]] = field(default_factory=dict)

    def check(self, where: str, frame_id: str, width: int, height: int) -> None:
        """Raise :class:`DecodeError` when an image of ``width x height`` is not allowed."""
        if width <= 0 or height <= 0:
            raise DecodeError(f"{where}: the image declares a size of {width}x{height} pixels")
        expected = self.sizes.get(frame_id)
        allowed = {expected} if isinstance(expected, tuple) else expected
        if allowed is not None and (width, height) not in allowed:
            said = " or ".join(f"{w}x{h}" for w, h in sorted(allowed))
            raise DecodeError(
                f"{where}: the image declares {width}x{height} pixels, but the CameraInfo of "
                f"frame {frame_id!r} says {said}; the frame is dropped"
            )
        if width * height > self.max_pixels:
            raise DecodeError(
                f"{where}: the image declares {width}x{height} = {width * height / 1e6:.1f} "
                f"Mpx, more than resolution.max_image_megapixels "
                f"({self.max_pixels / 1e6:g}); raise it if the camera really is that large"
            )


#: The cap alone (no camera sizes): what ``decode_message`` checks.
DEFAULT_BOUNDS = ImageBounds()


def compressed_size(data: bytes | bytearray | memoryview) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG's or JPEG's header bytes; None for other data, or a
    header that does not state a size."""
    head = bytes(data[:24])
    if head.startswith(_PNG_MAGIC):
        if len(head) < 24 or head[12:16] != b"IHDR":
            return None
        width, height = struct.unpack(">II", head[16:24])
        return int(width), int(height)
    if head.startswith(_JPEG_MAGIC):
        return _jpeg_size(data)
    return None


def _jpeg_size(data: bytes | bytearray | memoryview) -> tuple[int, int] | None:
    """The size in a JPEG's first start-of-frame segment (walking the marker segments)."""
    pos, end = 2, len(data)
    while pos + 4 <= end:
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker in _JPEG_BARE:
            pos += 2
            continue
        (length,) = struct.unpack(">H", bytes(data[pos + 2 : pos + 4]))
        if marker in _JPEG_SOF:
            if pos + 9 > end:
                return None
            height, width = struct.unpack(">HH", bytes(data[pos + 5 : pos + 9]))
            return int(width), int(height)
        if marker == _JPEG_SOS or length < 2:
            return None  # the scan starts before any frame header
        pos += 2 + length
    return None
