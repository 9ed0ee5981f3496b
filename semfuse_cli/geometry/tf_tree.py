"""TF tree: static and dynamic transforms between named frames, looked up by name.

Edges follow ROS: each ``Transform`` is ``T_parent_child`` and each frame has at most one
parent. Static edges are single matrices; a static edge published again with other values
(a recalibration, KITTI's per-drive ``Tr``) becomes a step function: each value applies
from its stamp on, the first also before it. Dynamic edges (``/tf``) become a
:class:`Trajectory` each, so a lookup at many stamps is one vectorized call. Extrinsics
from the config replace the log's edge between the same two frames (in either direction)
and any other parent of the override's child.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from semfuse_cli._arrays import F64, I64
from semfuse_cli.frames import PoseStamped, Transform
from semfuse_cli.geometry.config import TfConfig, TrajectoryConfig
from semfuse_cli.geometry.errors import FrameLookupError, GeometryError
from semfuse_cli.geometry.se3 import invert_transform, is_rigid
from semfuse_cli.geometry.trajectory import Trajectory


@dataclass(frozen=True, slots=True)
class _Edge:
    parent: str
    child: str
    static: F64 | None  # T_parent_child, or None for a dynamic edge
    dynamic: Trajectory | None
    source: str  # "log", "config" or "trajectory", for error messages
    steps: _Steps | None = None  # a static edge with several values over time


@dataclass(frozen=True, slots=True, eq=False)
class _Steps:
    """The values of a re-published static edge: ``matrices[i]`` from ``stamps[i]`` on."""

    stamps: I64  # (K,) increasing
    matrices: F64  # (K, 4, 4)

    def at(self, stamps: I64) -> F64:
        index = np.clip(np.searchsorted(self.stamps, stamps, side="right") - 1, 0, None)
        out: F64 = self.matrices[index]
        return out


@dataclass(frozen=True, slots=True)
class StaticChange:
    """A static edge the log published with different values: each from its stamp on."""

    parent: str
    child: str
    stamps_ns: tuple[int, ...]  # where each value starts (the first applies before too)


@dataclass(frozen=True, slots=True)
class _Step:
    edge: _Edge
    forward: bool  # True: multiply by T_parent_child (walking from child up to parent)


_StaticEdges = dict[tuple[str, str], list[tuple[int, F64]]]
_DynamicEdges = dict[tuple[str, str], list[PoseStamped]]


def _split_edges(transforms: Iterable[Transform]) -> tuple[_StaticEdges, _DynamicEdges]:
    """The log's TF messages per ``(parent, child)``: static ``(stamp, matrix)`` and dynamic
    poses, each checked to be rigid."""
    static: _StaticEdges = {}
    dynamic: _DynamicEdges = {}
    for tf in transforms:
        key = (tf.parent_frame_id, tf.child_frame_id)
        if not is_rigid(tf.transform):
            raise GeometryError(
                f"TF edge {key[0]} -> {key[1]} at {tf.stamp_ns} ns is not a finite rigid "
                "transform; fix the log's TF or override it in geometry.tf.extrinsics."
            )
        if tf.static:
            static.setdefault(key, []).append(
                (int(tf.stamp_ns), np.asarray(tf.transform, dtype=np.float64))
            )
        else:
            dynamic.setdefault(key, []).append(
                PoseStamped(tf.stamp_ns, key[0], key[1], tf.transform)
            )
    return static, dynamic


def _log_edges(
    static: _StaticEdges, dynamic: _DynamicEdges, trajectory_config: TrajectoryConfig | None
) -> tuple[list[_Edge], list[StaticChange]]:
    """The log's edges, and the static edges whose transform changes during the log."""
    edges: list[_Edge] = []
    changes: list[StaticChange] = []
    for key, values in static.items():
        if key in dynamic:
            raise GeometryError(
                f"TF edge {key[0]} -> {key[1]} is on both /tf_static and /tf; a frame pair "
                "must be either static or dynamic."
            )
        steps = _static_steps(values)
        if steps.stamps.size == 1:
            edges.append(_Edge(key[0], key[1], steps.matrices[0], None, "log"))
        else:
            edges.append(_Edge(key[0], key[1], None, None, "log", steps))
            changes.append(StaticChange(key[0], key[1], tuple(int(t) for t in steps.stamps)))
    for key, poses in dynamic.items():
        traj = Trajectory.from_poses(poses, trajectory_config)
        edges.append(_Edge(key[0], key[1], None, traj, "log"))
    return edges, changes


