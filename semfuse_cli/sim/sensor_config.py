"""Validated settings of the sensors: the LiDAR, the RGB-D cameras, the thermal camera and
the odometry (frozen dataclasses with the paper's defaults; see :mod:`semfuse_cli.sim.config`)."""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, replace
from typing import Any, ClassVar

from semfuse_cli.sim._checks import choice, flag, integer, number, text
from semfuse_cli.sim.errors import SimConfigError
from semfuse_cli.sim.mounts import (
    ADK_THERMAL,
    D455_COLOR,
    OPTICAL_RPY_DEG,
    Extrinsic,
    PinholeConfig,
    check_chain,
    optical_mount,
)

COLUMN_CHOICES: tuple[int, ...] = (512, 1024, 2048)


def uniform_beams(top_deg: float, bottom_deg: float, beams: int) -> tuple[float, ...]:
    """Beam elevations from ``top_deg`` (row 0) down to ``bottom_deg``, evenly spaced."""
    step = (top_deg - bottom_deg) / (beams - 1)
    return tuple(round(top_deg - i * step, 6) for i in range(beams))


def hdl64_beams() -> tuple[float, ...]:
    """HDL-64E elevations: upper block +2.0 to -8.33 deg (1/3 deg), lower -8.83 to -24.33."""
    upper = [2.0 - i / 3.0 for i in range(32)]
    lower = [-8.83 - 0.5 * i for i in range(32)]
    return tuple(round(a, 6) for a in upper + lower)


class _Periodic:
    """A sensor that publishes every ``period_ns`` (``rate_hz`` per second)."""

    __slots__ = ()
    rate_hz: float

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


@dataclass(frozen=True, slots=True)
class LidarConfig(_Periodic):
    """A spinning LiDAR (defaults: Ouster OS0-128, 1024x10).

    Attributes:
        model: name written to the metadata topic (``OS-0-128``, ``HDL-64E``).
        beam_altitudes_deg: elevation of every beam, row 0 = top beam.
        columns: azimuth columns per sweep (512, 1024 or 2048).
        rate_hz: sweeps per second; column ``c`` fires at ``stamp + c / (columns * rate)``.
        max_range_m: detection range of an 80 % Lambertian target hit head-on; darker and
            slanted surfaces are lost earlier (range limit ~ sqrt(reflectivity * cos)).
        min_range_m: closer returns are dropped (blind zone).
        range_noise_m: standard deviation of the range noise.
        dropout_prob: probability that a valid return is lost anyway.
        dynamic_slices: the moving objects are posed at this many instants per sweep (the
            sensor pose is exact per column); 10 at 10 Hz = every 10 ms.
        topic / frame_id: where the organized ``PointCloud2`` is published.
        metadata_topic: ``std_msgs/String`` with the driver-style metadata JSON, or "".
        extrinsics: TF chain ``base_link -> ... -> frame_id``.
    """

    SECTION: ClassVar[str] = "lidar"
    model: str = "OS-0-128"
    beam_altitudes_deg: tuple[float, ...] = uniform_beams(45.0, -45.0, 128)
    columns: int = 1024
    rate_hz: float = 10.0
    max_range_m: float = 75.0
    min_range_m: float = 0.3
    range_noise_m: float = 0.015
    dropout_prob: float = 0.005
    dynamic_slices: int = 10
    topic: str = "/ouster/points"
    frame_id: str = "os_lidar"
    metadata_topic: str = "/ouster/metadata"
    extrinsics: tuple[Extrinsic, ...] = (
        Extrinsic("base_link", "os_sensor", (0.12, 0.0, -0.16)),
        # as the Ouster driver publishes it: rotated 180 deg about z, 36.18 mm up
        Extrinsic("os_sensor", "os_lidar", (0.0, 0.0, 0.03618), (0.0, 0.0, 180.0)),
    )

    def __post_init__(self) -> None:
        s = self.SECTION
        text(f"{s}.model", self.model)
        if not isinstance(self.beam_altitudes_deg, tuple) or len(self.beam_altitudes_deg) < 2:
            raise SimConfigError(f"{s}.beam_altitudes_deg must list at least 2 beam elevations.")
        for i, a in enumerate(self.beam_altitudes_deg):
            number(f"{s}.beam_altitudes_deg[{i}]", a, -90.0, 90.0)
        if any(b >= a for a, b in itertools.pairwise(self.beam_altitudes_deg)):
            raise SimConfigError(
                f"{s}.beam_altitudes_deg must decrease from row 0 (top beam) to the bottom beam."
            )
        integer(f"{s}.columns", self.columns)
        choice(f"{s}.columns", self.columns, COLUMN_CHOICES)
        number(f"{s}.rate_hz", self.rate_hz, 0.0, 100.0, open_lo=True)
        number(f"{s}.max_range_m", self.max_range_m, 0.0, open_lo=True)
        number(f"{s}.min_range_m", self.min_range_m, 0.0, self.max_range_m)
        number(f"{s}.range_noise_m", self.range_noise_m, 0.0, 1.0)
        number(f"{s}.dropout_prob", self.dropout_prob, 0.0, 1.0)
        integer(f"{s}.dynamic_slices", self.dynamic_slices, 1, self.columns)
        text(f"{s}.topic", self.topic)
        text(f"{s}.frame_id", self.frame_id)
        if not isinstance(self.metadata_topic, str):
            raise SimConfigError(f'{s}.metadata_topic must be a string ("" for none).')
        check_chain(f"{s}.extrinsics", self.extrinsics, self.frame_id)

    @property
    def beams(self) -> int:
        return len(self.beam_altitudes_deg)


