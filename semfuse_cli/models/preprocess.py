"""Image frames to network input tensors, and network-input results back to the image.

Steps of :func:`prepare_image`: (1) to the model's channel count (16-bit and float mono
images through AGC, colour to grey with OpenCV's BT.601 weights, grey replicated to three
channels); (2) ``resize`` (stretch to the input size) or ``letterbox`` (scale by
``s = min(W_in / W, H_in / H)``, centre, pad with ``pad_value``); (3) RGB to BGR when the
model wants it; (4) ``(pixel * pixel_scale - mean) / std`` for float inputs; (5) NCHW or
NHWC with a batch axis of 1.

:class:`ImageGeometry` records where the image landed in the input, so that detections
(``boxes_to_image``) and dense scores (``scores_to_image``) return to original pixels.
Pixel coordinates are continuous, pixel ``i`` spanning ``[i, i + 1)``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, F64, U8
from semfuse_cli.frames import ImageFrame
from semfuse_cli.models.errors import InferenceError
from semfuse_cli.models.manifest import ImageInputSpec
from semfuse_cli.models.thermal import agc_to_uint8

_INTERPOLATION = {
    "linear": cv2.INTER_LINEAR,
    "nearest": cv2.INTER_NEAREST,
    "area": cv2.INTER_AREA,
    "cubic": cv2.INTER_CUBIC,
}
_DTYPES = {"float32": np.float32, "float16": np.float16, "uint8": np.uint8}


@dataclass(frozen=True, slots=True)
class ImageGeometry:
    """Where an ``image_width x image_height`` image sits in the network input.

    Input coordinates are ``u = pad_left + scale_x * x`` and ``v = pad_top + scale_y * y``;
    the image occupies ``[pad_left, pad_left + content_width) x [pad_top, pad_top +
    content_height)`` of the ``input_width x input_height`` input.
    """

    image_width: int
    image_height: int
    input_width: int
    input_height: int
    scale_x: float
    scale_y: float
    pad_left: int
    pad_top: int

    @classmethod
    def fit(cls, image_width: int, image_height: int, spec: ImageInputSpec) -> ImageGeometry:
        """The geometry of ``spec.resize`` for an image of this size."""
        if spec.resize == "resize":
            return cls(
                image_width,
                image_height,
                spec.width,
                spec.height,
                spec.width / image_width,
                spec.height / image_height,
                0,
                0,
            )
        scale = min(spec.width / image_width, spec.height / image_height)
        new_w = min(spec.width, max(1, round(image_width * scale)))
        new_h = min(spec.height, max(1, round(image_height * scale)))
        return cls(
            image_width,
            image_height,
            spec.width,
            spec.height,
            new_w / image_width,
            new_h / image_height,
            (spec.width - new_w) // 2,
            (spec.height - new_h) // 2,
        )

    @property
    def stretched(self) -> bool:
        """The image fills the whole input (``resize``, or a letterbox that needs no pad)."""
        return (
            self.pad_left == 0
            and self.pad_top == 0
            and self.content_width == self.input_width
            and self.content_height == self.input_height
        )

    @property
    def content_width(self) -> int:
        return round(self.image_width * self.scale_x)

    @property
    def content_height(self) -> int:
        return round(self.image_height * self.scale_y)

    def boxes_to_image(self, boxes: F32) -> F32:
        """``(M, 4)`` input-pixel ``x_min, y_min, x_max, y_max`` -> image pixels, clipped
        to the image."""
        out = np.empty_like(boxes, dtype=np.float32)
        out[:, [0, 2]] = (boxes[:, [0, 2]] - self.pad_left) / self.scale_x
        out[:, [1, 3]] = (boxes[:, [1, 3]] - self.pad_top) / self.scale_y
        out[:, [0, 2]] = np.clip(out[:, [0, 2]], 0.0, self.image_width)
        out[:, [1, 3]] = np.clip(out[:, [1, 3]], 0.0, self.image_height)
        return out

    def scores_to_image(self, scores: F32, nearest: bool = False) -> F32:
        """``(h, w, C)`` scores on a grid covering the whole input -> ``(H, W, C)`` scores at
        image resolution, sampling bilinearly (``nearest`` for label-map outputs).

        Bilinear weights sum to one, so probability vectors stay normalized. A stretched
        input (no padding) is one ``cv2.resize``: the same half-pixel-centre coordinates,
        clamped to the border cells the same way, with exact float weights where remap's
        tables round positions to 1/32 cell, and 2.5x faster on 15 channels (measured at
        80x48 to 848x480).
        """
        h, w = scores.shape[:2]
        src = np.ascontiguousarray(scores, dtype=np.float32)
        if not nearest and self.stretched:
            out = cv2.resize(
                src, (self.image_width, self.image_height), interpolation=cv2.INTER_LINEAR
            )
            return np.asarray(out.reshape(self.image_height, self.image_width, -1), np.float32)
        map1, map2 = _remap_maps(self, h, w, nearest)
        # remap's INTER_NEAREST rounds the map to the closest cell centre.
        method = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        out = cv2.remap(src, map1, cast(Any, map2), method, borderMode=cv2.BORDER_REPLICATE)
        return np.asarray(out.reshape(self.image_height, self.image_width, -1), dtype=np.float32)

    @staticmethod
    def _grid_coordinates(size: int, scale: float, pad: int, grid: int, input_size: int) -> F64:
        """Output-grid coordinate (cell centres at integers) of each image pixel centre,
        clamped to the cells over the image so letterbox padding never bleeds in."""
        ratio = grid / input_size
        coords = ((np.arange(size) + 0.5) * scale + pad) * ratio - 0.5
        first = pad * ratio
        last = (pad + size * scale) * ratio - 1.0
        if last < first:
            first = last = (first + last) / 2.0
        clipped: F64 = np.clip(coords, first, last)
        return clipped


@functools.lru_cache(maxsize=16)
def _remap_maps(
    geometry: ImageGeometry, h: int, w: int, nearest: bool
) -> tuple[NDArray[Any], NDArray[Any] | None]:
    """OpenCV's fixed-point remap tables for one camera geometry and output grid; cached,
    since every frame of a camera has the same ones."""
    g = geometry
    xs = g._grid_coordinates(g.image_width, g.scale_x, g.pad_left, w, g.input_width)
    ys = g._grid_coordinates(g.image_height, g.scale_y, g.pad_top, h, g.input_height)
    map_x = np.ascontiguousarray(
        np.broadcast_to(xs.astype(np.float32), (g.image_height, g.image_width))
    )
    map_y = np.ascontiguousarray(
        np.broadcast_to(ys.astype(np.float32)[:, None], (g.image_height, g.image_width))
    )
    map1, map2 = cv2.convertMaps(map_x, map_y, cv2.CV_16SC2, nninterpolation=nearest)
    # Nearest-neighbour tables have no fractional part (map2 is None).
    return np.asarray(map1), None if nearest else np.asarray(map2)


@dataclass(frozen=True, slots=True, eq=False)
class PreparedImage:
    """``tensor``: the network input (``(1, C, H, W)`` or ``(1, H, W, C)``, manifest dtype);
    ``geometry``: how to map results back to the image."""

    tensor: NDArray[Any]
    geometry: ImageGeometry


def to_uint8_channels(image: ImageFrame, spec: ImageInputSpec) -> U8:
    """The frame's pixels as ``(H, W)`` (1-channel models) or ``(H, W, 3)`` RGB uint8."""
    pixels = image.pixels
    if pixels.ndim == 2:
        grey = agc_to_uint8(pixels, spec.agc)
        return grey if spec.channels == 1 else np.asarray(cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB))
    if pixels.ndim == 3 and pixels.shape[2] == 3 and pixels.dtype == np.uint8:
        rgb = np.asarray(pixels, dtype=np.uint8)
        return np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)) if spec.channels == 1 else rgb
    raise InferenceError(
        f"cannot feed a {image.encoding} image with pixels {pixels.shape} {pixels.dtype} to an "
        f"image model; models take rgb8 (H, W, 3) uint8 or mono (H, W) images."
    )


