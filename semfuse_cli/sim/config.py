"""Validated settings of the simulator (frozen dataclasses with the paper's defaults).

The defaults reproduce the platform of Bultmann et al. (ECMR 2021, Sec. III-A): a DJI M210
with an Ouster OS0-128, a RealSense D455 (colour + aligned depth) and a FLIR ADK thermal
camera, flying ~12 m above an urban scene. :func:`preset_config` switches to the
ground-vehicle domain of KITTI (Velodyne HDL-64 on a car). Every value is checked when the
record is built; a bad one raises :class:`~semfuse_cli.sim.errors.SimConfigError` naming the
key (``lidar.columns``). Seconds and Hz appear only here, as user-facing knobs; the
simulator works in ``int`` nanoseconds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar, Literal, TypeVar, cast

from semfuse_cli.sim.errors import SimConfigError

LogFormat = Literal["mcap", "bag", "ros2"]
LidarPreset = Literal["os0-128", "hdl-64"]
PlatformKind = Literal["uav", "car"]
FORMATS: tuple[str, ...] = ("mcap", "bag", "ros2")
LIDAR_PRESETS: tuple[str, ...] = ("os0-128", "hdl-64")
PLATFORM_KINDS: tuple[str, ...] = ("uav", "car")
COLUMN_CHOICES: tuple[int, ...] = (512, 1024, 2048)

Vec3 = tuple[float, float, float]
T = TypeVar("T")


# --------------------------------------------------------------------------- checks


def _num(
    key: str,
    value: object,
    lo: float | None = None,
    hi: float | None = None,
    *,
    open_lo: bool = False,
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SimConfigError(f"{key} must be a number, got {value!r} ({type(value).__name__}).")
    out = float(value)
    if not math.isfinite(out):
        raise SimConfigError(f"{key} must be finite, got {value!r}.")
    if lo is not None and (out < lo or (open_lo and out == lo)):
        bound = f"> {lo}" if open_lo else f">= {lo}"
        raise SimConfigError(f"{key} must be {bound}, got {value!r}.")
    if hi is not None and out > hi:
        raise SimConfigError(f"{key} must be <= {hi}, got {value!r}.")
    return out


def _int(key: str, value: object, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SimConfigError(f"{key} must be an integer, got {value!r} ({type(value).__name__}).")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise SimConfigError(f"{key} must lie in [{lo}, {hi}], got {value}.")
    return value


def _choice(key: str, value: object, choices: tuple[Any, ...]) -> None:
    if value not in choices:
        raise SimConfigError(f"{key} must be one of {', '.join(map(str, choices))}; got {value!r}.")


def _bool(key: str, value: object) -> None:
    if not isinstance(value, bool):
        raise SimConfigError(f"{key} must be true or false, got {value!r}.")


def _vec(key: str, value: object, n: int = 3) -> None:
    if not isinstance(value, tuple) or len(value) != n:
        raise SimConfigError(f"{key} must be a list of {n} numbers, got {value!r}.")
    for i, v in enumerate(value):
        _num(f"{key}[{i}]", v)


def _name(key: str, value: object) -> None:
    if not isinstance(value, str) or not value:
        raise SimConfigError(f"{key} must be a non-empty string, got {value!r}.")


# --------------------------------------------------------------------------- records


@dataclass(frozen=True, slots=True)
class Extrinsic:
    """One static TF edge ``T_parent_child`` from a translation and roll-pitch-yaw.

    The rotation is ``Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (ROS fixed-axis RPY), angles in
    degrees; positive pitch turns a forward-looking ``x`` axis down.
    """

    parent: str
    child: str
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)

    def check(self, key: str) -> None:
        _name(f"{key}.parent", self.parent)
        _name(f"{key}.child", self.child)
        if self.parent == self.child:
            raise SimConfigError(f"{key}: parent and child are both {self.parent!r}.")
        _vec(f"{key}.xyz", self.xyz)
        _vec(f"{key}.rpy_deg", self.rpy_deg)


def _check_chain(key: str, chain: tuple[Extrinsic, ...], frame_id: str) -> None:
    """A chain must lead from ``base_link`` to the sensor frame, edge by edge."""
    if not chain:
        raise SimConfigError(f"{key} must hold at least one edge from base_link to {frame_id}.")
    for i, edge in enumerate(chain):
        if not isinstance(edge, Extrinsic):
            raise SimConfigError(f"{key}[{i}] must be an extrinsic, got {edge!r}.")
        edge.check(f"{key}[{i}]")
    parents = [e.parent for e in chain]
    children = [e.child for e in chain]
    if parents[0] != "base_link" or children[-1] != frame_id or parents[1:] != children[:-1]:
        path = " -> ".join([parents[0], *children])
        raise SimConfigError(f"{key} must be a chain base_link -> ... -> {frame_id}; got {path}.")


OPTICAL_RPY_DEG: Vec3 = (-90.0, 0.0, -90.0)
"""Rotation from a ROS body frame (x forward, y left, z up) to its optical frame."""


def uniform_beams(top_deg: float, bottom_deg: float, beams: int) -> tuple[float, ...]:
    """Beam elevations from ``top_deg`` (row 0) down to ``bottom_deg``, evenly spaced."""
    step = (top_deg - bottom_deg) / (beams - 1)
    return tuple(round(top_deg - i * step, 6) for i in range(beams))


def hdl64_beams() -> tuple[float, ...]:
    """HDL-64E elevations: upper block +2.0 to -8.33 deg (1/3 deg), lower -8.83 to -24.33."""
    upper = [2.0 - i / 3.0 for i in range(32)]
    lower = [-8.83 - 0.5 * i for i in range(32)]
    return tuple(round(a, 6) for a in upper + lower)


@dataclass(frozen=True, slots=True)
class LidarConfig:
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
        _name(f"{s}.model", self.model)
        if not isinstance(self.beam_altitudes_deg, tuple) or len(self.beam_altitudes_deg) < 2:
            raise SimConfigError(f"{s}.beam_altitudes_deg must list at least 2 beam elevations.")
        for i, a in enumerate(self.beam_altitudes_deg):
            _num(f"{s}.beam_altitudes_deg[{i}]", a, -90.0, 90.0)
        if any(b >= a for a, b in itertools.pairwise(self.beam_altitudes_deg)):
            raise SimConfigError(
                f"{s}.beam_altitudes_deg must decrease from row 0 (top beam) to the bottom beam."
            )
        _int(f"{s}.columns", self.columns)
        _choice(f"{s}.columns", self.columns, COLUMN_CHOICES)
        _num(f"{s}.rate_hz", self.rate_hz, 0.0, 100.0, open_lo=True)
        _num(f"{s}.max_range_m", self.max_range_m, 0.0, open_lo=True)
        _num(f"{s}.min_range_m", self.min_range_m, 0.0, self.max_range_m)
        _num(f"{s}.range_noise_m", self.range_noise_m, 0.0, 1.0)
        _num(f"{s}.dropout_prob", self.dropout_prob, 0.0, 1.0)
        _int(f"{s}.dynamic_slices", self.dynamic_slices, 1, self.columns)
        _name(f"{s}.topic", self.topic)
        _name(f"{s}.frame_id", self.frame_id)
        if not isinstance(self.metadata_topic, str):
            raise SimConfigError(f'{s}.metadata_topic must be a string ("" for none).')
        _check_chain(f"{s}.extrinsics", self.extrinsics, self.frame_id)

    @property
    def beams(self) -> int:
        return len(self.beam_altitudes_deg)

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


@dataclass(frozen=True, slots=True)
class PinholeConfig:
    """Intrinsics of a pinhole camera with ``plumb_bob`` distortion ``(k1, k2, p1, p2, k3)``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def check(self, key: str) -> None:
        _int(f"{key}.width", self.width, 8, 8192)
        _int(f"{key}.height", self.height, 8, 8192)
        _num(f"{key}.fx", self.fx, 1.0)
        _num(f"{key}.fy", self.fy, 1.0)
        _num(f"{key}.cx", self.cx, 0.0, float(self.width))
        _num(f"{key}.cy", self.cy, 0.0, float(self.height))
        _vec(f"{key}.distortion", self.distortion, 5)

    def scaled(self, width: int, height: int) -> PinholeConfig:
        """The same lens at another resolution (as RealSense/FLIR modes are)."""
        sx, sy = width / self.width, height / self.height
        return replace(
            self,
            width=width,
            height=height,
            fx=self.fx * sx,
            fy=self.fy * sy,
            cx=self.cx * sx,
            cy=self.cy * sy,
        )


