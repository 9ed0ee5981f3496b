"""Pinhole cameras with ``plumb_bob`` distortion, rendered by casting one ray per pixel.

Each pixel's ray is the undistorted direction of its centre (pixel centres at integer
coordinates, as in ``CameraInfo``), so the rendered image carries exactly the distortion its
``CameraInfo`` states: projecting a world point with ``K`` and ``D`` (``cv2.projectPoints``)
lands on the pixel that sees it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from semfuse_cli._arrays import F32, F64, I32, Bool, Index
from semfuse_cli.frames import CameraInfo
from semfuse_cli.sim._linalg import rotate
from semfuse_cli.sim.mounts import PinholeConfig
from semfuse_cli.sim.raycast import Hits, SceneCaster

_BLOCK = 8  # pixels per side of the blocks used to cull rays against moving agents


@dataclass(frozen=True, slots=True, eq=False)
class CameraModel:
    """Per-pixel rays of a camera.

    Attributes:
        intrinsics: the lens.
        rays: ``(H * W, 3) float32`` unit ray directions in the optical frame, row-major.
        z: ``(H * W,) float32`` their ``z`` component: depth = distance along the ray * z.
        block_dirs: ``(B, 3) float64`` mean ray of each 8 x 8 pixel block (unit).
        block_angle: ``(B,) float64`` largest angle between that and a ray of the block.
        block_of_pixel: ``(H * W,) int32`` block of each pixel.
        fov_angle: largest angle between the optical axis and a pixel's ray.
    """

    intrinsics: PinholeConfig
    rays: F32
    z: F32
    block_dirs: F64
    block_angle: F64
    block_of_pixel: I32
    fov_angle: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.intrinsics.height, self.intrinsics.width

    def k(self) -> F64:
        i = self.intrinsics
        return np.array([[i.fx, 0.0, i.cx], [0.0, i.fy, i.cy], [0.0, 0.0, 1.0]])

    def camera_info(self, stamp_ns: int, frame_id: str) -> CameraInfo:
        """The ``CameraInfo`` record (``P = [K | 0]``, ``R = I``, plumb_bob)."""
        k = self.k()
        return CameraInfo(
            stamp_ns=stamp_ns,
            frame_id=frame_id,
            width=self.intrinsics.width,
            height=self.intrinsics.height,
            distortion_model="plumb_bob",
            k=k,
            d=np.asarray(self.intrinsics.distortion, np.float64),
            r=np.eye(3),
            p=np.hstack([k, np.zeros((3, 1))]),
        )


def camera_model(intrinsics: PinholeConfig) -> CameraModel:
    """Undistort every pixel centre (iteratively, to 1e-9) into a unit ray."""
    h, w = intrinsics.height, intrinsics.width
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pix = np.stack([u.ravel(), v.ravel()], -1).reshape(-1, 1, 2)
    k = np.array(
        [[intrinsics.fx, 0, intrinsics.cx], [0, intrinsics.fy, intrinsics.cy], [0, 0, 1]],
        np.float64,
    )
    d = np.asarray(intrinsics.distortion, np.float64)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    norm = cv2.undistortPoints(pix, k, d, criteria=criteria).reshape(-1, 2)
    rays = np.concatenate([norm, np.ones((norm.shape[0], 1))], 1)
    rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    block = (np.arange(h)[:, None] // _BLOCK) * (-(-w // _BLOCK)) + np.arange(w)[None, :] // _BLOCK
    block = block.ravel().astype(np.int32)
    nb = int(block.max()) + 1
    sums = np.stack([np.bincount(block, weights=rays[:, i], minlength=nb) for i in range(3)], 1)
    dirs = sums / np.linalg.norm(sums, axis=1, keepdims=True)
    cos = np.clip(np.einsum("ij,ij->i", rays, dirs[block]), -1.0, 1.0)
    angle = np.zeros(nb)
    np.maximum.at(angle, block, np.arccos(cos))
    return CameraModel(
        intrinsics,
        rays.astype(np.float32),
        rays[:, 2].astype(np.float32),
        dirs,
        angle + 1e-4,
        block,
        float(np.arccos(rays[:, 2].min())) + 1e-4,
    )


@dataclass(frozen=True, slots=True, eq=False)
class View:
    """One rendered camera frame before any sensor model.

    Attributes:
        hits: per-pixel hits (row-major ``H * W``).
        directions: ``(H * W, 3) float32`` world ray directions.
        points: ``(H * W, 3) float32`` world hit points (origin for misses).
        t_s: time of the exposure, seconds after the start.
        pose: ``(4, 4)`` ``T_map_cam`` of the exposure.
    """

    hits: Hits
    directions: F32
    points: F32
    t_s: float
    pose: F64


def render(
    model: CameraModel,
    caster: SceneCaster,
    t_map_cam: F64,
    t_s: float,
    *,
    near_agents: Bool | None = None,
    agents: Bool | None = None,
) -> View:
    """Cast every pixel's ray from the camera pose ``T_map_cam (4, 4)``; ``near_agents``
    and ``agents`` cull the agents' cast (see :mod:`semfuse_cli.sim.culling`)."""
    return render_many((model,), caster, (t_map_cam,), t_s, near_agents=near_agents, agents=agents)


def pixel_bounds(models: Sequence[CameraModel]) -> Index:
    """``(len(models) + 1,)``: where each camera's pixels start and end in a
    :func:`render_many` view."""
    return np.cumsum([0, *(m.rays.shape[0] for m in models)])


def render_many(
    models: Sequence[CameraModel],
    caster: SceneCaster,
    poses: Sequence[F64],
    t_s: float,
    *,
    near_agents: Bool | None = None,
    agents: Bool | None = None,
) -> View:
    """Render cameras exposed at the same instant in one cast, their pixels one camera after
    the other (:func:`split_view` parts them): the agents' scene is built once for all and
    Embree gets one large batch. ``near_agents`` covers all their pixels, ``agents`` is the
    union of what they may see; the view's ``pose`` is the first camera's."""
    bounds = pixel_bounds(models)
    rays = np.empty((int(bounds[-1]), 6), np.float32)
    for model, pose, lo, hi in zip(models, poses, bounds[:-1], bounds[1:], strict=True):
        rays[lo:hi, :3] = pose[:3, 3].astype(np.float32)
        rays[lo:hi, 3:] = rotate(model.rays, pose[:3, :3].astype(np.float32))
    hits = caster.cast_rays(rays, t_s, near_agents, agents)
    finite = np.where(hits.hit, hits.distance, np.float32(0.0))
    points = np.multiply(rays[:, 3:], finite[:, None])
    points += rays[:, :3]
    return View(hits=hits, directions=rays[:, 3:], points=points, t_s=t_s, pose=poses[0])


def split_view(view: View, models: Sequence[CameraModel], poses: Sequence[F64]) -> list[View]:
    """The per-camera views of a :func:`render_many` view (slices, no copies)."""
    if len(models) == 1:
        return [view]
    bounds = pixel_bounds(models)
    h = view.hits
    return [
        View(
            hits=Hits(h.distance[lo:hi], h.triangle[lo:hi], h.normal[lo:hi]),
            directions=view.directions[lo:hi],
            points=view.points[lo:hi],
            t_s=view.t_s,
            pose=pose,
        )
        for pose, lo, hi in zip(poses, bounds[:-1], bounds[1:], strict=True)
    ]
