"""The cameras of a log: each image topic with its CameraInfo, grouped by namespace.

A camera is an image topic and the ``CameraInfo`` beside it (``/ns/.../image_raw`` ↔
``/ns/.../camera_info``), and for an RGB camera optionally its aligned depth image. By
default a run uses every camera that has a calibration:

* images that share one CameraInfo topic are one camera (a raw and a compressed stream, a
  rectified one): the best-known name of them is used;
* besides the best-ranked RGB camera, only colour images count as further RGB cameras: a
  ``mono8`` image next to a colour camera is a driver's infrared or thermal stream;
* a camera's name is the last part of its namespace (``/CAM_FRONT/camera_info`` ->
  ``CAM_FRONT``, ``/cam_upper/color/camera_info`` -> ``cam_upper``); cameras whose last
  parts collide are named by their whole namespace (``uav1_camera``, ``uav2_camera``);
* with several RGB cameras, a depth topic belongs to the camera of its namespace
  (``/cam_upper/aligned_depth_to_color/image_raw`` -> ``cam_upper``); with one, the
  best-known depth topic is that camera's (as drivers name it in many ways).

Each camera has a stream key for the synchronizers: the first camera of each kind is
``rgb`` / ``thermal`` (and its depth ``depth``), every other one ``rgb@NAME`` (``depth@NAME``,
``thermal@NAME``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from semfuse_cli.pipeline.errors import TopicSelectionError

#: Trailing parts of an image topic that name the stream, not the camera.
IMAGE_PARTS = frozenset(
    {
        "compressed",
        "compressedDepth",
        "image_raw",
        "image_rect",
        "image_rect_color",
        "image_rect_raw",
        "image_color",
        "image_rect_compressed",
        "image",
        "theora",
    }
)
# What else names a stream within a camera's namespace: stripped to find the camera.
_STREAM_PARTS = IMAGE_PARTS | {
    "camera_info",
    "color",
    "rgb",
    "aligned_depth_to_color",
    "depth",
    "depth_registered",
}


@dataclass(frozen=True, slots=True)
class CameraTopics:
    """One camera of a run.

    Attributes:
        name: the camera's name (its namespace; unique in a run).
        kind: ``rgb`` or ``thermal``.
        image: the image topic.
        info: its CameraInfo topic.
        depth: the aligned depth topic (RGB cameras), or None.
        key: the synchronizers' stream key (``rgb``, ``rgb@NAME``, ``thermal``, ...).
    """

    name: str
    kind: str
    image: str
    info: str
    depth: str | None = None
    key: str = ""

    @property
    def depth_key(self) -> str:
        """The stream key of this camera's depth images."""
        return "depth" if self.primary else f"depth@{self.name}"

    @property
    def primary(self) -> bool:
        """True for the first camera of its kind (plain stream keys, unsuffixed outputs)."""
        return self.key == self.kind

    def as_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "kind": self.kind,
            "image": self.image,
            "info": self.info,
            "depth": self.depth,
            "key": self.key,
        }


def camera_root(topic: str) -> str:
    """The camera namespace of an image, depth or info topic:
    ``/cam_upper/aligned_depth_to_color/image_raw`` -> ``/cam_upper``."""
    parts = topic.rstrip("/").split("/")
    while len(parts) > 1 and parts[-1] in _STREAM_PARTS:
        parts.pop()
    return "/".join(parts)


def camera_names(roots: Sequence[str], kinds: Sequence[str]) -> list[str]:
    """A unique name per camera root: its last part, or its whole path where last parts
    collide; the kind where the root is empty (an info topic at ``/camera_info``)."""
    last = [r.rsplit("/", 1)[-1] or k for r, k in zip(roots, kinds, strict=True)]
    names = []
    for root, short, kind in zip(roots, last, kinds, strict=True):
        unique = last.count(short) == 1
        names.append(short if unique else re.sub(r"[^A-Za-z0-9_]+", "_", root).strip("_") or kind)
    seen: dict[str, int] = {}
    out = []
    for name in names:  # the same namespace twice (an RGB and a thermal camera in /cam)
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return out


def named(cameras: Sequence[CameraTopics]) -> tuple[CameraTopics, ...]:
    """The cameras with unique names (see :func:`camera_names`)."""
    names = camera_names([camera_root(c.info) for c in cameras], [c.kind for c in cameras])
    return tuple(replace(c, name=name) for c, name in zip(cameras, names, strict=True))


def with_keys(cameras: Sequence[CameraTopics]) -> tuple[CameraTopics, ...]:
    """The cameras with their stream keys set: the first of a kind plain, the others
    ``KIND@NAME``."""
    out = []
    first: set[str] = set()
    for cam in cameras:
        key = cam.kind if cam.kind not in first else f"{cam.kind}@{cam.name}"
        first.add(cam.kind)
        out.append(replace(cam, key=key))
    return tuple(out)


def group_by_info(images: Sequence[str], info_of: Mapping[str, str]) -> dict[str, list[str]]:
    """Image topics by their CameraInfo topic (a raw and a compressed stream of one camera
    share it), in the order of ``images``."""
    groups: dict[str, list[str]] = {}
    for image in images:
        groups.setdefault(info_of[image], []).append(image)
    return groups


def pair_depths(
    cameras: Sequence[CameraTopics], depths: Sequence[str], skipped: list[str]
) -> list[CameraTopics]:
    """Each RGB camera with the depth topic of its namespace (depths ranked best first);
    a depth topic of no camera's namespace is skipped, with a line in ``skipped``."""
    roots = {camera_root(c.info): i for i, c in enumerate(cameras) if c.kind == "rgb"}
    found: dict[int, str] = {}
    for depth in depths:
        owner = roots.get(camera_root(depth))
        if owner is None:
            skipped.append(f"depth: {depth} not used: no RGB camera in its namespace")
        elif owner in found:
            skipped.append(f"depth: {depth} not used ({cameras[owner].image} has {found[owner]})")
        else:
            found[owner] = depth
    return [replace(c, depth=found.get(i, c.depth)) for i, c in enumerate(cameras)]


def check_shared_depth(cameras: Sequence[CameraTopics]) -> None:
    """Two cameras cannot share one depth topic: it is aligned to one camera's image.

    Raises:
        TopicSelectionError: a depth topic named for two cameras.
    """
    owners: dict[str, str] = {}
    for cam in cameras:
        if cam.depth is None:
            continue
        if cam.depth in owners:
            raise TopicSelectionError(
                f"the depth topic {cam.depth} is given to two cameras ({owners[cam.depth]} "
                f"and {cam.image}); a depth image is aligned to one camera: give each camera "
                "its own depth topic (topics.depth as a list, one per topics.rgb) or none."
            )
        owners[cam.depth] = cam.image


def filter_named(
    cameras: Sequence[CameraTopics], names: Sequence[str] | None
) -> tuple[CameraTopics, ...]:
    """The cameras ``topics.cameras`` names (None: all), in the log's order.

    Raises:
        TopicSelectionError: a name no camera has.
    """
    if names is None:
        return tuple(cameras)
    known = [c.name for c in cameras]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise TopicSelectionError(
            f"topics.cameras: the log has no camera {unknown[0]!r}; its cameras are "
            f"{', '.join(known) or 'none'} (`semfuse info` lists them)."
        )
    return tuple(c for c in cameras if c.name in names)
