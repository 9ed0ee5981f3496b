"""The semantic MCAP: a run's labeled clouds, map, images, detections and poses as ROS 2
messages that Foxglove, RViz bag players, rosbags and ``semfuse info`` read.

Every message is a ROS 2 message (``ros2msg`` schema, CDR), written by the logs package's
MCAP writer (:class:`~semfuse_cli.logs.write.McapRos2Stream`) through the atomic writer.
The one Foxglove schema, ``foxglove_msgs/msg/ImageAnnotations``, carries the detection
boxes, for which ROS has no message.

=================================  ===================================  ===================
topic                              type                                 content
=================================  ===================================  ===================
``/semfuse/cloud``                 ``sensor_msgs/msg/PointCloud2``      each labeled scan
``/semfuse/map``                   ``sensor_msgs/msg/PointCloud2``      voxel centres
``/semfuse/<video>/compressed``    ``sensor_msgs/msg/CompressedImage``  the video frames
``/semfuse/<camera>/detections``   ``foxglove_msgs/msg/ImageAnnotations``  boxes and tags
``/semfuse/pose``                  ``geometry_msgs/msg/PoseStamped``    pose at each scan
``/semfuse/trajectory``            ``nav_msgs/msg/Path``                the whole path, once
``/tf``, ``/tf_static``            ``tf2_msgs/msg/TFMessage``           map -> base, extrinsics
=================================  ===================================  ===================

Cloud fields: ``x y z`` (float32, m), ``rgb`` (float32 holding the packed ``0x00RRGGBB``
colour of the label, PCL's convention), ``entropy`` (float32, 0 certain .. 1 uniform),
the kept LiDAR fields (``intensity`` float32, ``time`` int32 ns after the scan stamp,
``ring`` uint16), optionally ``score_<class>`` (float32) and ``label`` (uint8, fused class
id, 255 unlabeled). The map's fields: ``x y z`` (voxel centre), ``rgb``, ``probability``
(of the label), ``entropy`` (normalized like the clouds'), ``label``.

The writer is safe to call from several threads (the pipeline's cloud and image paths).
"""

from __future__ import annotations

import json
import threading
from collections.abc import Mapping, Sequence
from contextlib import AbstractContextManager
from pathlib import Path
from typing import IO, Any

import numpy as np

from semfuse_cli._arrays import F32, F64, I64, U8, Array, Floats
from semfuse_cli.export._foxglove_msgs import (
    COLOR,
    IMAGE_ANNOTATIONS,
    LINE_LOOP,
    POINT2,
    POINTS_ANNOTATION,
    TEXT_ANNOTATION,
    semantic_store,
)
from semfuse_cli.export.atomic import FinishOnExit, atomic_write
from semfuse_cli.export.errors import ExportFileError, ExportInputError
from semfuse_cli.export.map_source import MapView, as_points
from semfuse_cli.frames import Detections, PoseStamped, Transform
from semfuse_cli.logs import encode
from semfuse_cli.logs.errors import LogWriteError
from semfuse_cli.logs.write import McapRos2Stream

CLOUD_TOPIC = "/semfuse/cloud"
MAP_TOPIC = "/semfuse/map"
POSE_TOPIC = "/semfuse/pose"
PATH_TOPIC = "/semfuse/trajectory"
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
_UNLABELED = 255
_JPEG_QUALITY = 85


def image_topic(video: str) -> str:
    """The CompressedImage topic of one of the run's videos (``fused_mask``, ...)."""
    return f"/semfuse/{video}/compressed"


def detections_topic(camera: str) -> str:
    """The ImageAnnotations topic of a camera's detections (``rgb``, ``thermal``)."""
    return f"/semfuse/{camera}/detections"


def packed_rgb(colors: U8) -> F32:
    """``(N, 3) uint8`` colours as PCL's packed ``rgb`` field: the bytes of ``0x00RRGGBB``
    in a float32 (RViz, Foxglove and PCL unpack it)."""
    c = np.asarray(colors, dtype=np.uint32)
    value = (c[:, 0] << np.uint32(16)) | (c[:, 1] << np.uint32(8)) | c[:, 2]
    out: F32 = value.astype(np.uint32).view(np.float32)
    return out


