"""LiDAR-to-camera transform with platform motion (paper Eq. 1) and per-point deskewing.

The paper's chain for a scan at ``t_l`` and an image at ``t_c`` is

    T_cam_lidar = cam_T_base · base(t_c)_T_base(t_l) · base_T_lidar                (Eq. 1)

with ``base(t_c)_T_base(t_l) = inv(T_world_base(t_c)) · T_world_base(t_l)`` from the
continuous-time trajectory. Deskewing goes one step further: a point measured at
``t_l + dt_i`` gets its own chain with ``t_l + dt_i`` in place of ``t_l``, so every point
is moved by the motion between its own time and the camera's capture time. The trajectory
is evaluated once per distinct time (an OS0-128 has 1024 column times), not per point.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64, I64, Index
from semfuse_cli.frames import LidarScan
from semfuse_cli.geometry.se3 import invert_transform, transform_points
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import Trajectory


def unique_stamps(stamps_ns: I64) -> tuple[I64, Index]:
    """Distinct stamps ``(U,)`` and each input's index into them ``(N,)`` (like ``np.unique``).

    A stable argsort is fast on the nearly sorted per-column times of a spinning LiDAR.
    """
    t = np.asarray(stamps_ns, dtype=np.int64).ravel()
    if t.size == 0:
        return t.copy(), np.zeros(0, dtype=np.intp)
    order = np.argsort(t, kind="stable")
    ts = t[order]
    first = np.empty(t.size, dtype=bool)
    first[0] = True
    np.not_equal(ts[1:], ts[:-1], out=first[1:])
    inverse = np.empty(t.size, dtype=np.intp)
    inverse[order] = np.cumsum(first) - 1
    return ts[first], inverse


def apply_per_point(transforms: F64, index: Index, points: ArrayLike) -> F64:
    """Points ``(N, 3)`` moved by ``transforms[index[i]]`` (``(U, 4, 4)``), returned as float64.

    The per-point product runs in float32 (4x faster than float64 here): the transforms
    are relative (LiDAR to camera, translations of metres), so the rounding stays below
    1e-7 of the range, 10 um at 100 m.
    """
    p = np.asarray(points, dtype=np.float32)
    # The 12 entries of each rigid transform as rows, gathered per point: twelve (N,)
    # vectors and nine multiply-adds instead of an (N, 3, 4) gather and a batched product
    # (2.2x faster for an OS0 scan's 72k points and 1024 column times; same float32 sums).
    rows = np.ascontiguousarray(transforms[:, :3, :].reshape(-1, 12).T, dtype=np.float32)
    g = np.take(rows, index, axis=1)  # (12, N)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    out = np.empty((p.shape[0], 3), dtype=np.float32)
    for i in range(3):
        axis = g[4 * i] * x
        axis += g[4 * i + 1] * y
        axis += g[4 * i + 2] * z
        axis += g[4 * i + 3]
        out[:, i] = axis
    return out.astype(np.float64)


class MotionChain:
    """Paper Eq. 1 for one LiDAR and one camera on a moving base.

    The base frame is the trajectory's child frame (``T_world_base(t)`` from odometry); the
    mounting transforms come from the TF tree (static edges, or dynamic ones evaluated at the
    respective stamps, e.g. a gimbal).
    """

    def __init__(
        self, trajectory: Trajectory, tf: TfTree, lidar_frame: str, camera_frame: str
    ) -> None:
        """Resolve the TF paths now, so that a missing frame fails before any projection.

        Raises:
            FrameLookupError: the LiDAR or camera frame is not connected to the base frame.
        """
        self.trajectory = trajectory
        self.tf = tf
        self.base_frame = trajectory.child_frame_id
        self.lidar_frame = lidar_frame
        self.camera_frame = camera_frame
        self._lidar_static = tf.is_static(self.base_frame, lidar_frame)
        self._camera_static = tf.is_static(camera_frame, self.base_frame)

    def t_base_lidar(self, stamp_ns: int) -> F64:
        """``T_base_lidar (4, 4)`` (mount; at ``stamp_ns`` if the edge is dynamic)."""
        stamp = None if self._lidar_static else stamp_ns
        return self.tf.lookup(self.base_frame, self.lidar_frame, stamp)

    def t_cam_base(self, stamp_ns: int) -> F64:
        """``T_cam_base (4, 4)`` (mount; at ``stamp_ns`` if the edge is dynamic)."""
        stamp = None if self._camera_static else stamp_ns
        return self.tf.lookup(self.camera_frame, self.base_frame, stamp)

    def transform(self, lidar_ns: int, camera_ns: int) -> F64:
        """``T_cam_lidar (4, 4)`` for a scan at ``lidar_ns`` and an image at ``camera_ns``."""
        one: F64 = self.transforms(np.array([lidar_ns]), camera_ns, lidar_ns)[0]
        return one

    def transforms(self, lidar_ns: ArrayLike, camera_ns: int, mount_ns: int | None = None) -> F64:
        """``T_cam_lidar (M, 4, 4)``, one per LiDAR stamp ``(M,)`` against one camera stamp.

        ``mount_ns`` is the stamp for a dynamic LiDAR mount (default: the first stamp).

        Raises:
            ExtrapolationError, TrajectoryGapError: odometry does not cover a stamp.
        """
        t_l = np.atleast_1d(np.asarray(lidar_ns)).astype(np.int64)
        mount = int(t_l[0]) if mount_ns is None else mount_ns
        world_base_l = self.trajectory.poses_at(t_l)
        base_c_world = invert_transform(self.trajectory.pose_at(camera_ns))
        left = self.t_cam_base(camera_ns) @ base_c_world
        return left[None] @ world_base_l @ self.t_base_lidar(mount)[None]

    def points_in_camera(
        self,
        scan: LidarScan,
        camera_ns: int,
        *,
        deskew: bool = True,
        index: Index | None = None,
    ) -> F64:
        """Scan points in the camera frame at ``camera_ns``, ``(N, 3) float64``.

        Args:
            scan: the LiDAR scan (``xyz`` in ``lidar_frame``).
            camera_ns: the camera's capture time.
            deskew: use each point's ``time_offset_ns`` (when the scan has them); otherwise
                every point uses the scan stamp (Eq. 1 as in the paper).
            index: optional subset of point indices to transform (e.g. the valid ones); the
                result then has ``len(index)`` rows.
        """
        return self._moved(
            scan, lambda t: self.transforms(t, camera_ns, scan.stamp_ns), deskew, index
        )

    def points_in_world(
        self,
        scan: LidarScan,
        *,
        deskew: bool = True,
        index: Index | None = None,
    ) -> F64:
        """Scan points in the trajectory's world frame, ``(N, 3) float64``: each point moved
        with ``T_world_base`` at its own time (or the scan stamp without ``deskew``).

        The per-point product runs in float32 (:func:`apply_per_point`): world coordinates
        of a kilometre keep about 0.1 mm, far below a map voxel. Arguments as
        :meth:`points_in_camera`.
        """
        mount = self.t_base_lidar(scan.stamp_ns)[None]
        return self._moved(scan, lambda t: self.trajectory.poses_at(t) @ mount, deskew, index)

    def _moved(
        self,
        scan: LidarScan,
        transforms: Callable[[I64], F64],
        deskew: bool,
        index: Index | None,
    ) -> F64:
        """``xyz`` (or ``xyz[index]``) moved by ``transforms(stamps)`` ``(M, 4, 4)``, one
        per distinct point time (just the scan stamp without ``deskew`` or point times)."""
        xyz = scan.xyz if index is None else scan.xyz[index]
        offsets = scan.time_offset_ns
        if not deskew or offsets is None:
            return transform_points(transforms(np.array([scan.stamp_ns]))[0], xyz)
        if index is not None:
            offsets = offsets[index]
        stamps, inverse = unique_stamps(scan.stamp_ns + offsets.astype(np.int64))
        if stamps.size == 0:
            return np.zeros((0, 3), dtype=np.float64)
        return apply_per_point(transforms(stamps), inverse, xyz)

    def covers(self, scan: LidarScan, camera_ns: int) -> bool:
        """True when odometry covers the camera stamp and every point's time of ``scan``."""
        start = end = scan.stamp_ns
        if scan.time_offset_ns is not None and scan.time_offset_ns.size:
            start += int(scan.time_offset_ns.min())
            end += int(scan.time_offset_ns.max())
        traj = self.trajectory
        return traj.covers_interval(start, end) and bool(traj.covers(camera_ns)[0])