def prepare_image(image: ImageFrame, spec: ImageInputSpec) -> PreparedImage:
    """The network input tensor of one image frame (see the module doc for the steps)."""
    pixels = to_uint8_channels(image, spec)
    height, width = pixels.shape[:2]
    geometry = ImageGeometry.fit(width, height, spec)
    interpolation = _INTERPOLATION[spec.interpolation]
    size = (geometry.content_width, geometry.content_height)
    resized = (
        pixels if size == (width, height) else cv2.resize(pixels, size, interpolation=interpolation)
    )
    if spec.resize == "letterbox" and size != (spec.width, spec.height):
        pad = round(spec.pad_value)
        right = spec.width - size[0] - geometry.pad_left
        bottom = spec.height - size[1] - geometry.pad_top
        resized = cv2.copyMakeBorder(
            resized,
            geometry.pad_top,
            bottom,
            geometry.pad_left,
            right,
            cv2.BORDER_CONSTANT,
            value=(pad, pad, pad),
        )
    hwc = resized.reshape(spec.height, spec.width, spec.channels)
    if spec.channels == 3 and spec.color_order == "bgr":
        hwc = hwc[:, :, ::-1]
    if spec.dtype == "uint8":
        tensor: NDArray[Any] = np.ascontiguousarray(hwc)
    else:
        # One fused multiply-add: (p * s - m) / d == p * (s / d) - m / d.
        gain = np.float32(spec.pixel_scale) / np.asarray(spec.std, dtype=np.float32)
        offset = np.asarray(spec.mean, dtype=np.float32) / np.asarray(spec.std, dtype=np.float32)
        tensor = (hwc.astype(np.float32) * gain - offset).astype(_DTYPES[spec.dtype], copy=False)
    if spec.layout == "nchw":
        tensor = np.ascontiguousarray(np.moveaxis(tensor, -1, 0))
    return PreparedImage(tensor=tensor[None], geometry=geometry)
