"""Where a sensor sits and what its lens is: static TF edges and pinhole intrinsics."""

from __future__ import annotations

from dataclasses import dataclass, replace

from semfuse_cli.sim._checks import integer, number, text, vector
from semfuse_cli.sim.errors import SimConfigError

Vec3 = tuple[float, float, float]

OPTICAL_RPY_DEG: Vec3 = (-90.0, 0.0, -90.0)
"""Rotation from a ROS body frame (x forward, y left, z up) to its optical frame."""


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
        text(f"{key}.parent", self.parent)
        text(f"{key}.child", self.child)
        if self.parent == self.child:
            raise SimConfigError(f"{key}: parent and child are both {self.parent!r}.")
        vector(f"{key}.xyz", self.xyz)
        vector(f"{key}.rpy_deg", self.rpy_deg)


def optical_mount(name: str, xyz: Vec3, rpy_deg: Vec3) -> tuple[Extrinsic, ...]:
    """The chain ``base_link -> {name}_link -> {name}_color_optical_frame`` of a camera
    whose body frame sits at ``xyz`` turned by ``rpy_deg`` (realsense2_camera's names)."""
    link = f"{name}_link"
    return (
        Extrinsic("base_link", link, xyz, rpy_deg),
        Extrinsic(link, f"{name}_color_optical_frame", (0.0, 0.0, 0.0), OPTICAL_RPY_DEG),
    )


def check_chain(key: str, chain: tuple[Extrinsic, ...], frame_id: str) -> None:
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
        integer(f"{key}.width", self.width, 8, 8192)
        integer(f"{key}.height", self.height, 8, 8192)
        number(f"{key}.fx", self.fx, 1.0)
        number(f"{key}.fy", self.fy, 1.0)
        number(f"{key}.cx", self.cx, 0.0, float(self.width))
        number(f"{key}.cy", self.cy, 0.0, float(self.height))
        vector(f"{key}.distortion", self.distortion, 5)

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


_D455_DISTORTION = (-0.0553, 0.0652, 0.00031, 0.00058, -0.0207)
# RealSense D455 colour imager at 848x480 (~90 x 59 deg), factory-style Brown-Conrady terms.
D455_COLOR = PinholeConfig(848, 480, 425.8, 425.3, 423.1, 241.6, _D455_DISTORTION)
# The same imager's full 16:10 frame (1280x800, ~90 x 65 deg: the D455's colour FoV),
# here at half resolution, 640x400: the paper rig's two stacked cameras.
D455_COLOR_FULL_FOV = PinholeConfig(640, 400, 321.2, 320.8, 319.2, 200.9, _D455_DISTORTION)
# FLIR ADK (Boson 640, 50 deg HFOV lens).
ADK_THERMAL = PinholeConfig(640, 512, 686.0, 686.0, 319.2, 257.1, (-0.105, 0.082, 0.0, 0.0, 0.0))
# A surround camera of a car (nuScenes-like ~70 deg HFOV), 640x360 (16:9), ~43 deg VFOV.
SURROUND_COLOR = PinholeConfig(640, 360, 457.0, 457.0, 319.5, 179.5)