CAMERA_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
RESERVED_NAMES: tuple[str, ...] = ("lidar", "thermal", "odom")
"""Names a camera may not take: their ``/ground_truth/<name>/...`` topics are the other
sensors'."""

DEFAULT_MOUNT = ((0.20, 0.0, -0.10), (0.0, 45.0, 0.0))
"""``(xyz, rpy_deg)`` of the default rig's camera on ``base_link``: 45 deg down."""


@dataclass(frozen=True, slots=True)
class CameraConfig(_Periodic):
    """One RGB-D camera: JPEG colour, aligned 16UC1 depth (mm) and their ``CameraInfo``.

    Topics, frames and ground truth follow the camera's ``name`` (realsense2_camera's
    namespace layout): left empty, ``color_topic`` is ``/<name>/color/image_raw/compressed``,
    ``info_topic`` ``/<name>/color/camera_info``, ``depth_topic``
    ``/<name>/aligned_depth_to_color/image_raw``, ``depth_info_topic``
    ``/<name>/aligned_depth_to_color/camera_info``, ``frame_id``
    ``<name>_color_optical_frame`` and ``extrinsics`` the default mount (45 deg down)
    ``base_link -> <name>_link -> frame_id``. The default name ``camera`` gives the default
    rig's topics.

    Attributes:
        name: the camera's namespace (letters, digits, ``_``; not lidar, thermal, odom).
        enabled: False leaves out colour, depth and their ground truth.
        intrinsics: colour lens; depth is aligned to it (same frame, same CameraInfo).
        rate_hz / phase_ns: frames at ``start + phase_ns + k / rate_hz``.
        jpeg_quality: of the published ``CompressedImage``.
        noise_std: Gaussian sensor noise (8-bit DN) added before JPEG compression.
        exposure: scale from scene radiance to sensor value (1 = sun-lit white at ~ 255).
        depth: publish the aligned depth image.
        depth_min_m / depth_max_m: valid depth band; outside it depth is 0 (no data).
        depth_disparity_noise_px / depth_baseline_m: stereo noise model
            ``sigma_z = z^2 * sigma_d / (fx * baseline)``.
        depth_subpixel: disparity quantization of the stereo matcher (px; 0 = none).
        depth_dropout_prob: random holes in the depth image.
        extrinsics: TF chain ``base_link -> ... -> frame_id``.
    """

    SECTION: ClassVar[str] = "camera"
    name: str = "camera"
    enabled: bool = True
    intrinsics: PinholeConfig = D455_COLOR
    rate_hz: float = 30.0
    phase_ns: int = 3_300_000
    jpeg_quality: int = 90
    noise_std: float = 2.0
    exposure: float = 1.0
    depth: bool = True
    depth_min_m: float = 0.4
    depth_max_m: float = 20.0
    depth_disparity_noise_px: float = 0.08
    depth_baseline_m: float = 0.095
    depth_subpixel: float = 1.0 / 32.0
    depth_dropout_prob: float = 0.01
    color_topic: str = ""
    info_topic: str = ""
    depth_topic: str = ""
    depth_info_topic: str = ""
    frame_id: str = ""
    extrinsics: tuple[Extrinsic, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not CAMERA_NAME.fullmatch(self.name):
            raise SimConfigError(
                f"camera name {self.name!r} must start with a letter and hold only letters, "
                "digits and _ (it becomes the topic namespace)."
            )
        s = self.key
        if self.name in RESERVED_NAMES:
            raise SimConfigError(
                f"{s}.name {self.name!r} is taken by another sensor; pick another name "
                f"(not {', '.join(RESERVED_NAMES)})."
            )
        self._fill_names()
        flag(f"{s}.enabled", self.enabled)
        flag(f"{s}.depth", self.depth)
        self.intrinsics.check(f"{s}.intrinsics")
        number(f"{s}.rate_hz", self.rate_hz, 0.0, 1000.0, open_lo=True)
        integer(f"{s}.phase_ns", self.phase_ns, 0, 10**9)
        integer(f"{s}.jpeg_quality", self.jpeg_quality, 1, 100)
        number(f"{s}.noise_std", self.noise_std, 0.0, 64.0)
        number(f"{s}.exposure", self.exposure, 0.0, open_lo=True)
        number(f"{s}.depth_min_m", self.depth_min_m, 0.0)
        number(f"{s}.depth_max_m", self.depth_max_m, self.depth_min_m, 65.0, open_lo=True)
        number(f"{s}.depth_disparity_noise_px", self.depth_disparity_noise_px, 0.0, 10.0)
        number(f"{s}.depth_baseline_m", self.depth_baseline_m, 0.0, open_lo=True)
        number(f"{s}.depth_subpixel", self.depth_subpixel, 0.0, 1.0)
        number(f"{s}.depth_dropout_prob", self.depth_dropout_prob, 0.0, 1.0)
        for key in self.topic_keys():
            text(f"{s}.{key}", getattr(self, key))
        check_chain(f"{s}.extrinsics", self.extrinsics, self.frame_id)

    def _fill_names(self) -> None:
        """Empty topics, frame and mount take the name's defaults (see the class doc)."""
        n = self.name
        derived = {
            "color_topic": f"/{n}/color/image_raw/compressed",
            "info_topic": f"/{n}/color/camera_info",
            "depth_topic": f"/{n}/aligned_depth_to_color/image_raw",
            "depth_info_topic": f"/{n}/aligned_depth_to_color/camera_info",
            "frame_id": f"{n}_color_optical_frame",
        }
        for key, value in derived.items():
            if getattr(self, key) == "":
                object.__setattr__(self, key, value)  # frozen: filled once, at creation
        if self.extrinsics == ():
            mount = optical_mount(n, *DEFAULT_MOUNT)
            if self.frame_id != mount[-1].child:
                mount = (
                    mount[0],
                    Extrinsic(mount[0].child, self.frame_id, (0.0, 0.0, 0.0), OPTICAL_RPY_DEG),
                )
            object.__setattr__(self, "extrinsics", mount)

    @staticmethod
    def topic_keys() -> tuple[str, ...]:
        return ("color_topic", "info_topic", "depth_topic", "depth_info_topic", "frame_id")

    @property
    def key(self) -> str:
        """How errors name this camera: ``camera`` (the default one) or ``cameras[<name>]``."""
        return self.SECTION if self.name == "camera" else f"cameras[{self.name}]"

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics this camera publishes (depth ones only with ``depth``)."""
        extra = (self.depth_topic, self.depth_info_topic) if self.depth else ()
        return (self.color_topic, self.info_topic, *extra)


def renamed(camera: CameraConfig, name: str) -> CameraConfig:
    """``camera`` under another name: the topics and frames that followed the old name follow
    the new one (``replace(camera, name=...)`` would keep the old ones)."""
    old, new = CameraConfig(name=camera.name), CameraConfig(name=name)
    values: dict[str, Any] = {
        key: getattr(new if getattr(camera, key) == getattr(old, key) else camera, key)
        for key in CameraConfig.topic_keys()
    }
    frames = {f"{camera.name}_link": f"{name}_link", camera.frame_id: values["frame_id"]}
    values["extrinsics"] = tuple(
        replace(e, parent=frames.get(e.parent, e.parent), child=frames.get(e.child, e.child))
        for e in camera.extrinsics
    )
    return replace(camera, name=name, **values)


@dataclass(frozen=True, slots=True)
class ThermalConfig(_Periodic):
    """The thermal camera: raw 16-bit radiometric counts (``mono16``), no AGC applied.

    Counts are linear in apparent temperature:
    ``counts = counts_at_0c + counts_per_kelvin * T_apparent`` (deg C), plus a fixed
    per-pixel offset pattern and temporal noise, after an optical blur.

    Attributes:
        enabled: False leaves out the thermal camera and its ground truth.
        intrinsics: lens and resolution (FLIR ADK, 640x512).
        rate_hz / phase_ns: frames at ``start + phase_ns + k / rate_hz``.
        ambient_c: air temperature; surfaces sit near it unless heated.
        sky_c: apparent temperature of the clear sky (cold).
        counts_at_0c / counts_per_kelvin: radiometric response.
        noise_counts: temporal noise; fixed_pattern_counts: per-pixel offset pattern.
        blur_sigma_px: optical blur of the germanium lens.
        topic / info_topic / frame_id / extrinsics: as for the camera.
    """

    SECTION: ClassVar[str] = "thermal"
    enabled: bool = True
    intrinsics: PinholeConfig = ADK_THERMAL
    rate_hz: float = 9.0
    phase_ns: int = 11_700_000
    ambient_c: float = 18.0
    sky_c: float = -25.0
    counts_at_0c: float = 7200.0
    counts_per_kelvin: float = 32.0
    noise_counts: float = 3.0
    fixed_pattern_counts: float = 6.0
    blur_sigma_px: float = 0.7
    topic: str = "/thermal/image_raw"
    info_topic: str = "/thermal/camera_info"
    frame_id: str = "thermal_optical_frame"
    extrinsics: tuple[Extrinsic, ...] = (
        Extrinsic("base_link", "thermal_link", (0.20, 0.06, -0.14), (0.0, 45.0, 0.0)),
        Extrinsic("thermal_link", "thermal_optical_frame", (0.0, 0.0, 0.0), OPTICAL_RPY_DEG),
    )

    def __post_init__(self) -> None:
        s = self.SECTION
        flag(f"{s}.enabled", self.enabled)
        self.intrinsics.check(f"{s}.intrinsics")
        number(f"{s}.rate_hz", self.rate_hz, 0.0, 1000.0, open_lo=True)
        integer(f"{s}.phase_ns", self.phase_ns, 0, 10**9)
        number(f"{s}.ambient_c", self.ambient_c, -40.0, 50.0)
        number(f"{s}.sky_c", self.sky_c, -100.0, 50.0)
        number(f"{s}.counts_at_0c", self.counts_at_0c, 0.0, 60000.0)
        number(f"{s}.counts_per_kelvin", self.counts_per_kelvin, 0.0, 1000.0, open_lo=True)
        number(f"{s}.noise_counts", self.noise_counts, 0.0, 1000.0)
        number(f"{s}.fixed_pattern_counts", self.fixed_pattern_counts, 0.0, 1000.0)
        number(f"{s}.blur_sigma_px", self.blur_sigma_px, 0.0, 10.0)
        for key in ("topic", "info_topic", "frame_id"):
            text(f"{s}.{key}", getattr(self, key))
        check_chain(f"{s}.extrinsics", self.extrinsics, self.frame_id)


@dataclass(frozen=True, slots=True)
class OdometryConfig(_Periodic):
    """``nav_msgs/Odometry`` of ``base_link`` in ``map`` from the true trajectory.

    The published pose is ``drift(t) @ T_true(t) @ noise``: ``drift`` is a random walk
    (position in metres and yaw in degrees per sqrt(second)) anchored at identity at the
    start; ``noise`` is white per message. The twist is the true body velocity.
    """

    SECTION: ClassVar[str] = "odometry"
    rate_hz: float = 100.0
    position_noise_m: float = 0.005
    rotation_noise_deg: float = 0.05
    drift_position_m_per_sqrt_s: float = 0.01
    drift_yaw_deg_per_sqrt_s: float = 0.02
    topic: str = "/odom"
    frame_id: str = "map"
    child_frame_id: str = "base_link"

    def __post_init__(self) -> None:
        s = self.SECTION
        number(f"{s}.rate_hz", self.rate_hz, 0.0, 10000.0, open_lo=True)
        for key in (
            "position_noise_m",
            "rotation_noise_deg",
            "drift_position_m_per_sqrt_s",
            "drift_yaw_deg_per_sqrt_s",
        ):
            number(f"{s}.{key}", getattr(self, key), 0.0, 100.0)
        for key in ("topic", "frame_id"):
            text(f"{s}.{key}", getattr(self, key))
        if self.child_frame_id != "base_link":
            raise SimConfigError(
                f"{s}.child_frame_id must be base_link (the sensor extrinsics hang off it), "
                f"got {self.child_frame_id!r}."
            )
