"""The simulator's sensor rigs: which cameras sit where on which platform.

``default`` is the paper's UAV as the simulator always flew it (one D455 at 848 x 480,
45 deg down, the thermal camera, the OS0-128), or with ``lidar="hdl-64"`` a KITTI-like car.
``paper`` is the paper's full rig (Bultmann et al. 2021, Sec. III-A): two D455 stacked on
top of each other to double the vertical field of view, plus the thermal camera. ``surround``
is a car with six cameras around it at nuScenes-like yaws and a LiDAR on the roof (the
HDL-64E unless another is named).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal, get_args

from semfuse_cli.sim._checks import choice
from semfuse_cli.sim.errors import SimConfigError
from semfuse_cli.sim.mounts import (
    D455_COLOR_FULL_FOV,
    OPTICAL_RPY_DEG,
    SURROUND_COLOR,
    Extrinsic,
    optical_mount,
)
from semfuse_cli.sim.sensor_config import CameraConfig, LidarConfig, ThermalConfig, hdl64_beams
from semfuse_cli.sim.world_config import PlatformConfig

RigName = Literal["default", "paper", "surround"]
RIG_NAMES: tuple[RigName, ...] = get_args(RigName)
LidarPreset = Literal["os0-128", "hdl-64"]
LIDAR_PRESETS: tuple[LidarPreset, ...] = get_args(LidarPreset)

PAPER_PITCHES_DEG: dict[str, float] = {"cam_upper": 14.0, "cam_lower": 76.0}
"""Mounting pitches (deg below the horizon) of the paper rig's stacked D455s. Each sees
64.4 deg vertically (32.4 above, 32.0 below its axis at the centre column); 62 deg apart,
centred on the default camera's 45 deg, the views overlap by 2.4 deg (2.0 at the image
corners) and together span 126 deg, from 18 deg above the horizon to 18 deg past nadir."""

SURROUND_YAWS_DEG: dict[str, float] = {
    "cam_front": 0.0,
    "cam_front_left": 55.0,
    "cam_front_right": -55.0,
    "cam_back": 180.0,
    "cam_back_left": 110.0,
    "cam_back_right": -110.0,
}
"""nuScenes-like yaws (deg, counter-clockwise from the driving direction)."""

_SURROUND_XY: dict[str, tuple[float, float]] = {
    "cam_front": (1.70, 0.0),
    "cam_front_left": (1.52, 0.49),
    "cam_front_right": (1.52, -0.49),
    "cam_back": (0.03, 0.0),
    "cam_back_left": (1.04, 0.49),
    "cam_back_right": (1.04, -0.49),
}
SURROUND_CAMERA_HEIGHT_M = 1.80
SURROUND_LIDAR_XYZ = (0.94, 0.0, 1.86)  # os_sensor; the beams' origin is 36 mm above it


@dataclass(frozen=True, slots=True)
class RigParts:
    """The sensors and the platform of one rig."""

    platform: PlatformConfig
    lidar: LidarConfig
    cameras: tuple[CameraConfig, ...]
    thermal: ThermalConfig


def _car_platform() -> PlatformConfig:
    return PlatformConfig(
        kind="car", height_m=0.0, speed_mps=8.0, wobble_deg=0.0, altitude_wave_m=0.0
    )


def _hdl64_lidar(columns: int, xyz: tuple[float, float, float]) -> LidarConfig:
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
        extrinsics=(Extrinsic("base_link", "velodyne", xyz),),
    )


def _car_thermal() -> ThermalConfig:
    th = ThermalConfig()
    mount = Extrinsic("base_link", "thermal_link", (1.1, 0.1, 1.6), (0.0, 5.0, 0.0))
    return replace(th, extrinsics=(mount, th.extrinsics[1]))


def _default(lidar: str, columns: int) -> RigParts:
    if lidar == "os0-128":
        return RigParts(
            PlatformConfig(), LidarConfig(columns=columns), (CameraConfig(),), ThermalConfig()
        )
    # KITTI: the Velodyne sits 1.73 m above the road, above the rear axle region.
    camera = CameraConfig(
        extrinsics=(
            Extrinsic("base_link", "camera_link", (1.1, 0.0, 1.65), (0.0, 5.0, 0.0)),
            Extrinsic("camera_link", "camera_color_optical_frame", rpy_deg=OPTICAL_RPY_DEG),
        )
    )
    return RigParts(
        _car_platform(), _hdl64_lidar(columns, (0.27, 0.0, 1.73)), (camera,), _car_thermal()
    )


def paper_cameras() -> tuple[CameraConfig, ...]:
    """The two stacked D455s (90 x 65 deg colour FoV at 640 x 400), 5 cm apart."""
    heights = {"cam_upper": -0.07, "cam_lower": -0.12}
    return tuple(
        CameraConfig(
            name=name,
            intrinsics=D455_COLOR_FULL_FOV,
            extrinsics=optical_mount(name, (0.20, 0.0, heights[name]), (0.0, pitch, 0.0)),
        )
        for name, pitch in PAPER_PITCHES_DEG.items()
    )


def surround_cameras() -> tuple[CameraConfig, ...]:
    """Six level colour cameras (~70 x 43 deg, 640 x 360, 12 Hz as nuScenes'), no depth."""
    return tuple(
        CameraConfig(
            name=name,
            intrinsics=SURROUND_COLOR,
            rate_hz=12.0,
            depth=False,
            extrinsics=optical_mount(
                name, (*_SURROUND_XY[name], SURROUND_CAMERA_HEIGHT_M), (0.0, 0.0, yaw)
            ),
        )
        for name, yaw in SURROUND_YAWS_DEG.items()
    )


def _surround_lidar(lidar: str, columns: int) -> LidarConfig:
    if lidar == "hdl-64":
        x, y, z = SURROUND_LIDAR_XYZ
        return _hdl64_lidar(columns, (x, y, z + 0.036))
    base = LidarConfig(columns=columns)
    return replace(
        base,
        extrinsics=(Extrinsic("base_link", "os_sensor", SURROUND_LIDAR_XYZ), base.extrinsics[1]),
    )


RIG_LIDARS: dict[str, str] = {"default": "os0-128", "paper": "os0-128", "surround": "hdl-64"}
"""Each rig's LiDAR when none is named: the car's roof carries the KITTI-like HDL-64E,
whose +2 to -24 deg beams the level cameras see most of (the OS0-128's lower beams hit the
road next to the car, below every camera)."""


def rig_parts(rig: str, *, lidar: str | None = None, columns: int = 1024) -> RigParts:
    """The platform and sensors of ``rig`` with the LiDAR preset ``lidar`` (None: the
    rig's, :data:`RIG_LIDARS`).

    Raises:
        SimConfigError: an unknown rig or LiDAR, or ``paper`` with the car's HDL-64E.
    """
    choice("rig", rig, RIG_NAMES)
    lidar = RIG_LIDARS[rig] if lidar is None else lidar
    choice("lidar", lidar, LIDAR_PRESETS)
    if rig == "default":
        return _default(lidar, columns)
    if rig == "paper":
        if lidar != "os0-128":
            raise SimConfigError(
                "rig paper is the paper's UAV with its OS0-128; use lidar os0-128, or rig "
                "surround (or default) for a car with the HDL-64E."
            )
        return RigParts(
            PlatformConfig(), LidarConfig(columns=columns), paper_cameras(), ThermalConfig()
        )
    # nuScenes-like: no thermal camera unless asked for (it would look ahead, as the car's)
    thermal = replace(_car_thermal(), enabled=False)
    return RigParts(_car_platform(), _surround_lidar(lidar, columns), surround_cameras(), thermal)
