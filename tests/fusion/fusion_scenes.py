"""Hand-made scenes for the fusion tests: a tiny pinhole camera, scores, boxes, a rig."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.frames import CameraInfo, Detections, PoseStamped, Transform
from semfuse_cli.fusion import FusedCloud, fuse_point_sources
from semfuse_cli.geometry import CameraModel, TfTree, Trajectory, transform_from_quat
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

TAX: Taxonomy = load_taxonomy()
C = TAX.num_classes
PERSON = TAX.id_of("person")
BUILDING = TAX.id_of("building")
ROAD = TAX.id_of("road")
VEGETATION = TAX.id_of("vegetation")
CAR = TAX.id_of("car")
T0 = 1_700_000_000 * 10**9
MS = 1_000_000

# The optical frame of a forward camera: z along base x, x along -base y, y along -base z.
OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def camera(
    width: int = 100,
    height: int = 80,
    f: float = 100.0,
    *,
    frame_id: str = "cam",
    model: str = "none",
    d: Sequence[float] = (),
) -> CameraModel:
    """A pinhole camera with the principal point in the image centre."""
    k = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    info = CameraInfo(
        0,
        frame_id,
        width,
        height,
        model,
        k,
        np.array(d, dtype=np.float64),
        np.eye(3),
        np.hstack([k, np.zeros((3, 1))]),
    )
    return CameraModel.from_camera_info(info)


def one_hot(cls: int, n: int = 1, value: float = 1.0) -> NDArray[np.float32]:
    """``(n, C)`` vectors with ``value`` on ``cls`` and the rest spread evenly."""
    out = np.full((n, C), (1.0 - value) / (C - 1), dtype=np.float32)
    out[:, cls] = value
    return out


def uniform_image(cam: CameraModel, cls: int, value: float = 1.0) -> NDArray[np.float32]:
    """``(H, W, C)`` scores with ``value`` on ``cls`` everywhere."""
    return np.ascontiguousarray(
        np.broadcast_to(one_hot(cls, 1, value)[0], (cam.height, cam.width, C))
    ).astype(np.float32)


def gradient_scores(cam: CameraModel) -> NDArray[np.float32]:
    """building = 0.2 + 0.006 u, road = the rest: linear in u, so bilinear is exact."""
    u = np.arange(cam.width, dtype=np.float32)
    img = np.zeros((cam.height, cam.width, C), dtype=np.float32)
    img[:, :, BUILDING] = 0.2 + 0.006 * u[None, :]
    img[:, :, ROAD] = 1.0 - img[:, :, BUILDING]
    return img


def detections(
    boxes: Sequence[Sequence[float]],
    classes: Sequence[int],
    scores: Sequence[float],
    stamp_ns: int = 0,
    frame_id: str = "cam",
) -> Detections:
    return Detections(
        stamp_ns,
        frame_id,
        np.array(boxes, dtype=np.float32).reshape(-1, 4),
        np.array(classes, dtype=np.int32),
        np.array(scores, dtype=np.float32),
    )


def pixel_points(
    cam: CameraModel, uv: Sequence[Sequence[float]], depth: Sequence[float]
) -> NDArray[np.float64]:
    """Camera-frame points that project exactly to ``uv`` at ``depth``."""
    return cam.unproject_depth(np.array(uv, dtype=np.float64), np.array(depth, np.float64))


def static_rig(
    cam_frames: Sequence[str] = ("cam",), offsets: Sequence[float] = (0.0,)
) -> tuple[Trajectory, TfTree]:
    """A platform flying along base x at 2 m/s for 1 s, a LiDAR at the base origin and
    forward cameras at ``(0, offset, 0)`` in the base frame."""
    stamps = T0 + np.arange(0, 11) * 100 * MS
    poses = []
    for s in stamps:
        t = np.eye(4)
        t[0, 3] = 2.0 * (s - T0) / 1e9
        poses.append(PoseStamped(int(s), "map", "base_link", t))
    traj = Trajectory.from_poses(poses)
    edges = [Transform(0, "base_link", "lidar", np.eye(4), True)]
    for name, off in zip(cam_frames, offsets, strict=True):
        t = np.eye(4)
        t[:3, :3] = OPTICAL.T  # T_base_cam: camera axes expressed in the base frame
        t[1, 3] = off
        edges.append(Transform(0, "base_link", name, t, True))
    return traj, TfTree(edges)


def quat_pose(xyz: Sequence[float], xyzw: Sequence[float]) -> NDArray[np.float64]:
    return transform_from_quat(list(xyz), list(xyzw))


def fused_only(*args: Any, **kwargs: Any) -> FusedCloud:
    """:func:`fuse_point_sources`' fused cloud alone (no image-only cloud)."""
    return fuse_point_sources(*args, image_only=False, **kwargs)[0]