# RealSense D455 colour imager at 848x480 (~90 x 59 deg), factory-style Brown-Conrady terms.
D455_COLOR = PinholeConfig(
    848, 480, 425.8, 425.3, 423.1, 241.6, (-0.0553, 0.0652, 0.00031, 0.00058, -0.0207)
)
# FLIR ADK (Boson 640, 50 deg HFOV lens).
ADK_THERMAL = PinholeConfig(640, 512, 686.0, 686.0, 319.2, 257.1, (-0.105, 0.082, 0.0, 0.0, 0.0))


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """The RGB-D camera: JPEG colour, aligned 16UC1 depth (mm) and their ``CameraInfo``.

    Attributes:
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
        extrinsics: TF chain ``base_link -> camera_link -> frame_id``.
    """

    SECTION: ClassVar[str] = "camera"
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
    color_topic: str = "/camera/color/image_raw/compressed"
    info_topic: str = "/camera/color/camera_info"
    depth_topic: str = "/camera/aligned_depth_to_color/image_raw"
    depth_info_topic: str = "/camera/aligned_depth_to_color/camera_info"
    frame_id: str = "camera_color_optical_frame"
    extrinsics: tuple[Extrinsic, ...] = (
        Extrinsic("base_link", "camera_link", (0.20, 0.0, -0.10), (0.0, 45.0, 0.0)),
        Extrinsic("camera_link", "camera_color_optical_frame", (0.0, 0.0, 0.0), OPTICAL_RPY_DEG),
    )

    def __post_init__(self) -> None:
        s = self.SECTION
        _bool(f"{s}.enabled", self.enabled)
        _bool(f"{s}.depth", self.depth)
        self.intrinsics.check(f"{s}.intrinsics")
        _num(f"{s}.rate_hz", self.rate_hz, 0.0, 1000.0, open_lo=True)
        _int(f"{s}.phase_ns", self.phase_ns, 0, 10**9)
        _int(f"{s}.jpeg_quality", self.jpeg_quality, 1, 100)
        _num(f"{s}.noise_std", self.noise_std, 0.0, 64.0)
        _num(f"{s}.exposure", self.exposure, 0.0, open_lo=True)
        _num(f"{s}.depth_min_m", self.depth_min_m, 0.0)
        _num(f"{s}.depth_max_m", self.depth_max_m, self.depth_min_m, 65.0, open_lo=True)
        _num(f"{s}.depth_disparity_noise_px", self.depth_disparity_noise_px, 0.0, 10.0)
        _num(f"{s}.depth_baseline_m", self.depth_baseline_m, 0.0, open_lo=True)
        _num(f"{s}.depth_subpixel", self.depth_subpixel, 0.0, 1.0)
        _num(f"{s}.depth_dropout_prob", self.depth_dropout_prob, 0.0, 1.0)
        for key in ("color_topic", "info_topic", "depth_topic", "depth_info_topic", "frame_id"):
            _name(f"{s}.{key}", getattr(self, key))
        _check_chain(f"{s}.extrinsics", self.extrinsics, self.frame_id)

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


