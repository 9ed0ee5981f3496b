"""``sensor_msgs/Image`` and ``CompressedImage`` to :class:`ImageFrame`; depth to metres."""

from __future__ import annotations

import cv2
import numpy as np

from semfuse_cli._arrays import Array
from semfuse_cli.frames import DepthFrame, ImageFrame
from semfuse_cli.logs.decode._common import stamp_ns
from semfuse_cli.logs.decode.bounds import DEFAULT_BOUNDS, ImageBounds, compressed_size
from semfuse_cli.logs.encode import IMAGE_ENCODINGS
from semfuse_cli.logs.errors import DecodeError
from semfuse_cli.logs.records import LogMessage

# Source encoding -> (normalized encoding, conversion to it or None).
_TO_NORMALIZED: dict[str, tuple[str, int | None]] = {
    "rgb8": ("rgb8", None),
    "bgr8": ("rgb8", cv2.COLOR_BGR2RGB),
    "rgba8": ("rgb8", cv2.COLOR_RGBA2RGB),
    "bgra8": ("rgb8", cv2.COLOR_BGRA2RGB),
    "mono8": ("mono8", None),
    "8UC1": ("mono8", None),
    "mono16": ("mono16", None),
    "16UC1": ("16UC1", None),
    "32FC1": ("32FC1", None),
}


def decode_image(msg: LogMessage, bounds: ImageBounds = DEFAULT_BOUNDS) -> ImageFrame:
    """A raw image with any row padding; big-endian 16/32-bit data is byte-swapped.

    The declared size must fit ``bounds`` and the data: ``height x step`` bytes exactly,
    rows of at least ``width`` pixels.
    """
    img = msg.data
    where = f"topic {msg.topic} at {msg.log_time_ns} ns"
    encoding = str(img.encoding)
    if encoding not in _TO_NORMALIZED:
        raise DecodeError(
            f"{where}: unsupported image encoding {encoding!r}; semfuse reads "
            + ", ".join(_TO_NORMALIZED)
        )
    channels, dtype_code = IMAGE_ENCODINGS[encoding]
    dtype = np.dtype((">" if img.is_bigendian else "<") + dtype_code)
    height, width, step = int(img.height), int(img.width), int(img.step)
    bounds.check(where, img.header.frame_id.lstrip("/"), width, height)
    row_bytes = width * channels * dtype.itemsize
    data = np.asarray(img.data, dtype=np.uint8)
    if step < row_bytes or data.size != step * height:
        raise DecodeError(
            f"{where}: image size disagrees with its step: {width}x{height} {encoding} needs "
            f"rows of {row_bytes} bytes and {row_bytes * height} bytes in all, but step is "
            f"{step} and data has {data.size} bytes (height x step = {step * height})"
        )
    rows = data[: step * height].reshape(height, step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(dtype).astype(dtype.newbyteorder("="), copy=False)
    pixels = pixels.reshape((height, width, channels) if channels > 1 else (height, width))
    normalized, conversion = _TO_NORMALIZED[encoding]
    if conversion is not None:
        pixels = cv2.cvtColor(pixels, conversion)
    return ImageFrame(
        stamp_ns=stamp_ns(img.header.stamp),
        frame_id=img.header.frame_id.lstrip("/"),
        pixels=pixels,
        encoding=normalized,
        source_encoding=encoding,
    )


_REDUCED_COLOR = {
    2: cv2.IMREAD_REDUCED_COLOR_2,
    4: cv2.IMREAD_REDUCED_COLOR_4,
    8: cv2.IMREAD_REDUCED_COLOR_8,
}


def decode_compressed_image(
    msg: LogMessage, reduction: int = 1, bounds: ImageBounds = DEFAULT_BOUNDS
) -> ImageFrame:
    """JPEG or PNG (8- or 16-bit, incl. ``compressedDepth``) compressed images.

    ``reduction`` 2, 4 or 8 decodes a colour JPEG at that fraction of its size in the DCT
    domain (several times faster than decoding it whole and resizing; pixel centres map as
    for an area resize); other images ignore it. The size in the PNG or JPEG header must
    fit ``bounds`` before anything is decoded.
    """
    img = msg.data
    where = f"topic {msg.topic} at {msg.log_time_ns} ns"
    fmt = str(img.format).lower()
    data = np.asarray(img.data, dtype=np.uint8)
    if "compresseddepth" in fmt:
        data = data[12:]  # compressed_depth_image_transport's config header
    if not any(k in fmt for k in ("jpeg", "jpg", "png")):
        raise DecodeError(f"{where}: unsupported compressed format {img.format!r}; use jpeg or png")
    size = compressed_size(data.data)
    if size is None:
        raise DecodeError(
            f"{where}: the {img.format!r} data ({data.size} bytes) does not decode: it has no "
            "PNG or JPEG header that states the image size"
        )
    bounds.check(where, img.header.frame_id.lstrip("/"), *size)
    flag = cv2.IMREAD_UNCHANGED
    if reduction in _REDUCED_COLOR and ("jpeg" in fmt or "jpg" in fmt) and "depth" not in fmt:
        flag = _REDUCED_COLOR[reduction]
    decoded = cv2.imdecode(data, flag) if data.size else None
    if decoded is None:
        raise DecodeError(f"{where}: the {img.format!r} data ({data.size} bytes) does not decode")
    pixels: Array
    if decoded.ndim == 3 and decoded.shape[2] == 4:
        pixels, encoding = cv2.cvtColor(decoded, cv2.COLOR_BGRA2RGB), "rgb8"
    elif decoded.ndim == 3:
        pixels, encoding = cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB), "rgb8"
    elif decoded.dtype == np.uint16:
        pixels, encoding = decoded, "16UC1" if "16uc1" in fmt or "depth" in fmt else "mono16"
    else:
        pixels, encoding = decoded, "mono8"
    return ImageFrame(
        stamp_ns=stamp_ns(img.header.stamp),
        frame_id=img.header.frame_id.lstrip("/"),
        pixels=pixels,
        encoding=encoding,
        source_encoding=str(img.format),
    )


def depth_from_image(frame: ImageFrame) -> DepthFrame:
    """Depth in metres from a ``16UC1``/``mono16`` (mm) or ``32FC1`` (m) image; 0 -> NaN."""
    if frame.encoding in ("16UC1", "mono16"):
        depth = frame.pixels.astype(np.float32) * np.float32(0.001)
    elif frame.encoding == "32FC1":
        depth = frame.pixels.astype(np.float32, copy=True)
    else:
        raise DecodeError(
            f"frame {frame.frame_id}: a depth image must be 16UC1 (mm) or 32FC1 (m), "
            f"got {frame.source_encoding}"
        )
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return DepthFrame(stamp_ns=frame.stamp_ns, frame_id=frame.frame_id, depth=depth)
