"""The ``input`` section of a model manifest: how an image or a LiDAR scan becomes the
network's input tensor (the records and their parsers)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, TypedDict

from semfuse_cli.models._validate import Section
from semfuse_cli.models.thermal import AgcParams

#: LiDAR range-image channels a model can ask for, in SalsaNext/RangeNet++ order.
LIDAR_CHANNELS: tuple[str, ...] = ("range", "x", "y", "z", "intensity")

#: SemanticKITTI training statistics of (range, x, y, z, intensity), as used by
#: RangeNet++ and SalsaNext (their ``arch_cfg.yaml``, ``img_means`` / ``img_stds``).
SEMANTICKITTI_MEAN: tuple[float, ...] = (12.12, 10.88, 0.23, -1.04, 0.21)
SEMANTICKITTI_STD: tuple[float, ...] = (12.32, 11.47, 6.91, 0.86, 0.16)


@dataclass(frozen=True, slots=True)
class ImageInputSpec:
    """How an image becomes the network input tensor (``role`` image_segmentation/detection).

    ``tensor = (pixel * pixel_scale - mean) / std`` per channel (model channel order), for
    float inputs; ``uint8`` inputs are fed raw. ``resize`` stretches the image to
    ``width x height``; ``letterbox`` keeps its aspect ratio and pads with ``pad_value``;
    ``tile`` runs overlapping input-sized tiles of the frame scaled to
    the input height (see ``tiling.py``). The defaults are a manifest's.
    """

    name: str | None
    width: int
    height: int
    layout: Literal["nchw", "nhwc"] = "nchw"
    channels: int = 3
    color_order: Literal["rgb", "bgr"] = "rgb"
    dtype: Literal["float32", "float16", "uint8"] = "float32"
    pixel_scale: float = 1.0 / 255.0
    mean: tuple[float, ...] = (0.0, 0.0, 0.0)
    std: tuple[float, ...] = (1.0, 1.0, 1.0)
    resize: Literal["resize", "letterbox", "tile"] = "resize"
    pad_value: float = 0.0
    interpolation: Literal["linear", "nearest", "area", "cubic"] = "linear"
    agc: AgcParams = field(default_factory=AgcParams)


@dataclass(frozen=True, slots=True)
class LidarInputSpec:
    """How a LiDAR scan becomes the network input (``role`` lidar_segmentation).

    The scan is projected to a ``height x width`` range image (see ``geometry/range_image.py``), its
    ``channels`` stacked and normalized as ``(value - mean) / std``; empty pixels are 0.
    ``adapt_normalization`` asks the pipeline to replace the mean/std of
    ``adapt_channels`` by the statistics of the log being processed (paper Sec. III-B).
    ``fov_up_deg`` / ``fov_down_deg`` fix the vertical field of view used to bin unorganized
    scans without a ring field (None: the scan's own elevation range).
    """

    name: str | None
    width: int
    height: int
    layout: Literal["nchw", "nhwc"]
    channels: tuple[str, ...]
    dtype: Literal["float32", "float16"]
    mean: tuple[float, ...]
    std: tuple[float, ...]
    adapt_normalization: bool
    adapt_channels: tuple[str, ...]
    fov_up_deg: float | None
    fov_down_deg: float | None


class _TensorGeometry(TypedDict):
    """The keys both kinds of input share: the input's name, size and memory layout."""

    name: str | None
    width: int
    height: int
    layout: Literal["nchw", "nhwc"]


def _tensor_geometry(sec: Section) -> _TensorGeometry:
    return _TensorGeometry(
        name=sec.optional_string("name"),
        width=sec.integer("width", minimum=1),
        height=sec.integer("height", minimum=1),
        layout=sec.string("layout", "nchw", ("nchw", "nhwc")),  # type: ignore[typeddict-item]
    )


#: What a manifest's ``input`` section leaves out (its size is always given).
_IMAGE = ImageInputSpec(name=None, width=1, height=1)
_AGC = AgcParams()


def image_input(sec: Section) -> ImageInputSpec:
    channels = sec.integer("channels", _IMAGE.channels, minimum=1)
    if channels not in (1, 3):
        raise sec.fail(
            "channels", f"is {channels}; image models take 1 (grey/thermal) or 3 (colour)."
        )
    dtype = sec.string("dtype", _IMAGE.dtype, ("float32", "float16", "uint8"))
    pixel_scale = sec.number("pixel_scale", _IMAGE.pixel_scale)
    mean = sec.numbers("mean", _IMAGE.mean[:1] * channels, channels)
    std = sec.numbers("std", _IMAGE.std[:1] * channels, channels)
    if any(s <= 0 for s in std):
        raise sec.fail("std", f"is {list(std)}; every std must be positive.")
    if dtype == "uint8" and (
        (sec.has("pixel_scale") and pixel_scale != 1.0)
        or any(m != 0 for m in mean)
        or any(s != 1 for s in std)
    ):
        raise sec.fail(
            "dtype",
            "is uint8, so pixels are fed raw; remove pixel_scale/mean/std or use float32.",
        )
    agc = sec.section("agc")
    agc_params = _agc(agc)
    agc.finish()
    spec = ImageInputSpec(
        **_tensor_geometry(sec),
        channels=channels,
        color_order=sec.string("color_order", _IMAGE.color_order, ("rgb", "bgr")),  # type: ignore[arg-type]
        dtype=dtype,  # type: ignore[arg-type]
        pixel_scale=1.0 if dtype == "uint8" else pixel_scale,
        mean=mean,
        std=std,
        resize=sec.string("resize", _IMAGE.resize, ("resize", "letterbox", "tile")),  # type: ignore[arg-type]
        pad_value=sec.number("pad_value", _IMAGE.pad_value, lo=0.0, hi=255.0),
        interpolation=sec.string(  # type: ignore[arg-type]
            "interpolation", _IMAGE.interpolation, ("linear", "nearest", "area", "cubic")
        ),
        agc=agc_params,
    )
    sec.finish()
    return spec


def _agc(sec: Section) -> AgcParams:
    return AgcParams(
        method=sec.string("method", _AGC.method, ("plateau", "linear")),  # type: ignore[arg-type]
        tail_rejection=sec.number("tail_rejection", _AGC.tail_rejection, lo=0.0, hi=0.49),
        plateau=sec.number("plateau", _AGC.plateau, lo=1e-6, hi=1.0),
        linear_percent=sec.number("linear_percent", _AGC.linear_percent, lo=0.0, hi=1.0),
    )


def lidar_input(sec: Section) -> LidarInputSpec:
    channels = sec.strings("channels", LIDAR_CHANNELS)
    for i, ch in enumerate(channels):
        if ch not in LIDAR_CHANNELS:
            raise sec.fail(
                f"channels[{i}]", f"is '{ch}'; LiDAR channels are {', '.join(LIDAR_CHANNELS)}."
            )
    if len(set(channels)) != len(channels) or not channels:
        raise sec.fail("channels", f"is {list(channels)}; list each channel once.")
    if channels == LIDAR_CHANNELS:
        default_mean, default_std = SEMANTICKITTI_MEAN, SEMANTICKITTI_STD
    else:
        default_mean, default_std = (0.0,) * len(channels), (1.0,) * len(channels)
    mean = sec.numbers("mean", default_mean, len(channels))
    std = sec.numbers("std", default_std, len(channels))
    if any(s <= 0 for s in std):
        raise sec.fail("std", f"is {list(std)}; every std must be positive.")
    adapt_channels = sec.strings("adapt_channels", ("z", "intensity"))
    for i, ch in enumerate(adapt_channels):
        if ch not in channels:
            raise sec.fail(
                f"adapt_channels[{i}]",
                f"is '{ch}', which is not an input channel ({', '.join(channels)}).",
            )
    fov_up = sec.optional_number("fov_up_deg")
    fov_down = sec.optional_number("fov_down_deg")
    if (fov_up is None) != (fov_down is None):
        raise sec.fail("fov_up_deg", "and fov_down_deg must be given together (or neither).")
    if fov_up is not None and fov_down is not None and fov_up <= fov_down:
        raise sec.fail("fov_up_deg", f"({fov_up}) must be above fov_down_deg ({fov_down}).")
    spec = LidarInputSpec(
        **_tensor_geometry(sec),
        channels=channels,
        dtype=sec.string("dtype", "float32", ("float32", "float16")),  # type: ignore[arg-type]
        mean=mean,
        std=std,
        adapt_normalization=sec.boolean("adapt_normalization", False),
        adapt_channels=adapt_channels,
        fov_up_deg=fov_up,
        fov_down_deg=fov_down,
    )
    sec.finish()
    return spec