@dataclass(frozen=True, slots=True)
class ThermalConfig:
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
        _bool(f"{s}.enabled", self.enabled)
        self.intrinsics.check(f"{s}.intrinsics")
        _num(f"{s}.rate_hz", self.rate_hz, 0.0, 1000.0, open_lo=True)
        _int(f"{s}.phase_ns", self.phase_ns, 0, 10**9)
        _num(f"{s}.ambient_c", self.ambient_c, -40.0, 50.0)
        _num(f"{s}.sky_c", self.sky_c, -100.0, 50.0)
        _num(f"{s}.counts_at_0c", self.counts_at_0c, 0.0, 60000.0)
        _num(f"{s}.counts_per_kelvin", self.counts_per_kelvin, 0.0, 1000.0, open_lo=True)
        _num(f"{s}.noise_counts", self.noise_counts, 0.0, 1000.0)
        _num(f"{s}.fixed_pattern_counts", self.fixed_pattern_counts, 0.0, 1000.0)
        _num(f"{s}.blur_sigma_px", self.blur_sigma_px, 0.0, 10.0)
        for key in ("topic", "info_topic", "frame_id"):
            _name(f"{s}.{key}", getattr(self, key))
        _check_chain(f"{s}.extrinsics", self.extrinsics, self.frame_id)

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


