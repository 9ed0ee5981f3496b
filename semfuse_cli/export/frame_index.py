"""``image_frames.json``: the stamp of every video frame and the detections of every image.

A video plays at a constant rate and keeps no stamps; this index gives frame ``i`` of each
video its camera stamp and frame id, and keeps the RGB and thermal boxes the detection videos
draw, so that the semantic MCAP and Rerun exports can be made from the run folder alone.

Layout::

    {"videos": {"fused_mask": {"frame_id": "camera_color_optical_frame",
                               "stamps_ns": [1623240000000000000, ...]}, ...},
     "detections": {"rgb": [{"stamp_ns": ..., "frame_id": ..., "boxes": [[x0, y0, x1, y1]],
                             "class_ids": [9], "scores": [0.91]}, ...], "thermal": [...]}}
"""

from __future__ import annotations

import json
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semfuse_cli.export.atomic import write_json_atomic
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.frames import Detections

FRAME_INDEX_FILE = "image_frames.json"


@dataclass(slots=True)
class VideoFrames:
    """The frames of one video: camera ``frame_id`` and one stamp per frame, in order."""

    frame_id: str
    stamps_ns: list[int]


@dataclass(slots=True)
class FrameIndex:
    """Collects the frame stamps and detections of a run's image path (cheap: a few numbers
    per frame), then writes or reads them."""

    videos: dict[str, VideoFrames] = field(default_factory=dict)
    detections: dict[str, list[Detections]] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def add_frame(self, video: str, stamp_ns: int, frame_id: str) -> None:
        """Frame ``len(stamps)`` of ``video`` has this stamp."""
        with self._lock:
            entry = self.videos.get(video)
            if entry is None:
                entry = self.videos[video] = VideoFrames(frame_id, [])
            entry.stamps_ns.append(int(stamp_ns))

    def add_detections(self, camera: str, detections: Detections) -> None:
        with self._lock:
            self.detections.setdefault(camera, []).append(detections)

    def to_dict(self) -> dict[str, Any]:
        return {
            "videos": {
                name: {"frame_id": v.frame_id, "stamps_ns": list(v.stamps_ns)}
                for name, v in self.videos.items()
            },
            "detections": {
                camera: [
                    {
                        "stamp_ns": d.stamp_ns,
                        "frame_id": d.frame_id,
                        "boxes": np.round(d.boxes.astype(np.float64), 2).tolist(),
                        "class_ids": d.class_ids.tolist(),
                        "scores": np.round(d.scores.astype(np.float64), 4).tolist(),
                    }
                    for d in dets
                ]
                for camera, dets in self.detections.items()
            },
        }

    def write(self, path: str | Path) -> Path:
        """Write the index as JSON, atomically."""
        return write_json_atomic(path, self.to_dict(), indent=1)


def join_frame_indexes(paths: Sequence[Path], out: Path) -> Path:
    """The indexes at ``paths`` (a flight's windows, in order) one after the other, written
    to ``out``: their entries are joined as read, plain JSON already (what
    :meth:`FrameIndex.write` makes of them again), not parsed into detections.

    Raises:
        ExportInputError: a file is not an image frame index.
    """
    joined: dict[str, dict[str, Any]] = {"videos": {}, "detections": {}}
    for path in paths:
        try:
            index = json.loads(path.read_text(encoding="utf-8"))
            for name, video in index["videos"].items():
                entry = {"frame_id": video["frame_id"], "stamps_ns": []}
                joined["videos"].setdefault(name, entry)["stamps_ns"] += video["stamps_ns"]
            for camera, items in index["detections"].items():
                joined["detections"].setdefault(camera, []).extend(items)
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as err:
            raise ExportInputError(f"{path} is not an image frame index ({err}).") from err
    return write_json_atomic(out, joined, indent=1)


def read_frame_index(path: str | Path) -> FrameIndex:
    """An ``image_frames.json`` file.

    Raises:
        ExportInputError: the file is missing or not such an index.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
        videos = {
            name: VideoFrames(str(v["frame_id"]), [int(t) for t in v["stamps_ns"]])
            for name, v in data["videos"].items()
        }
        detections = {
            camera: [_detections(d) for d in items] for camera, items in data["detections"].items()
        }
    except OSError as err:
        raise ExportInputError(f"cannot read {p}: {err.strerror or err}.") from err
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise ExportInputError(
            f"{p} is not an image frame index ({err}); rerun `semfuse process` to rewrite it."
        ) from err
    return FrameIndex(videos, detections)


def _detections(item: dict[str, Any]) -> Detections:
    return Detections(
        int(item["stamp_ns"]),
        str(item["frame_id"]),
        np.asarray(item["boxes"], dtype=np.float32).reshape(-1, 4),
        np.asarray(item["class_ids"], dtype=np.int32).reshape(-1),
        np.asarray(item["scores"], dtype=np.float32).reshape(-1),
    )