class SemanticMcapWriter(FinishOnExit):
    """Write one semantic MCAP (see the module doc). Use as a context manager, or call
    :meth:`close` (keep the file) or :meth:`abort` (discard it).

    Example::

        with SemanticMcapWriter(path, class_names=tax.names, colors=tax.colors) as out:
            out.cloud(stamp, "map", xyz, labels, colors, entropy)
            out.voxel_map(stamp, "map", voxel_map.snapshot("long"))

    Leaving the block normally or by Ctrl-C keeps what was written; another exception
    discards the file (an earlier file at ``path`` stays as it was).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        class_names: Sequence[str],
        colors: U8,
        metadata: Mapping[str, str] | None = None,
    ) -> None:
        """Open ``path`` (written as ``.<name>.partial`` until :meth:`close`).

        Args:
            path: the ``.mcap`` file; its folder must exist.
            class_names: the fused class names, by id (the ``score_<class>`` fields).
            colors: ``(C, 3) uint8`` colour per class id (unlabeled is grey).
            metadata: more entries of the file's ``semfuse`` metadata record.

        Raises:
            ExportFileError: the file cannot be created.
        """
        self.path = Path(path)
        self.class_names = tuple(class_names)
        self._lut = np.full((256, 3), 128, dtype=np.uint8)
        table = np.asarray(colors, dtype=np.uint8)
        self._lut[: table.shape[0]] = table
        self._lock = threading.Lock()
        self._target: AbstractContextManager[Path] = atomic_write(self.path)
        tmp = self._target.__enter__()
        info = {
            "class_names": json.dumps(list(self.class_names)),
            "class_colors": json.dumps(table.tolist()),
            **(metadata or {}),
        }
        try:
            self._file: IO[bytes] = tmp.open("wb")
            self._stream = McapRos2Stream(self._file, store=semantic_store())
            self._stream.add_metadata("semfuse", dict(info))
        except OSError as err:
            self._discard()
            raise ExportFileError(f"cannot write {self.path}: {err}.") from err
        self._closed = False
        self.messages = 0

    # ------------------------------------------------------------------ messages
    def _write(self, topic: str, msgtype: str, stamp_ns: int, msg: Any, **kw: bool) -> None:
        with self._lock:
            if self._closed:
                raise ExportFileError(f"{self.path} is closed; open a new SemanticMcapWriter.")
            try:
                self._stream.write(topic, msgtype, stamp_ns, msg, **kw)
            except OSError as err:
                raise ExportFileError(f"writing {self.path} failed: {err}.") from err
            self.messages += 1

    def cloud(
        self,
        stamp_ns: int,
        frame_id: str,
        xyz: Floats,
        labels: U8,
        entropy: F32,
        *,
        scores: F32 | None = None,
        fields: Mapping[str, Array] | None = None,
    ) -> None:
        """One labeled scan on ``/semfuse/cloud``: ``xyz (N, 3)``, ``labels (N,) uint8``,
        ``entropy (N,)`` in 0..1, optionally ``scores (N, C)`` and more ``(N,)`` fields
        (``intensity``, ``time``, ``ring``)."""
        points = np.asarray(xyz, dtype=np.float32).reshape(-1, 3)
        n = points.shape[0]
        columns: dict[str, Array] = {
            "x": points[:, 0],
            "y": points[:, 1],
            "z": points[:, 2],
            "rgb": packed_rgb(self._lut[labels]),
            "entropy": np.asarray(entropy, dtype=np.float32),
        }
        columns.update(fields or {})
        if scores is not None:
            if scores.shape != (n, len(self.class_names)):
                raise ExportInputError(
                    f"scores must have shape ({n}, {len(self.class_names)}), got {scores.shape}."
                )
            for c, name in enumerate(self.class_names):
                columns[f"score_{name}"] = scores[:, c]
        columns["label"] = np.asarray(labels, dtype=np.uint8)
        self._write(CLOUD_TOPIC, POINTCLOUD2, stamp_ns, _pointcloud(stamp_ns, frame_id, columns))

    def voxel_map(self, stamp_ns: int, frame_id: str, snapshot: MapView) -> None:
        """The map on ``/semfuse/map``: one point per voxel centre (see the module doc)."""
        points = as_points(snapshot)
        columns: dict[str, Array] = {
            "x": points.centers[:, 0],
            "y": points.centers[:, 1],
            "z": points.centers[:, 2],
            "rgb": packed_rgb(self._lut[points.labels]),
            "probability": points.probability,
            "entropy": points.entropy,
            "label": points.labels,
        }
        self._write(MAP_TOPIC, POINTCLOUD2, stamp_ns, _pointcloud(stamp_ns, frame_id, columns))

    def image(self, video: str, stamp_ns: int, frame_id: str, rgb: U8) -> None:
        """One frame of a video (``fused_mask``, ...) as a JPEG CompressedImage."""
        try:
            msg = encode.compressed_image(stamp_ns, frame_id, rgb, "jpeg", _JPEG_QUALITY)
        except LogWriteError as err:
            raise ExportInputError(f"{video} frame at {stamp_ns} ns: {err}.") from err
        self._write(image_topic(video), COMPRESSED_IMAGE, stamp_ns, msg)

    def detections(self, camera: str, detections: Detections) -> None:
        """A camera's boxes as ImageAnnotations: a closed outline and a ``class score`` tag
        per box, in the class colour, stamped like the image they belong to."""
        self._write(
            detections_topic(camera),
            IMAGE_ANNOTATIONS,
            detections.stamp_ns,
            self._annotations(detections),
        )

    def static_transforms(self, stamp_ns: int, transforms: Sequence[Transform]) -> None:
        """Fixed extrinsics on ``/tf_static`` (latched)."""
        if transforms:
            msg = encode.tf_message(transforms)
            self._write(TF_STATIC_TOPIC, TF_MESSAGE, stamp_ns, msg, latched=True)

    def pose(self, pose: PoseStamped) -> None:
        """``T_frame_child`` at a scan: on ``/tf`` (``frame_id -> child_frame_id``) and as
        a PoseStamped on ``/semfuse/pose``."""
        edge = Transform(pose.stamp_ns, pose.frame_id, pose.child_frame_id, pose.transform, False)
        self._write(TF_TOPIC, TF_MESSAGE, pose.stamp_ns, encode.tf_message([edge]))
        msg = encode.pose_stamped(pose)
        self._write(POSE_TOPIC, "geometry_msgs/msg/PoseStamped", pose.stamp_ns, msg)

    def trajectory(self, frame_id: str, stamps_ns: I64, poses: F64) -> None:
        """The whole trajectory as one ``nav_msgs/Path``, stamped at its last pose."""
        if stamps_ns.size == 0:
            return
        types = semantic_store().types
        stamped = [
            encode.pose_stamped(PoseStamped(int(t), frame_id, "", pose))
            for t, pose in zip(stamps_ns, poses, strict=True)
        ]
        last = int(stamps_ns[-1])
        msg = types["nav_msgs/msg/Path"](header=encode.header(last, frame_id), poses=stamped)
        self._write(PATH_TOPIC, "nav_msgs/msg/Path", last, msg)

    def _annotations(self, detections: Detections) -> Any:
        types = semantic_store().types
        color, point = types[COLOR], types[POINT2]
        when = encode.stamp(detections.stamp_ns)
        clear = color(r=0.0, g=0.0, b=0.0, a=0.0)
        outlines, tags = [], []
        for box, cls, score in zip(
            detections.boxes, detections.class_ids, detections.scores, strict=True
        ):
            r, g, b = (float(v) / 255.0 for v in self._lut[int(cls) & 0xFF])
            x0, y0, x1, y1 = (float(v) for v in box)
            corners = [point(x=x0, y=y0), point(x=x1, y=y0), point(x=x1, y=y1), point(x=x0, y=y1)]
            outlines.append(
                types[POINTS_ANNOTATION](
                    timestamp=when,
                    type=LINE_LOOP,
                    points=corners,
                    outline_color=color(r=r, g=g, b=b, a=1.0),
                    outline_colors=[],
                    fill_color=clear,
                    thickness=2.0,
                )
            )
            name = self.class_names[int(cls)] if 0 <= cls < len(self.class_names) else str(cls)
            tags.append(
                types[TEXT_ANNOTATION](
                    timestamp=when,
                    position=point(x=x0, y=max(y0 - 2.0, 0.0)),
                    text=f"{name} {float(score):.2f}",
                    font_size=12.0,
                    text_color=color(r=1.0, g=1.0, b=1.0, a=1.0),
                    background_color=color(r=r, g=g, b=b, a=0.8),
                )
            )
        return types[IMAGE_ANNOTATIONS](circles=[], points=outlines, labels=tags)

    # ------------------------------------------------------------------ lifetime
    def close(self) -> Path:
        """Write the summary and move the file onto :attr:`path`; idempotent."""
        with self._lock:
            if self._closed:
                return self.path
            self._closed = True
            try:
                self._stream.finish()
                self._file.close()
            except OSError as err:
                self._discard()
                raise ExportFileError(f"cannot finish {self.path}: {err}.") from err
            self._target.__exit__(None, None, None)
        return self.path

    def abort(self) -> None:
        """Discard the partial file; :attr:`path` is left as it was."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._file.close()
            self._discard()

    def _discard(self) -> None:
        err = _DiscardError()
        # atomic_write removes its partial file when the block ends in an exception.
        self._target.__exit__(_DiscardError, err, None)


class _DiscardError(Exception):
    """Thrown into the atomic writer's block to make it remove the partial file."""


def _pointcloud(stamp_ns: int, frame_id: str, columns: Mapping[str, Array]) -> Any:
    """An unorganized PointCloud2 of the columns, packed in order."""
    n = int(next(iter(columns.values())).shape[0])
    try:
        return encode.pointcloud2(stamp_ns, frame_id, columns, height=1, width=n)
    except LogWriteError as err:
        raise ExportInputError(f"cloud at {stamp_ns} ns: {err}.") from err
