"""Continuous-time trajectory ``T_world_base(t)`` from odometry poses.

Between two poses the position is interpolated linearly and the rotation by slerp
(``linear``), or both by cubic Hermite splines that match the odometry twist at the knots
(``hermite``): positions in ``R^3``, rotations as ``R0 * exp(r(s))`` with ``r`` a cubic in
the tangent space of the segment's first rotation. Both hit the knots exactly and keep
quaternions unit length. Every evaluation is vectorized over many stamps (one per LiDAR
column), so deskewing a scan costs one call.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64, I64, Bool, Index
from semfuse_cli.frames import PoseStamped
from semfuse_cli.geometry.config import TrajectoryConfig
from semfuse_cli.geometry.errors import ExtrapolationError, TrajectoryError, TrajectoryGapError
from semfuse_cli.geometry.quaternion import (
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_normalize,
    quat_to_matrix,
)
from semfuse_cli.geometry.se3 import (
    invert_transform,
    is_rigid,
    make_transform,
    so3_right_jacobian_inv,
    transform_to_quat,
)

_NS_PER_S = 1e9
# A static rig's trajectory spans +-2^62 - 1 ns (146 years each way): the knots' difference
# still fits int64.
_STATIC_SPAN_NS = 2**62 - 1


@dataclass(frozen=True, slots=True)
class TimeGap:
    """Two consecutive poses further apart than ``max_gap_ns``: no pose in between."""

    start_ns: int
    end_ns: int

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns


def _ms(ns: float) -> str:
    return f"{ns / 1e6:.3f} ms"


class Trajectory:
    """The pose of ``child_frame_id`` in ``frame_id`` at any stamp: ``T_world_base(t)``.

    Build it with :meth:`from_poses` from odometry (pass 1 of the pipeline). Stamps are
    ``int`` ns; poses come out as ``(4, 4)`` or ``(M, 4, 4) float64``.
    """

    def __init__(
        self,
        stamps_ns: ArrayLike,
        translations: ArrayLike,
        quaternions_xyzw: ArrayLike,
        *,
        frame_id: str = "",
        child_frame_id: str = "",
        linear_velocity: ArrayLike | None = None,
        angular_velocity: ArrayLike | None = None,
        config: TrajectoryConfig | None = None,
    ) -> None:
        """Knots sorted by time.

        Args:
            stamps_ns: ``(K,)`` strictly increasing integer stamps.
            translations: ``(K, 3)`` positions of the child frame in ``frame_id``.
            quaternions_xyzw: ``(K, 4)`` orientations (x, y, z, w); normalized here.
            linear_velocity: ``(K, 3)`` m/s in ``frame_id`` (world) or None.
            angular_velocity: ``(K, 3)`` rad/s in the child (body) frame or None.
            config: interpolation, extrapolation bound and gap threshold.
        """
        self.config = config or TrajectoryConfig()
        self.frame_id = frame_id
        self.child_frame_id = child_frame_id
        self._stamps = self._checked_stamps(stamps_ns)
        k = self._stamps.size
        self._trans = np.asarray(translations, dtype=np.float64).reshape(k, 3)
        quats = np.asarray(quaternions_xyzw, dtype=np.float64).reshape(k, 4)
        if not (np.all(np.isfinite(self._trans)) and np.all(np.isfinite(quats))):
            raise TrajectoryError(f"trajectory {self._name()} has non-finite poses.")
        try:
            quats = quat_normalize(quats)
        except ValueError as err:
            raise TrajectoryError(f"trajectory {self._name()}: {err}.") from err
        # Keep neighbours in the same hemisphere so that each segment takes the short arc.
        signs = np.cumprod(np.where(np.sum(quats[1:] * quats[:-1], axis=1) < 0.0, -1.0, 1.0))
        quats[1:] *= signs[:, None]
        self._quats = quats
        self._lin_vel = self._velocity(linear_velocity, "linear_velocity")
        self._ang_vel = self._velocity(angular_velocity, "angular_velocity")
        self._hermite = self._resolve_mode()
        gap_limit = self.config.max_gap_ns
        seg = np.diff(self._stamps)
        self._gap_segment = (seg > gap_limit) if gap_limit > 0 else np.zeros(k - 1, dtype=bool)
        # Start and end stamps of the gap segments, once: every synced frame asks
        # covers_interval.
        gaps = np.flatnonzero(self._gap_segment)
        self._gap_bounds = (self._stamps[gaps], self._stamps[gaps + 1])
        self._rotation_terms = self._segment_rotations()

    def _checked_stamps(self, stamps_ns: ArrayLike) -> I64:
        stamps = np.asarray(stamps_ns)
        if stamps.ndim != 1 or stamps.size == 0:
            raise TrajectoryError(
                f"a trajectory {self._name()} needs at least one pose; got stamps of shape "
                f"{stamps.shape}. Check that the log has odometry on the selected topic."
            )
        if not np.issubdtype(stamps.dtype, np.integer):
            raise TrajectoryError(f"trajectory stamps must be integer ns, got {stamps.dtype}.")
        out = stamps.astype(np.int64)
        if np.any(np.diff(out) <= 0):
            raise TrajectoryError(
                f"trajectory {self._name()} stamps must be strictly increasing; use "
                "Trajectory.from_poses, which sorts and removes duplicates."
            )
        return out

    def _segment_rotations(self) -> tuple[F64, ...]:
        """Per segment, the parts of the rotation interpolation that do not depend on the
        query time, computed once for all segments by the same expressions a query would
        evaluate (bit for bit the same results, ~half the work of a query): the rotation
        vector ``r1 = log(q0^-1 q1)`` and, with twist, the scaled body rates ``d0`` and
        ``d1 = J_r^-1(r1) dt w1`` (Hermite end tangents)."""
        if self._stamps.size < 2:
            return ()
        q0, q1 = self._quats[:-1], self._quats[1:]
        r1 = quat_log(quat_multiply(quat_conjugate(q0), q1))
        if not self._hermite:
            return (r1,)
        assert self._ang_vel is not None
        dt = ((self._stamps[1:] - self._stamps[:-1]).astype(np.float64) / _NS_PER_S)[:, None]
        d0 = dt * self._ang_vel[:-1]
        d1 = np.einsum("nij,nj->ni", so3_right_jacobian_inv(r1), dt * self._ang_vel[1:])
        return r1, d0, d1

    # ----------------------------------------------------------------- construction helpers
    @classmethod
    def from_poses(
        cls, poses: Iterable[PoseStamped], config: TrajectoryConfig | None = None
    ) -> Trajectory:
        """Trajectory of odometry messages (any order; exact duplicates are dropped).

        Twist (``nav_msgs/Odometry``: linear velocity in the child frame, angular velocity
        in the child frame) is kept when every pose has it, for ``hermite`` interpolation.

        Raises:
            TrajectoryError: no poses, mixed frame ids, non-rigid transforms, or two
                different poses with the same stamp.
        """
        items = sorted(poses, key=lambda p: p.stamp_ns)
        if not items:
            raise TrajectoryError(
                "no odometry poses to build a trajectory from; the log needs a "
                "nav_msgs/Odometry or PoseStamped topic, or select one in the config."
            )
        frame_id, child = _frame_pair(items)
        kept = _distinct_poses(items, f"{frame_id}->{child}")
        mats = np.stack([p.transform for p in kept])
        trans, quats = transform_to_quat(mats)
        has_twist = all(
            p.linear_velocity is not None and p.angular_velocity is not None for p in kept
        )
        lin = ang = None
        if has_twist:
            body_lin = np.stack([np.asarray(p.linear_velocity, np.float64) for p in kept])
            lin = np.einsum("kij,kj->ki", mats[:, :3, :3], body_lin)
            ang = np.stack([np.asarray(p.angular_velocity, np.float64) for p in kept])
        return cls(
            np.array([p.stamp_ns for p in kept], dtype=np.int64),
            trans,
            quats,
            frame_id=frame_id,
            child_frame_id=child,
            linear_velocity=lin,
            angular_velocity=ang,
            config=config,
        )

    @classmethod
    def constant(
        cls, pose: ArrayLike, *, frame_id: str, child_frame_id: str, stamp_ns: int = 0
    ) -> Trajectory:
        """A static rig: ``pose`` (``T_frame_child``) at every stamp, no gaps.

        Two knots far apart, with the same pose, cover every stamp of a log (until the
        year 2116) and interpolate to ``pose`` exactly; ``stamp_ns`` is kept for nothing
        but the record of where the pose came from.
        """
        matrix = np.asarray(pose, dtype=np.float64).reshape(4, 4)
        if not is_rigid(matrix):
            raise TrajectoryError(
                f"the static pose {frame_id or '?'}->{child_frame_id or '?'} at {stamp_ns} ns "
                "is not a finite rigid transform."
            )
        trans, quats = transform_to_quat(matrix[None])
        return cls(
            np.array([-_STATIC_SPAN_NS, _STATIC_SPAN_NS], dtype=np.int64),
            np.repeat(trans, 2, axis=0),
            np.repeat(quats, 2, axis=0),
            frame_id=frame_id,
            child_frame_id=child_frame_id,
            config=TrajectoryConfig(interpolation="linear", max_gap_ns=0),
        )

    def _name(self) -> str:
        return f"{self.frame_id or '?'}->{self.child_frame_id or '?'}"

    def _velocity(self, value: ArrayLike | None, name: str) -> F64 | None:
        if value is None:
            return None
        out = np.asarray(value, dtype=np.float64)
        if out.shape != (self._stamps.size, 3) or not np.all(np.isfinite(out)):
            raise TrajectoryError(
                f"trajectory {self._name()}: {name} must be finite with shape "
                f"({self._stamps.size}, 3), got {out.shape}."
            )
        return out

    def _resolve_mode(self) -> bool:
        has_twist = self._lin_vel is not None and self._ang_vel is not None
        mode = self.config.interpolation
        if mode == "hermite" and not has_twist:
            raise TrajectoryError(
                f"geometry.trajectory.interpolation is 'hermite' but the odometry "
                f"{self._name()} has no twist; use 'linear' or 'auto'."
            )
        return mode == "hermite" or (mode == "auto" and has_twist)

    # ----------------------------------------------------------------------- properties
    @property
    def stamps_ns(self) -> I64:
        """``(K,) int64`` knot stamps (a read-only view)."""
        view = self._stamps.view()
        view.flags.writeable = False
        return view

    @property
    def start_ns(self) -> int:
        return int(self._stamps[0])

    @property
    def end_ns(self) -> int:
        return int(self._stamps[-1])

    @property
    def interpolation(self) -> str:
        """``hermite`` or ``linear``: the scheme actually in use."""
        return "hermite" if self._hermite else "linear"

    def __len__(self) -> int:
        return int(self._stamps.size)

    def gaps(self) -> tuple[TimeGap, ...]:
        """Every pair of consecutive poses further apart than ``max_gap_ns``."""
        idx = np.flatnonzero(self._gap_segment)
        return tuple(TimeGap(int(self._stamps[i]), int(self._stamps[i + 1])) for i in idx)

    # ----------------------------------------------------------------------- evaluation
    def covers(self, stamps_ns: ArrayLike) -> Bool:
        """``(M,) bool``: True where :meth:`poses_at` would succeed for that stamp."""
        t = _as_stamps(stamps_ns)
        lo = self.start_ns - self.config.max_extrapolation_ns
        hi = self.end_ns + self.config.max_extrapolation_ns
        ok = (t >= lo) & (t <= hi)
        return ok & ~self._in_gap(t)

    def covers_interval(self, start_ns: int, end_ns: int) -> bool:
        """True when every stamp in ``[start_ns, end_ns]`` can be evaluated (no gap inside)."""
        if not np.all(self.covers(np.array([start_ns, end_ns], dtype=np.int64))):
            return False
        a, b = self._gap_bounds
        return not bool(np.any((a < end_ns) & (b > start_ns)))

    def pose_at(self, stamp_ns: int) -> F64:
        """``T_world_base (4, 4)`` at one stamp (see :meth:`poses_at`)."""
        pose: F64 = self.poses_at(np.array([stamp_ns], dtype=np.int64))[0]
        return pose

    def poses_at(self, stamps_ns: ArrayLike) -> F64:
        """``T_world_base (M, 4, 4)`` at every stamp of ``(M,)`` integer ns.

        Raises:
            ExtrapolationError: a stamp is outside the range plus ``max_extrapolation_ns``.
            TrajectoryGapError: a stamp falls strictly inside a gap.
        """
        trans, quats = self.interpolate(stamps_ns)
        return make_transform(quat_to_matrix(quats), trans)

    def relative(self, target_ns: int, source_ns: ArrayLike) -> F64:
        """``T_base(target)_base(source)`` ``(M, 4, 4)``: base motion from each source stamp.

        This is the middle factor of the paper's Eq. 1, ``base(t_c)_T_base(t_l)``.
        """
        source = _as_stamps(source_ns)
        poses = self.poses_at(np.concatenate([[target_ns], source]))
        return invert_transform(poses[0])[None] @ poses[1:]

    def interpolate(self, stamps_ns: ArrayLike) -> tuple[F64, F64]:
        """Translations ``(M, 3)`` and unit quaternions ``(M, 4)`` (xyzw) at the stamps."""
        t = _as_stamps(stamps_ns)
        self._check_range(t)
        k = self._stamps.size
        if k == 1:
            return self._extrapolate(t, np.zeros(t.shape, dtype=np.intp))
        # Segment i covers [stamps[i], stamps[i+1]]; queries outside use the end segments.
        seg = np.clip(np.searchsorted(self._stamps, t, side="right") - 1, 0, k - 2)
        t0 = self._stamps[seg]
        dt_ns = (self._stamps[seg + 1] - t0).astype(np.float64)
        s = (t - t0).astype(np.float64) / dt_ns
        if self._hermite:
            trans, quats = self._hermite_eval(seg, s, dt_ns / _NS_PER_S)
            outside = (t < self._stamps[0]) | (t > self._stamps[-1])
            if np.any(outside):
                end = np.where(t < self._stamps[0], 0, k - 1)
                e_trans, e_quats = self._extrapolate(t[outside], end[outside])
                trans[outside], quats[outside] = e_trans, e_quats
        else:
            p0, p1 = self._trans[seg], self._trans[seg + 1]
            trans = p0 + s[:, None] * (p1 - p0)
            delta = self._rotation_terms[0][seg]
            quats = quat_normalize(quat_multiply(self._quats[seg], quat_exp(s[:, None] * delta)))
        # Stamps on a knot return the knot itself, bit for bit.
        knot = np.searchsorted(self._stamps, t)
        knot_c = np.minimum(knot, k - 1)
        exact = self._stamps[knot_c] == t
        trans[exact] = self._trans[knot_c[exact]]
        quats[exact] = self._quats[knot_c[exact]]
        return trans, quats

    # -------------------------------------------------------------------------- helpers
    def _in_gap(self, t: I64) -> Bool:
        if self._stamps.size < 2 or self._gap_bounds[0].size == 0:
            return np.zeros(t.shape, dtype=bool)
        seg = np.searchsorted(self._stamps, t, side="right") - 1
        inside = (seg >= 0) & (seg < self._stamps.size - 1)
        seg_c = np.clip(seg, 0, self._stamps.size - 2)
        strictly = inside & (t > self._stamps[seg_c])
        return strictly & self._gap_segment[seg_c]

    def _check_range(self, t: I64) -> None:
        limit = self.config.max_extrapolation_ns
        before = t < self.start_ns - limit
        after = t > self.end_ns + limit
        if np.any(before | after):
            bad = int(t[before | after][0])
            side = "before the first" if bad < self.start_ns else "after the last"
            ref = self.start_ns if bad < self.start_ns else self.end_ns
            raise ExtrapolationError(
                f"pose of {self._name()} requested at {bad} ns, {_ms(abs(bad - ref))} {side} "
                f"odometry pose ({int(np.count_nonzero(before | after))} of {t.size} stamps "
                f"outside); the trajectory covers [{self.start_ns}, {self.end_ns}] ns with "
                f"{len(self)} poses and may extrapolate {_ms(limit)}. Check the odometry "
                "topic and the sensor time offsets, or raise "
                "geometry.trajectory.max_extrapolation_ns."
            )
        in_gap = self._in_gap(t)
        if np.any(in_gap):
            bad = int(t[in_gap][0])
            seg = int(np.searchsorted(self._stamps, bad, side="right") - 1)
            a, b = int(self._stamps[seg]), int(self._stamps[seg + 1])
            raise TrajectoryGapError(
                f"pose of {self._name()} requested at {bad} ns, inside a {_ms(b - a)} gap "
                f"between odometry poses at {a} and {b} ns (gaps longer than "
                f"{_ms(self.config.max_gap_ns)} are not bridged). The odometry dropped out "
                "there; raise geometry.trajectory.max_gap_ns to interpolate across it."
            )

    def _extrapolate(self, t: I64, end: Index) -> tuple[F64, F64]:
        """Constant-velocity motion from knot ``end``: twist if known, else its segment."""
        dt = (t - self._stamps[end]).astype(np.float64) / _NS_PER_S
        k = self._stamps.size
        if self._lin_vel is not None and self._ang_vel is not None:
            lin, ang = self._lin_vel[end], self._ang_vel[end]
        elif k >= 2:
            a = np.where(end == 0, 0, k - 2)
            span = (self._stamps[a + 1] - self._stamps[a]).astype(np.float64) / _NS_PER_S
            lin = (self._trans[a + 1] - self._trans[a]) / span[:, None]
            ang = self._rotation_terms[0][a] / span[:, None]  # the end segment's log(q0^-1 q1)
        else:  # one pose and no twist: hold it
            lin = np.zeros((t.size, 3))
            ang = np.zeros((t.size, 3))
        trans = self._trans[end] + dt[:, None] * lin
        quats = quat_multiply(self._quats[end], quat_exp(dt[:, None] * ang))
        return trans, quat_normalize(quats)

    def _hermite_eval(self, seg: Index, s: F64, span_s: F64) -> tuple[F64, F64]:
        assert self._lin_vel is not None and self._ang_vel is not None
        s2, s3 = s * s, s * s * s
        h00 = 2 * s3 - 3 * s2 + 1
        h10 = s3 - 2 * s2 + s
        h01 = -2 * s3 + 3 * s2
        h11 = s3 - s2
        dt = span_s[:, None]
        p0, p1 = self._trans[seg], self._trans[seg + 1]
        v0, v1 = self._lin_vel[seg], self._lin_vel[seg + 1]
        trans = (
            h00[:, None] * p0 + h10[:, None] * dt * v0 + h01[:, None] * p1 + h11[:, None] * dt * v1
        )
        # Rotation as R0 exp(r(s)): r(0) = 0, r(1) = log(R0^T R1), r' from the body rates
        # (the per-segment terms precomputed, see _segment_rotations).
        q0 = self._quats[seg]
        r1_all, d0_all, d1_all = self._rotation_terms
        r1, d0, d1 = r1_all[seg], d0_all[seg], d1_all[seg]
        r = h10[:, None] * d0 + h01[:, None] * r1 + h11[:, None] * d1
        return trans, quat_normalize(quat_multiply(q0, quat_exp(r)))


def _as_stamps(stamps_ns: ArrayLike) -> I64:
    t = np.atleast_1d(np.asarray(stamps_ns))
    if t.ndim != 1:
        raise TrajectoryError(f"stamps must be a 1-D array of int ns, got shape {t.shape}.")
    if t.size and not np.issubdtype(t.dtype, np.integer):
        raise TrajectoryError(
            f"stamps must be integer nanoseconds, got dtype {t.dtype}; convert seconds with "
            "int(round(seconds * 1e9))."
        )
    return t.astype(np.int64, copy=False)


def _frame_pair(items: list[PoseStamped]) -> tuple[str, str]:
    """The one ``(frame_id, child_frame_id)`` of rigid odometry poses."""
    frames = {(p.frame_id, p.child_frame_id) for p in items}
    if len(frames) > 1:
        listed = ", ".join(f"{a}->{b}" for a, b in sorted(frames))
        raise TrajectoryError(
            f"odometry poses mix several frame pairs ({listed}); a trajectory needs one. "
            "Select a single odometry topic."
        )
    frame_id, child = next(iter(frames))
    # One vectorized check of all poses; the culprit is looked for only when it fails.
    if not is_rigid(np.stack([p.transform for p in items])):
        bad = next(p for p in items if not is_rigid(p.transform))
        raise TrajectoryError(
            f"odometry pose at {bad.stamp_ns} ns ({frame_id}->{child}) is not a "
            "finite rigid transform."
        )
    return frame_id, child


def _distinct_poses(items: list[PoseStamped], pair: str) -> list[PoseStamped]:
    """Time-sorted poses without exact repeats; two different poses at one stamp fail."""
    kept: list[PoseStamped] = []
    for pose in items:
        if kept and kept[-1].stamp_ns == pose.stamp_ns:
            if np.allclose(kept[-1].transform, pose.transform, atol=1e-9):
                continue
            raise TrajectoryError(
                f"two different odometry poses share the stamp {pose.stamp_ns} ns "
                f"({pair}); the odometry topic is ambiguous."
            )
        kept.append(pose)
    return kept