@dataclass(frozen=True, slots=True)
class OdometryConfig:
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
        _num(f"{s}.rate_hz", self.rate_hz, 0.0, 10000.0, open_lo=True)
        for key in (
            "position_noise_m",
            "rotation_noise_deg",
            "drift_position_m_per_sqrt_s",
            "drift_yaw_deg_per_sqrt_s",
        ):
            _num(f"{s}.{key}", getattr(self, key), 0.0, 100.0)
        for key in ("topic", "frame_id"):
            _name(f"{s}.{key}", getattr(self, key))
        if self.child_frame_id != "base_link":
            raise SimConfigError(
                f"{s}.child_frame_id must be base_link (the sensor extrinsics hang off it), "
                f"got {self.child_frame_id!r}."
            )

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)


@dataclass(frozen=True, slots=True)
class PlatformConfig:
    """How the sensor platform moves.

    Attributes:
        kind: ``uav`` (flies above the streets of a loop around city blocks, nose along the
            path, banking in turns) or ``car`` (drives the right lane of that loop).
        height_m: height of ``base_link`` above the road (UAV altitude; 0 for a car, whose
            ``base_link`` is on the ground below the rear axle).
        speed_mps: ground speed along the path.
        loop_blocks: the route circles this many blocks (x, y) from the grid corner
            ``route_origin_block``.
        route_origin_block: (i, j) block index where the loop's lower-left corner sits.
        start_fraction: where on the loop the flight starts (0..1 of its length).
        wobble_deg: amplitude of small attitude oscillations (UAV hover control).
        altitude_wave_m: amplitude of a slow altitude oscillation (UAV).
    """

    SECTION: ClassVar[str] = "platform"
    kind: PlatformKind = "uav"
    height_m: float = 12.0
    speed_mps: float = 3.0
    loop_blocks: tuple[int, int] = (1, 1)
    route_origin_block: tuple[int, int] = (1, 1)
    start_fraction: float = 0.0
    wobble_deg: float = 0.6
    altitude_wave_m: float = 0.8

    def __post_init__(self) -> None:
        s = self.SECTION
        _choice(f"{s}.kind", self.kind, PLATFORM_KINDS)
        _num(f"{s}.height_m", self.height_m, 0.0, 500.0)
        _num(f"{s}.speed_mps", self.speed_mps, 0.0, 60.0)
        for key in ("loop_blocks", "route_origin_block"):
            value = getattr(self, key)
            if not isinstance(value, tuple) or len(value) != 2:
                raise SimConfigError(f"{s}.{key} must be two integers, got {value!r}.")
            for i, v in enumerate(value):
                _int(f"{s}.{key}[{i}]", v, 1 if key == "loop_blocks" else 0, 64)
        _num(f"{s}.start_fraction", self.start_fraction, 0.0, 1.0)
        _num(f"{s}.wobble_deg", self.wobble_deg, 0.0, 20.0)
        _num(f"{s}.altitude_wave_m", self.altitude_wave_m, 0.0, 50.0)