def _check_one_parent(edges: list[_Edge]) -> None:
    parents: dict[str, _Edge] = {}
    for edge in edges:
        if edge.child in parents:
            other = parents[edge.child]
            raise GeometryError(
                f"frame {edge.child!r} has two parents in TF, {other.parent!r} "
                f"({other.source}) and {edge.parent!r} ({edge.source}); a TF tree allows "
                "one. Override the right edge in geometry.tf.extrinsics."
            )
        parents[edge.child] = edge


class TfTree:
    """Transforms between named frames; build once per log (pass 1), then query.

    ``lookup(target, source)`` returns ``T_target_source`` so that
    ``p_target = T @ p_source``, as ``tf2``'s ``lookupTransform(target, source)``.
    """

    def __init__(
        self,
        transforms: Iterable[Transform] = (),
        *,
        trajectories: Iterable[Trajectory] = (),
        config: TfConfig | None = None,
        trajectory_config: TrajectoryConfig | None = None,
    ) -> None:
        """Build the tree.

        Args:
            transforms: TF edges from ``/tf_static`` and ``/tf`` in any order.
            trajectories: extra dynamic edges ``frame_id -> child_frame_id`` (e.g. odometry).
            config: extrinsic overrides.
            trajectory_config: interpolation of dynamic ``/tf`` edges.

        Raises:
            GeometryError: a frame with two parents, an edge both static and dynamic, or a
                non-rigid transform.
        """
        self.config = config or TfConfig()
        static, dynamic = _split_edges(transforms)
        edges, changes = _log_edges(static, dynamic, trajectory_config)
        for traj in trajectories:
            edges.append(_Edge(traj.frame_id, traj.child_frame_id, None, traj, "trajectory"))
        for ov in self.config.extrinsics:
            pair = {ov.parent, ov.child}
            edges = [e for e in edges if {e.parent, e.child} != pair and e.child != ov.child]
            edges.append(_Edge(ov.parent, ov.child, ov.matrix, None, "config"))
        overridden = {e.child for e in edges if e.source == "config"}
        self.static_changes: tuple[StaticChange, ...] = tuple(
            c for c in changes if c.child not in overridden
        )
        _check_one_parent(edges)
        self._adjacent: dict[str, list[_Step]] = {}
        for edge in edges:
            self._adjacent.setdefault(edge.child, []).append(_Step(edge, True))
            self._adjacent.setdefault(edge.parent, []).append(_Step(edge, False))
        self._paths: dict[tuple[str, str], tuple[_Step, ...]] = {}

    # ------------------------------------------------------------------------- queries
    @property
    def frames(self) -> tuple[str, ...]:
        """Every frame id in the tree, sorted."""
        return tuple(sorted(self._adjacent))

    def ancestors(self, frame_id: str) -> tuple[str, ...]:
        """``frame_id``, its parent, and so on up to the root of its tree (just
        ``(frame_id,)`` when TF does not know the frame)."""
        chain = [frame_id]
        while True:
            up = [s.edge.parent for s in self._adjacent.get(chain[-1], []) if s.forward]
            if not up or up[0] in chain:
                return tuple(chain)
            chain.append(up[0])

    def has_frame(self, frame_id: str) -> bool:
        return frame_id in self._adjacent

    def can_transform(self, target: str, source: str) -> bool:
        """True when both frames exist and are connected."""
        try:
            self._path(target, source)
        except FrameLookupError:
            return False
        return True

    def is_static(self, target: str, source: str) -> bool:
        """True when every edge between the two frames is static with one value (no stamp
        needed)."""
        return all(step.edge.static is not None for step in self._path(target, source))

    def lookup(self, target: str, source: str, stamp_ns: int | None = None) -> F64:
        """``T_target_source (4, 4)``; ``stamp_ns`` is required when the path is dynamic."""
        if stamp_ns is None:
            path = self._path(target, source)
            dynamic = [s.edge for s in path if s.edge.static is None]
            if dynamic:
                e = dynamic[0]
                if e.steps is not None:
                    raise FrameLookupError(
                        f"the TF edge {e.parent} -> {e.child} changes during the log (a "
                        f"re-published static transform); pass stamp_ns to look it up."
                    )
                raise FrameLookupError(
                    f"the TF path {source} -> {target} contains the dynamic edge "
                    f"{e.parent} -> {e.child}; pass stamp_ns to look it up at a time."
                )
            static: F64 = self._compose(path, np.zeros(1, dtype=np.int64))[0]
            return static
        at: F64 = self.lookup_many(target, source, np.array([stamp_ns]))[0]
        return at

    def lookup_many(self, target: str, source: str, stamps_ns: ArrayLike) -> F64:
        """``T_target_source (M, 4, 4)`` at ``(M,)`` integer stamps (dynamic edges interpolated).

        Raises:
            FrameLookupError: a frame is unknown or the two frames are not connected.
            ExtrapolationError, TrajectoryGapError: a dynamic edge does not cover a stamp.
        """
        stamps = np.atleast_1d(np.asarray(stamps_ns)).astype(np.int64)
        return self._compose(self._path(target, source), stamps)

    # ------------------------------------------------------------------------- helpers
    def _compose(self, path: tuple[_Step, ...], stamps: I64) -> F64:
        out = np.broadcast_to(np.eye(4), (stamps.size, 4, 4)).copy()
        # The path runs from source to target; each step left-multiplies.
        for step in path:
            edge = step.edge
            if edge.static is not None:
                mat: F64 = np.broadcast_to(edge.static, (stamps.size, 4, 4))
            elif edge.steps is not None:
                mat = edge.steps.at(stamps)
            else:
                assert edge.dynamic is not None
                mat = edge.dynamic.poses_at(stamps)
            out = (mat if step.forward else invert_transform(mat)) @ out
        return out

    def _path(self, target: str, source: str) -> tuple[_Step, ...]:
        if target == source:
            return ()  # a frame in itself: the identity, known to TF or not
        key = (target, source)
        cached = self._paths.get(key)
        if cached is not None:
            return cached
        for name in (target, source):
            if name not in self._adjacent:
                known = ", ".join(self.frames) or "none"
                raise FrameLookupError(
                    f"frame {name!r} is not in the TF tree (known frames: {known}). Check the "
                    "message's frame_id and the log's /tf_static, or add the transform in "
                    "geometry.tf.extrinsics."
                )
        # Breadth-first search; trees are tiny (tens of frames).
        previous: dict[str, _Step | None] = {source: None}
        queue = deque([source])
        while queue:
            frame = queue.popleft()
            if frame == target:
                break
            for step in self._adjacent[frame]:
                nxt = step.edge.parent if step.forward else step.edge.child
                if nxt not in previous:
                    previous[nxt] = step
                    queue.append(nxt)
        if target not in previous:
            reachable = ", ".join(sorted(previous))
            raise FrameLookupError(
                f"no TF path from {source!r} to {target!r}: {source!r} connects only to "
                f"{reachable}. Add the missing transform to the log's /tf_static or to "
                "geometry.tf.extrinsics."
            )
        steps: list[_Step] = []
        frame = target
        back = previous[frame]
        while back is not None:
            steps.append(back)
            frame = back.edge.child if back.forward else back.edge.parent
            back = previous[frame]
        path = tuple(reversed(steps))
        self._paths[key] = path
        return path


def _static_steps(values: list[tuple[int, F64]]) -> _Steps:
    """The distinct values of one static edge in stamp order (a value equal to the one
    before it is a re-publication, not a change; at one stamp the last published wins)."""
    ordered = sorted(enumerate(values), key=lambda item: (item[1][0], item[0]))
    stamps: list[int] = []
    matrices: list[F64] = []
    for _, (stamp, matrix) in ordered:
        if stamps and stamp == stamps[-1]:
            matrices[-1] = matrix
        elif not matrices or not np.array_equal(matrix, matrices[-1]):
            stamps.append(stamp)
            matrices.append(matrix)
    # A value repeated after a same-stamp replacement is no change either.
    keep = [0] + [
        i for i in range(1, len(matrices)) if not np.array_equal(matrices[i], matrices[i - 1])
    ]
    return _Steps(
        np.asarray([stamps[i] for i in keep], dtype=np.int64),
        np.stack([matrices[i] for i in keep]),
    )
