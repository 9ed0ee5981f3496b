"""The platform as a log by others describes it: its base frame, a static rig, its clocks.

* An odometry ``child_frame_id`` that is empty or unknown to TF is taken as the root of
  the LiDAR frame's TF tree (:func:`resolve_base_frame`).
* No odometry, or a single pose, is a static rig: a constant trajectory, so fusion and the
  map still run (in the odometry frame, or in the LiDAR's TF root without odometry).
* Header stamps far from the log times, or far from the odometry's, are reported
  (:func:`clock_notes`); semfuse uses the header stamps.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from semfuse_cli.frames import PoseStamped, Transform
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.geometry.tf_tree import TfTree
from semfuse_cli.geometry.trajectory import Trajectory
from semfuse_cli.logs.inspect import HeaderSample
from semfuse_cli.pipeline.topics import TopicSelection


def resolve_base_frame(
    tf: TfTree, child: str, world: str, sensor_frame: str | None
) -> tuple[str, str | None]:
    """The base frame of the odometry, and why when it is not its ``child_frame_id``.

    An empty ``child_frame_id`` (``PoseStamped`` has none; some drivers leave Odometry's
    empty) or one TF does not know is taken as the root of the sensor frame's TF tree: the
    frame the rig hangs from (the sensor frame itself when TF does not know it either).
    Where the odometry's own frame lies on that path, the frame just below it.
    """
    if not sensor_frame or (child and (tf.has_frame(child) or child == sensor_frame)):
        return child, None
    chain = tf.ancestors(sensor_frame)
    base = chain[chain.index(world) - 1] if world in chain[1:] else chain[-1]
    what = "empty" if not child else f"{child!r}, a frame TF does not know"
    where = (
        f"the LiDAR/camera frame {sensor_frame!r} itself (TF does not know it)"
        if base == sensor_frame
        else f"the root of the TF tree of {sensor_frame!r}"
    )
    return base, f"its child_frame_id is {what}; taken as {base!r}, {where}"


def platform_trajectory(
    poses: list[PoseStamped],
    transforms: list[Transform],
    selection: TopicSelection,
    *,
    sensor_frame: str | None,
    config: GeometryConfig,
    notes: list[str],
) -> tuple[Trajectory | None, str | None, bool]:
    """The trajectory, why it is constant (or None), and whether it has no world frame of
    its own (a static rig without odometry)."""
    rig = TfTree(transforms, config=config.tf, trajectory_config=config.trajectory)
    odometry = selection.odometry
    if poses:
        world = poses[0].frame_id.lstrip("/") or "odom"
        child = poses[0].child_frame_id.lstrip("/")
        base, why = resolve_base_frame(rig, child, world, sensor_frame)
        if why is not None:
            notes.append(f"odometry {odometry}: {why} (docs/geometry.md)")
        if world == base:
            world = f"{base}_odom"  # the odometry's frame must differ from the base
        poses = [dataclasses.replace(p, frame_id=world, child_frame_id=base) for p in poses]
        if len(poses) >= 2:
            return Trajectory.from_poses(poses, config.trajectory), None, False
        notes.append(
            f"odometry {odometry}: a single pose, a static rig: fusion runs with that pose "
            f"for every frame, the map is built in {world!r}"
        )
        return (
            Trajectory.constant(poses[0].transform, frame_id=world, child_frame_id=base),
            "single pose",
            False,
        )
    if sensor_frame is None:
        return None, None, False
    base = rig.ancestors(sensor_frame)[-1]
    choice = next((c for c in selection.choices if c.key == "odometry"), None)
    why = f"{odometry} has no pose" if odometry is not None or choice is None else choice.reason
    notes.append(
        f"no odometry ({why}): a static rig: fusion runs, the clouds and the map are in "
        f"{base!r} (the LiDAR/camera frame's TF root)"
    )
    return Trajectory.constant(np.eye(4), frame_id=base, child_frame_id=base), "no odometry", True


#: Header stamps further than this from the log times (or from each other's) are noted.
CLOCK_NOTE_NS = 1_000_000_000


def duration(ns: int) -> str:
    """``|ns|`` in days, hours or seconds, for notes."""
    s = abs(ns) * 1e-9
    if s >= 86_400:
        return f"{s / 86_400:.1f} days"
    if s >= 3_600:
        return f"{s / 3_600:.1f} h"
    return f"{s:.1f} s"


def clock_notes(headers: Mapping[str, HeaderSample], selection: TopicSelection) -> list[str]:
    """Notes on header stamps far from the log times, and on sensors whose header clocks
    disagree with the odometry's (then their frames cannot be matched to poses)."""
    notes = [
        f"{topic}: header stamps are {duration(h.offset_ns)} "
        f"{'after' if h.offset_ns > 0 else 'before'} the log times; semfuse uses the header "
        "stamps"
        for topic, h in headers.items()
        if abs(h.offset_ns) > CLOCK_NOTE_NS
    ]
    odometry = headers.get(selection.odometry) if selection.odometry else None
    if odometry is not None:
        for key in ("lidar", "rgb", "thermal"):
            topic = getattr(selection, key)
            h = headers.get(topic) if topic else None
            if h is not None and abs(h.offset_ns - odometry.offset_ns) > CLOCK_NOTE_NS:
                gap = h.offset_ns - odometry.offset_ns
                notes.append(
                    f"{topic}: its header clock is {duration(gap)} "
                    f"{'ahead of' if gap > 0 else 'behind'} the odometry's "
                    f"({selection.odometry}); correct it with sync.{key}.offset_ns"
                )
    return notes
