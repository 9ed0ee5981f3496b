"""Pinhole camera models from ``sensor_msgs/CameraInfo``: project and unproject, vectorized.

Pixel convention (OpenCV / ROS): the centre of the top-left pixel is ``(u, v) = (0, 0)``,
``u`` to the right, ``v`` down; the image covers ``[-0.5, W - 0.5) x [-0.5, H - 0.5)``.
Camera frames are optical frames (x right, y down, z forward).

Two calibrations are possible per ``CameraInfo``: the raw image (``K`` and ``D``), or the
rectified image (``P`` with ``R``, no distortion), chosen by ``rectified``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64
from semfuse_cli.frames import CameraInfo
from semfuse_cli.geometry.distortion import Distortion
from semfuse_cli.geometry.errors import CameraModelError


@dataclass(frozen=True, slots=True, eq=False)
class CameraModel:
    """Intrinsics, distortion and image size of one camera.

    Attributes:
        frame_id: the camera's optical frame.
        width, height: image size in pixels.
        k: ``(3, 3) float64`` intrinsic matrix (``fx, skew, cx; 0, fy, cy; 0, 0, 1``).
        distortion: the lens model (``none`` for rectified images).
        rotation: ``(3, 3) float64`` from the camera frame to the projection frame (``R`` of
            ``CameraInfo`` in rectified mode, identity otherwise).
        offset: ``(3,) float64`` projection-frame origin offset, ``K^-1 P[:, 3]`` (non-zero
            only for the second camera of a rectified stereo pair).
    """

    frame_id: str
    width: int
    height: int
    k: F64
    distortion: Distortion
    rotation: F64
    offset: F64

    @classmethod
    def from_camera_info(cls, info: CameraInfo, rectified: bool = False) -> CameraModel:
        """Camera model of a ``CameraInfo`` (raw ``K, D`` or rectified ``P, R``).

        Raises:
            CameraModelError: a zero focal length, a non-positive image size or an
                unsupported distortion model.
        """
        where = f"CameraInfo of {info.frame_id!r}"
        if info.width <= 0 or info.height <= 0:
            raise CameraModelError(
                f"{where} has image size {info.width}x{info.height}; a calibrated camera "
                "needs a positive width and height."
            )
        if rectified:
            p = np.asarray(info.p, dtype=np.float64).reshape(3, 4)
            k = p[:, :3].copy()
            rot = np.asarray(info.r, dtype=np.float64).reshape(3, 3)
            if not np.any(rot):  # some drivers leave R all zero for monocular cameras
                rot = np.eye(3)
            distortion = Distortion("none", np.zeros(0))
        else:
            k = np.asarray(info.k, dtype=np.float64).reshape(3, 3).copy()
            rot = np.eye(3)
            p = np.zeros((3, 4))
            try:
                distortion = Distortion.from_ros(info.distortion_model, info.d)
            except CameraModelError as err:
                raise CameraModelError(f"{where}: {err}") from err
        if not np.all(np.isfinite(k)) or k[0, 0] <= 0.0 or k[1, 1] <= 0.0:
            which = "P" if rectified else "K"
            raise CameraModelError(
                f"{where} has focal lengths fx={k[0, 0]}, fy={k[1, 1]} in {which}; the camera "
                "is not calibrated. Calibrate it or fix the CameraInfo topic."
            )
        offset = np.asarray(np.linalg.solve(k, p[:, 3]), dtype=np.float64)
        return cls(info.frame_id, int(info.width), int(info.height), k, distortion, rot, offset)

    # ------------------------------------------------------------------------- intrinsics
    @property
    def fx(self) -> float:
        return float(self.k[0, 0])

    @property
    def fy(self) -> float:
        return float(self.k[1, 1])

    @property
    def cx(self) -> float:
        return float(self.k[0, 2])

    @property
    def cy(self) -> float:
        return float(self.k[1, 2])

    def _to_projection_frame(self, points: F64) -> F64:
        if self.offset.any() or not np.array_equal(self.rotation, np.eye(3)):
            moved: F64 = np.einsum("ij,nj->ni", self.rotation, points) + self.offset
            return moved
        return points

    def _from_projection_frame(self, points: F64) -> F64:
        if np.array_equal(self.rotation, np.eye(3)):
            return points
        # R^T applied to row vectors; einsum avoids OpenBLAS threads on tall-skinny products.
        back: F64 = np.einsum("ji,nj->ni", self.rotation, points)
        return back

    # ------------------------------------------------------------------------ projection
    def project(self, points: ArrayLike) -> tuple[F64, F64]:
        """Pixels ``(N, 2) float64`` and depths ``(N,) float64`` of camera points ``(N, 3)``.

        Depth is ``z`` in the (projection) camera frame. Pixels of points with ``z <= 0``
        are NaN for the pinhole-family models; the visibility test decides what to keep.
        """
        p = self._to_projection_frame(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        xd, yd = self.distortion.distort(p)
        k = self.k
        uv = np.empty((p.shape[0], 2), dtype=np.float64)
        np.multiply(xd, k[0, 0], out=uv[:, 0])
        uv[:, 0] += k[0, 2]
        if k[0, 1] != 0.0:
            uv[:, 0] += k[0, 1] * yd
        np.multiply(yd, k[1, 1], out=uv[:, 1])
        uv[:, 1] += k[1, 2]
        return uv, p[:, 2].copy()

    def unproject(self, uv: ArrayLike) -> F64:
        """Unit viewing rays ``(N, 3)`` in the camera frame of pixels ``(N, 2)``.

        NaN rows where the lens model has no inverse at that pixel. For a rectified stereo
        camera with an origin offset the rays start at ``-R^T offset``, not the origin.
        """
        pix = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        k = self.k
        yd = (pix[:, 1] - k[1, 2]) / k[1, 1]
        xd = (pix[:, 0] - k[0, 2] - k[0, 1] * yd) / k[0, 0]
        rays = self.distortion.undistort(xd, yd)
        return self._from_projection_frame(rays)

    def unproject_depth(self, uv: ArrayLike, depth: ArrayLike) -> F64:
        """Camera-frame points ``(N, 3)`` of pixels ``(N, 2)`` with z-depths ``(N,)`` (metres).

        The inverse of :meth:`project`: ``project(unproject_depth(uv, z)) == (uv, z)``.
        """
        pix = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        z = np.asarray(depth, dtype=np.float64).ravel()
        k = self.k
        yd = (pix[:, 1] - k[1, 2]) / k[1, 1]
        xd = (pix[:, 0] - k[0, 2] - k[0, 1] * yd) / k[0, 0]
        rays = self.distortion.undistort(xd, yd)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(rays[:, 2] > 0.0, z / rays[:, 2], np.nan)
        return self._from_projection_frame(rays * scale[:, None] - self.offset)