@dataclass(frozen=True, slots=True)
class SceneConfig:
    """The procedural city (all counts are drawn from the seed).

    Attributes:
        blocks: city blocks along x and y; the route must fit inside.
        block_size_m: (min, max) side length of a block, sidewalk included.
        road_width_m: kerb to kerb (two lanes and two parking strips).
        sidewalk_width_m: ring around every block.
        persons_per_100m / cars_per_100m / cyclists_per_100m: moving agents per 100 m of
            their loops (sidewalk loops for persons, lanes for vehicles).
        parked_per_100m: parked cars (and some trucks) per 100 m of kerb.
        truck_fraction: share of vehicles that are trucks.
        trees_per_block: mean tree count in a building block (parks get more).
        sun_elevation_deg / sun_azimuth_deg: direction to the sun (azimuth from +x, ccw).
        shadows: cast shadows (one more ray per camera pixel); unlit surfaces get only sky
            light and no sun heating.
        route_actors: extra persons, a cyclist and cars placed just ahead of the platform's
            start so that the first seconds show every dynamic class.
    """

    SECTION: ClassVar[str] = "scene"
    blocks: tuple[int, int] = (3, 3)
    block_size_m: tuple[float, float] = (45.0, 70.0)
    road_width_m: float = 10.0
    sidewalk_width_m: float = 3.0
    persons_per_100m: float = 2.5
    cars_per_100m: float = 1.2
    cyclists_per_100m: float = 0.4
    parked_per_100m: float = 4.0
    truck_fraction: float = 0.15
    trees_per_block: float = 8.0
    sun_elevation_deg: float = 50.0
    sun_azimuth_deg: float = 150.0
    shadows: bool = True
    route_actors: bool = True

    def __post_init__(self) -> None:
        s = self.SECTION
        if not isinstance(self.blocks, tuple) or len(self.blocks) != 2:
            raise SimConfigError(f"{s}.blocks must be two integers, got {self.blocks!r}.")
        for i, v in enumerate(self.blocks):
            _int(f"{s}.blocks[{i}]", v, 1, 64)
        _vec(f"{s}.block_size_m", self.block_size_m, 2)
        lo, hi = self.block_size_m
        if not 20.0 <= lo <= hi <= 500.0:
            raise SimConfigError(
                f"{s}.block_size_m must be (min, max) with 20 <= min <= max <= 500, got "
                f"{self.block_size_m!r}."
            )
        _num(f"{s}.road_width_m", self.road_width_m, 6.0, 40.0)
        _num(f"{s}.sidewalk_width_m", self.sidewalk_width_m, 1.0, 10.0)
        for key in (
            "persons_per_100m",
            "cars_per_100m",
            "cyclists_per_100m",
            "parked_per_100m",
            "trees_per_block",
        ):
            _num(f"{s}.{key}", getattr(self, key), 0.0, 100.0)
        _num(f"{s}.truck_fraction", self.truck_fraction, 0.0, 1.0)
        _num(f"{s}.sun_elevation_deg", self.sun_elevation_deg, 1.0, 90.0)
        _num(f"{s}.sun_azimuth_deg", self.sun_azimuth_deg, -360.0, 360.0)
        _bool(f"{s}.shadows", self.shadows)
        _bool(f"{s}.route_actors", self.route_actors)


