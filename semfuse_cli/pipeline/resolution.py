"""The image path's working resolution: camera frames and their calibration, scaled down.

The bundled image models take 320 x 192 (RGB) and 320 x 256 (thermal) inputs, so full-size
score images (848 x 480 x 15 classes, 24 MB a frame) carry no more information than a
424 x 240 one, at four times the cost of every per-pixel step after them: decoding the
scores, the image fusion (Eq. 4-5), warping, sampling and the videos. ``resolution`` scales
each camera's frames once, right after decoding, together with its ``CameraInfo``, so every
stage downstream works on consistent, smaller images. ``0`` keeps the native size.

Scaling by ``s = w' / w`` maps a pixel centre ``u`` to ``(u + 0.5) s - 0.5``; the intrinsics
follow: ``fx' = s fx``, ``cx' = (cx + 0.5) s - 0.5`` (same for ``y``), in ``K`` and ``P``.
Distortion coefficients act on normalized coordinates and stay as they are.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np

from semfuse_cli.errors import ConfigError
from semfuse_cli.frames import CameraInfo, DepthFrame, ImageFrame
from semfuse_cli.geometry.calibration import CalibrationTimeline
from semfuse_cli.logs.decode.bounds import DEFAULT_MAX_PIXELS, ImageBounds

#: ``thermal_max_width: model``: the thermal detector's own input width.
MODEL_WIDTH = "model"


@dataclass(frozen=True, slots=True)
class ResolutionConfig:
    """The ``resolution`` section.

    Attributes:
        rgb_max_width: RGB (and its aligned depth) frames wider than this are scaled down to
            it, keeping the aspect ratio; 0 keeps the native size. The default 424 is the
            D455's own low-resolution mode and above the bundled segmenter's 320 x 192;
            measured against native 848 it scored as well or better on a held-out flight
            and ran 17-34 % faster (docs/fusion.md, "Working resolution").
        thermal_max_width: the same for thermal frames, or ``model`` (the default): the
            thermal detector's own input width (320 for the sim set's, 640 for the real
            set's, whose persons are 5-15 px at UAV altitudes and would vanish at half size).
        max_image_megapixels: the largest camera frame (and ``CameraInfo``) a log may
            declare, in millions of pixels. A frame whose header declares more is dropped
            before it is decoded, counted as undecodable: a damaged or hostile header
            cannot make the decoder allocate gigabytes.
    """

    SECTION: ClassVar[str] = "resolution"
    rgb_max_width: int = 424
    thermal_max_width: int | str = MODEL_WIDTH
    max_image_megapixels: float = DEFAULT_MAX_PIXELS / 1e6

    def __post_init__(self) -> None:
        for name in ("rgb_max_width", "thermal_max_width"):
            value = getattr(self, name)
            if name == "thermal_max_width" and value == MODEL_WIDTH:
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, int)
                or not (value == 0 or value >= 16)
            ):
                also = ", 'model' (the detector's input width)" if name.startswith("th") else ""
                raise ConfigError(
                    f"resolution.{name} must be 0 (native){also} or a width >= 16 pixels, "
                    f"got {value!r}."
                )
        cap = self.max_image_megapixels
        if isinstance(cap, bool) or not isinstance(cap, int | float) or not 0 < cap < 1e4:
            raise ConfigError(
                f"resolution.max_image_megapixels must be a number in (0, 10000), got {cap!r}."
            )

    @property
    def max_image_pixels(self) -> int:
        return int(self.max_image_megapixels * 1e6)

    def thermal_width(self, model_width: int | None) -> int:
        """The thermal working width: ``model`` resolved to ``model_width`` (native
        without a thermal model)."""
        if self.thermal_max_width == MODEL_WIDTH:
            return model_width or 0
        assert isinstance(self.thermal_max_width, int)
        return self.thermal_max_width


def image_bounds(
    config: ResolutionConfig,
    infos: Mapping[str, CameraInfo],
    calibrations: Iterable[CalibrationTimeline] = (),
) -> ImageBounds:
    """What each camera frame of the log may declare: its ``CameraInfo``'s size (any of
    them, where a calibration changes the size during the log), at most
    ``max_image_megapixels``.

    Raises:
        ConfigError: a ``CameraInfo`` declares more pixels than the cap.
    """
    cap = config.max_image_pixels
    sizes: dict[str, set[tuple[int, int]]] = {}
    every = [*infos.values(), *(i for t in calibrations for i in t.infos)]
    for info in every:
        sizes.setdefault(info.frame_id, set()).add((info.width, info.height))
        if info.width * info.height > cap:
            raise ConfigError(
                f"the CameraInfo of frame {info.frame_id!r} declares {info.width}x"
                f"{info.height} = {info.width * info.height / 1e6:.1f} Mpx, more than "
                f"resolution.max_image_megapixels ({config.max_image_megapixels:g}); raise it "
                "if the camera really is that large"
            )
    return ImageBounds(
        cap,
        {
            frame: next(iter(found)) if len(found) == 1 else frozenset(found)
            for frame, found in sizes.items()
        },
    )


def target_size(width: int, height: int, max_width: int) -> tuple[int, int]:
    """The scaled ``(width, height)``: at most ``max_width`` wide, aspect kept (0: native)."""
    if max_width <= 0 or width <= max_width:
        return width, height
    return max_width, max(1, round(height * max_width / width))


def scale_camera_info(info: CameraInfo, width: int, height: int) -> CameraInfo:
    """``info`` for the image scaled to ``width x height`` (pixel centres kept aligned)."""
    if (width, height) == (info.width, info.height):
        return info
    sx, sy = width / info.width, height / info.height
    scale = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
    return dataclasses.replace(info, width=width, height=height, k=scale @ info.k, p=scale @ info.p)


class FrameScaler:
    """Scales the camera frames of one camera role to its working size."""

    def __init__(self, max_width: int) -> None:
        self.max_width = max_width

    def size(self, width: int, height: int) -> tuple[int, int]:
        return target_size(width, height, self.max_width)

    def image(self, frame: ImageFrame) -> ImageFrame:
        """Area-averaged (anti-aliased) colour, grey or 16-bit image."""
        return self._resized(frame, cv2.INTER_AREA)

    def depth(self, frame: DepthFrame) -> DepthFrame:
        """Nearest-neighbour depth: no depth is invented between a foreground and a
        background (an averaged edge would be a surface nobody saw); NaN stays NaN."""
        w, h = self.size(frame.width, frame.height)
        if (w, h) == (frame.width, frame.height):
            return frame
        depth = cv2.resize(frame.depth, (w, h), interpolation=cv2.INTER_NEAREST)
        return dataclasses.replace(frame, depth=np.asarray(depth, dtype=np.float32))

    def depth_image(self, frame: ImageFrame) -> ImageFrame:
        """A depth image's raw pixels (millimetres or metres), nearest neighbour: the same
        pixels :meth:`depth` keeps, picked before the conversion to metres, which then
        touches a quarter of them at half size."""
        return self._resized(frame, cv2.INTER_NEAREST)

    def _resized(self, frame: ImageFrame, interpolation: int) -> ImageFrame:
        w, h = self.size(frame.width, frame.height)
        if (w, h) == (frame.width, frame.height):
            return frame
        pixels = cv2.resize(np.asarray(frame.pixels), (w, h), interpolation=interpolation)
        return dataclasses.replace(frame, pixels=np.ascontiguousarray(pixels))

    def jpeg_reduction(self, info: CameraInfo) -> int:
        """2, 4 or 8 when the working size is exactly that fraction of the camera's (then a
        JPEG decodes straight to it), else 1."""
        w, h = self.size(info.width, info.height)
        for factor in (8, 4, 2):
            if info.width == w * factor and info.height == h * factor:
                return factor
        return 1

    def info(self, info: CameraInfo) -> CameraInfo:
        return scale_camera_info(info, *self.size(info.width, info.height))
