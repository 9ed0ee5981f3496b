"""``semfuse export rerun``: a finished run folder as a Rerun recording (``.rrd``).

Everything on one timeline, ``stamp`` (the log's time): the labeled clouds
(``world/cloud``, coloured through the class annotation context), the pose of the base
(``world/base``), the video frames (``images/<video>``) with the detection boxes over them
(``images/fused_mask/detections`` for RGB, ``images/thermal_detections/detections``), the
whole trajectory (``world/trajectory``, static) and the final map (``world/map``, one point
per voxel centre). The map frame is z up.

Needs the optional ``rerun-sdk`` package (``pip install 'semfuse[rerun]'``, 0.23 or newer);
it is imported only here, and its absence is a clear error.
"""

from __future__ import annotations

import importlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

import cv2
import numpy as np

from semfuse_cli.export.atomic import atomic_write
from semfuse_cli.export.errors import ExportError, ExportInputError
from semfuse_cli.export.run_contents import (
    CloudItem,
    DetectionItem,
    ImageItem,
    PoseItem,
    RunContents,
    timeline,
)
from semfuse_cli.geometry.se3 import transform_to_quat
from semfuse_cli.taxonomy import Taxonomy

TIMELINE = "stamp"
INSTALL_HINT = "pip install 'semfuse[rerun]'"
#: The image each camera's boxes are drawn over.
DETECTION_IMAGES = {"rgb": "fused_mask", "thermal": "thermal_detections"}
_UNLABELED = 255


class RerunMissingError(ExportError):
    """The optional rerun-sdk package is not installed."""


@dataclass(slots=True)
class RerunExportSummary:
    """What an export wrote: the file and how many items of each kind."""

    path: Path
    counts: Counter[str] = field(default_factory=Counter)
    map_voxels: int = 0


def import_rerun() -> ModuleType:
    """The ``rerun`` module, or a :class:`RerunMissingError` that says how to install it."""
    try:
        return importlib.import_module("rerun")
    except ImportError as err:
        raise RerunMissingError(
            "the Rerun export needs the optional rerun-sdk package, which is not installed; "
            f"install it with: {INSTALL_HINT}"
        ) from err


def export_rerun(run_dir: str | Path, out: str | Path, *, taxonomy: Taxonomy) -> RerunExportSummary:
    """Write the run folder as a Rerun recording at ``out`` (atomically).

    Raises:
        RerunMissingError: rerun-sdk is not installed.
        RunFolderError, ExportError: ``run_dir`` cannot be read or ``out`` not written.
    """
    rr = import_rerun()
    contents = RunContents(run_dir)
    summary = RerunExportSummary(Path(out))
    with atomic_write(out) as tmp:
        rec = rr.RecordingStream("semfuse", recording_id=str(contents.root.resolve()))
        rec.save(str(tmp))
        _static(rr, rec, taxonomy, contents)
        last = 0
        for item in timeline(contents):
            last = max(last, item.stamp_ns)
            rec.set_time(TIMELINE, timestamp=np.datetime64(item.stamp_ns, "ns"))
            _log_item(rr, rec, item)
            summary.counts[type(item).__name__] += 1
        snapshot = contents.map_points()
        if snapshot is not None:
            rec.set_time(TIMELINE, timestamp=np.datetime64(last, "ns"))
            rec.log(
                "world/map",
                rr.Points3D(
                    snapshot.centers,
                    class_ids=snapshot.labels.astype(np.uint16),
                    radii=0.5 * snapshot.voxel_size,
                ),
            )
            summary.map_voxels = snapshot.num_voxels
        rec.flush()
    return summary


def _static(rr: Any, rec: Any, taxonomy: Taxonomy, contents: RunContents) -> None:
    """The z-up world, the class colours and the whole trajectory."""
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    classes = [
        (i, name, tuple(int(v) for v in taxonomy.colors[i]))
        for i, name in enumerate(taxonomy.names)
    ]
    classes.append((_UNLABELED, "unlabeled", (128, 128, 128)))
    context = rr.AnnotationContext(classes)
    rec.log("world", context, static=True)
    rec.log("images", context, static=True)
    track = contents.trajectory()
    if track is not None and len(track):
        rec.log("world/trajectory", rr.LineStrips3D([track.poses[:, :3, 3]]), static=True)


def _log_item(rr: Any, rec: Any, item: CloudItem | ImageItem | DetectionItem | PoseItem) -> None:
    if isinstance(item, CloudItem):
        cloud = item.cloud
        labels = cloud.labels
        if labels is None:
            labels = np.full(cloud.num_points, _UNLABELED, np.uint8)
        rec.log("world/cloud", rr.Points3D(cloud.xyz, class_ids=labels.astype(np.uint16)))
    elif isinstance(item, PoseItem):
        translation, quat = transform_to_quat(item.pose.transform)
        rec.log(
            "world/base",
            rr.Transform3D(translation=translation, quaternion=rr.Quaternion(xyzw=quat)),
        )
    elif isinstance(item, ImageItem):
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(item.rgb, cv2.COLOR_RGB2BGR))
        if not ok:
            raise ExportInputError(f"{item.video} frame at {item.stamp_ns} ns: no JPEG.")
        image = rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg")
        rec.log(f"images/{item.video}", image)
    else:
        video = DETECTION_IMAGES.get(item.camera, item.camera)
        dets = item.detections
        rec.log(
            f"images/{video}/detections",
            rr.Boxes2D(
                array=dets.boxes,
                array_format=rr.Box2DFormat.XYXY,
                class_ids=dets.class_ids.astype(np.uint16),
            ),
        )