@dataclass(frozen=True, slots=True)
class GroundTruthConfig:
    """Ground truth outputs (never needed by the processing pipeline).

    Attributes:
        topics: publish per-point / per-pixel labels, 2-D boxes and the true trajectory on
            the ``/ground_truth/...`` topics.
        annotated_map: write the annotated voxel map (``OUT`` stem + ``.ply`` / ``.yaml``).
        voxel_size_m: its voxel size (the paper's 0.25 m).
        min_box_pixels: visible pixels an object needs for a 2-D box.
    """

    SECTION: ClassVar[str] = "ground_truth"
    topics: bool = True
    annotated_map: bool = True
    voxel_size_m: float = 0.25
    min_box_pixels: int = 12

    def __post_init__(self) -> None:
        s = self.SECTION
        _bool(f"{s}.topics", self.topics)
        _bool(f"{s}.annotated_map", self.annotated_map)
        _num(f"{s}.voxel_size_m", self.voxel_size_m, 0.01, 10.0)
        _int(f"{s}.min_box_pixels", self.min_box_pixels, 1)


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Everything :func:`~semfuse_cli.sim.simulate` needs; build it with :func:`preset_config`.

    Attributes:
        duration_s: flight length; every sensor message lies in ``[start, start + duration)``.
        seed: one integer decides the scene, the agents and every noise draw.
        format: log format of the output (``mcap``, ``bag``, ``ros2``).
        start_time_ns: stamp of the first message (ns since the epoch).
        threads: ray-casting threads (0 = all cores).
    """

    duration_s: float = 10.0
    seed: int = 0
    format: LogFormat = "mcap"
    start_time_ns: int = 1_623_240_000_000_000_000
    threads: int = 0
    scene: SceneConfig = field(default_factory=SceneConfig)
    platform: PlatformConfig = field(default_factory=PlatformConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    thermal: ThermalConfig = field(default_factory=ThermalConfig)
    odometry: OdometryConfig = field(default_factory=OdometryConfig)
    ground_truth: GroundTruthConfig = field(default_factory=GroundTruthConfig)

    def __post_init__(self) -> None:
        _num("duration_s", self.duration_s, 0.0, 3600.0, open_lo=True)
        _int("seed", self.seed, 0, 2**63 - 1)
        _choice("format", self.format, FORMATS)
        _int("start_time_ns", self.start_time_ns, 0)
        _int("threads", self.threads, 0, 1024)
        sections = {
            "scene": SceneConfig,
            "platform": PlatformConfig,
            "lidar": LidarConfig,
            "camera": CameraConfig,
            "thermal": ThermalConfig,
            "odometry": OdometryConfig,
            "ground_truth": GroundTruthConfig,
        }
        for name, cls in sections.items():
            if not isinstance(getattr(self, name), cls):
                raise SimConfigError(f"{name} must be a {cls.__name__}.")
        bx, by = self.scene.blocks
        (lx, ly), (ox, oy) = self.platform.loop_blocks, self.platform.route_origin_block
        if ox + lx > bx or oy + ly > by:
            raise SimConfigError(
                f"platform.route_origin_block {self.platform.route_origin_block} + "
                f"platform.loop_blocks {self.platform.loop_blocks} does not fit the "
                f"scene.blocks grid {self.scene.blocks}; enlarge the grid or move the loop."
            )
        names = {self.lidar.frame_id, self.camera.frame_id, self.thermal.frame_id}
        if len(names) != 3:
            raise SimConfigError(
                "lidar.frame_id, camera.frame_id and thermal.frame_id must differ."
            )

    @property
    def duration_ns(self) -> int:
        return round(self.duration_s * 1e9)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimConfig:
        """Build from a (YAML) mapping with optional sections; unknown keys are errors."""
        if not isinstance(data, Mapping):
            raise SimConfigError(f"the sim config must be a mapping, got {type(data).__name__}.")
        sections: dict[str, type[Any]] = {
            "scene": SceneConfig,
            "platform": PlatformConfig,
            "lidar": LidarConfig,
            "camera": CameraConfig,
            "thermal": ThermalConfig,
            "odometry": OdometryConfig,
            "ground_truth": GroundTruthConfig,
        }
        kwargs: dict[str, Any] = {}
        top = [f.name for f in fields(cls)]
        for key, value in data.items():
            if key not in top:
                raise SimConfigError(
                    f"{key} is not a known simulator setting; known: {', '.join(top)}."
                )
            kwargs[key] = _section(sections[key], value, key) if key in sections else value
        return cls(**kwargs)


def _tupled(value: Any) -> Any:
    """YAML lists become tuples (the records are hashable and frozen)."""
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    return value


def _section(cls: type[T], data: Any, key: str) -> T:
    if not isinstance(data, Mapping):
        raise SimConfigError(f"{key} must be a mapping, got {type(data).__name__}.")
    allowed = [f.name for f in fields(cast(Any, cls))]
    values: dict[str, Any] = {}
    for name, raw in data.items():
        if name not in allowed:
            raise SimConfigError(
                f"{key}.{name} is not a known setting; {key} accepts: {', '.join(allowed)}."
            )
        value = raw
        if name == "extrinsics":
            if not isinstance(raw, list | tuple):
                raise SimConfigError(f"{key}.extrinsics must be a list of edges.")
            value = tuple(_extrinsic(v, f"{key}.extrinsics[{i}]") for i, v in enumerate(raw))
        elif name == "intrinsics":
            value = _pinhole(raw, f"{key}.intrinsics")
        values[name] = _tupled(value)
    return cls(**values)


def _extrinsic(data: Any, key: str) -> Extrinsic:
    if isinstance(data, Extrinsic):
        return data
    if not isinstance(data, Mapping) or not {"parent", "child"} <= set(data):
        raise SimConfigError(f"{key} must be a mapping with parent, child, xyz, rpy_deg.")
    return Extrinsic(
        str(data["parent"]),
        str(data["child"]),
        _tupled(list(data.get("xyz", (0.0, 0.0, 0.0)))),
        _tupled(list(data.get("rpy_deg", (0.0, 0.0, 0.0)))),
    )


def _pinhole(data: Any, key: str) -> PinholeConfig:
    if isinstance(data, PinholeConfig):
        return data
    names = [f.name for f in fields(PinholeConfig)]
    if not isinstance(data, Mapping) or set(data) - set(names):
        raise SimConfigError(f"{key} must be a mapping with keys {', '.join(names)}.")
    try:
        return PinholeConfig(**{k: _tupled(v) for k, v in data.items()})
    except TypeError as err:
        raise SimConfigError(f"{key}: {err}.") from err


# --------------------------------------------------------------------------- presets


def _hdl64_lidar(columns: int) -> LidarConfig:
    return LidarConfig(
        model="HDL-64E",
        beam_altitudes_deg=hdl64_beams(),
        columns=columns,
        max_range_m=120.0,
        min_range_m=0.9,
        range_noise_m=0.02,
        topic="/velodyne_points",
        frame_id="velodyne",
        metadata_topic="",
        # KITTI: the Velodyne sits 1.73 m above the road, above the rear axle region.
        extrinsics=(Extrinsic("base_link", "velodyne", (0.27, 0.0, 1.73)),),
    )


def _car_camera(cam: CameraConfig) -> CameraConfig:
    return replace(
        cam,
        extrinsics=(
            Extrinsic("base_link", "camera_link", (1.1, 0.0, 1.65), (0.0, 5.0, 0.0)),
            cam.extrinsics[1],
        ),
    )


def _car_thermal(th: ThermalConfig) -> ThermalConfig:
    return replace(
        th,
        extrinsics=(
            Extrinsic("base_link", "thermal_link", (1.1, 0.1, 1.6), (0.0, 5.0, 0.0)),
            th.extrinsics[1],
        ),
    )


def preset_config(
    *,
    duration_s: float = 10.0,
    seed: int = 0,
    fmt: str = "mcap",
    lidar: str = "os0-128",
    columns: int = 1024,
    thermal: bool = True,
    camera: bool = True,
    ground_truth_topics: bool = True,
) -> SimConfig:
    """The config behind ``semfuse simulate``'s flags.

    ``lidar="os0-128"`` is the paper's UAV; ``lidar="hdl-64"`` puts a KITTI-like Velodyne
    HDL-64E (and the cameras, looking ahead) on a car driving the streets at 8 m/s — the
    ground-vehicle domain the LiDAR segmentation model is trained on.
    """
    _choice("lidar", lidar, LIDAR_PRESETS)
    _choice("format", fmt, FORMATS)
    _int("columns", columns)
    _choice("columns", columns, COLUMN_CHOICES)
    base = SimConfig()
    gt = replace(base.ground_truth, topics=ground_truth_topics)
    if lidar == "os0-128":
        return replace(
            base,
            duration_s=duration_s,
            seed=seed,
            format=cast(LogFormat, fmt),
            lidar=replace(base.lidar, columns=columns),
            camera=replace(base.camera, enabled=camera),
            thermal=replace(base.thermal, enabled=thermal),
            ground_truth=gt,
        )
    return replace(
        base,
        duration_s=duration_s,
        seed=seed,
        format=cast(LogFormat, fmt),
        platform=PlatformConfig(
            kind="car", height_m=0.0, speed_mps=8.0, wobble_deg=0.0, altitude_wave_m=0.0
        ),
        lidar=_hdl64_lidar(columns),
        camera=replace(_car_camera(base.camera), enabled=camera),
        thermal=replace(_car_thermal(base.thermal), enabled=thermal),
        ground_truth=gt,
    )
