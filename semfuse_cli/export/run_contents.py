"""What a finished run folder holds, read back as typed records for the viewer exports.

The semantic MCAP and Rerun exports are made from the run folder alone: the labeled clouds
(``clouds/*.ply``), the videos with their frame stamps and detections (``image_frames.json``),
the trajectory (``trajectory_tum.txt``), the extrinsics (``run.json``) and the map (its npz
or its tiles, :mod:`~semfuse_cli.export.map_source`). :func:`timeline` merges clouds, video
frames, detections and poses into one stream ordered by stamp, reading each cloud and
decoding each frame only when it is next, so memory does not grow with the run.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import U8
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.export.frame_index import FRAME_INDEX_FILE, FrameIndex, read_frame_index
from semfuse_cli.export.map_source import MapPoints, has_map, open_run_map, read_map_points
from semfuse_cli.export.ply import LabeledCloud, read_labeled_cloud
from semfuse_cli.export.run_folder import RunFolder
from semfuse_cli.export.trajectory import TUM_FILE, PoseTrack, read_tum
from semfuse_cli.frames import Detections, PoseStamped, Transform
from semfuse_cli.io.mapping_files import FileWording, read_json_object
from semfuse_cli.mapping import SemanticVoxelMap, VoxelSnapshot

MAP_NPZ = "semantic_map.npz"
# ITU-T H.273 BT.709 and MPEG range: the tags export.video writes.
_BT709 = 1
_RANGE_MPEG = 1


@dataclass(frozen=True, slots=True, eq=False)
class CloudItem:
    """One labeled scan: its stamp, the frame its points are in, the cloud."""

    stamp_ns: int
    frame_id: str
    cloud: LabeledCloud


@dataclass(frozen=True, slots=True, eq=False)
class ImageItem:
    """Frame of a video: ``rgb (H, W, 3) uint8`` at its camera stamp."""

    video: str
    stamp_ns: int
    frame_id: str
    rgb: U8


@dataclass(frozen=True, slots=True, eq=False)
class DetectionItem:
    """A camera's boxes in one image (``camera``: ``rgb`` or ``thermal``)."""

    camera: str
    detections: Detections

    @property
    def stamp_ns(self) -> int:
        return self.detections.stamp_ns


@dataclass(frozen=True, slots=True, eq=False)
class PoseItem:
    """The trajectory's pose at one scan stamp."""

    pose: PoseStamped

    @property
    def stamp_ns(self) -> int:
        return self.pose.stamp_ns


Item = CloudItem | ImageItem | DetectionItem | PoseItem


class RunContents:
    """The readable products of one run folder (see the module doc).

    Raises (on open):
        RunFolderError: the folder is not a semfuse run folder.
        ExportInputError: it has no ``run.json`` (the run did not finish).
    """

    def __init__(self, run_dir: str | Path) -> None:
        self.folder = RunFolder.open(run_dir)
        root = self.folder.root
        wording = FileWording(
            unreadable=f"{root} has no readable run.json ({{err}}); the run did not finish. "
            "Rerun `semfuse process` with --overwrite.",
            not_mapping=f"{root} has no readable run.json (it holds a {{kind}}, not an "
            "object). Rerun `semfuse process` with --overwrite.",
        )
        self.report = read_json_object(self.folder.file("run.json"), ExportInputError, wording)
        index = self.folder.file(FRAME_INDEX_FILE)
        self.frames = read_frame_index(index) if index.is_file() else FrameIndex()

    @property
    def root(self) -> Path:
        return self.folder.root

    @property
    def log_name(self) -> str:
        return str(self.report.get("input", {}).get("log", self.root.name))

    def trajectory(self) -> PoseTrack | None:
        """The poses at the scan stamps (``trajectory_tum.txt``), or None without one."""
        info = self.report.get("outputs", {}).get("trajectory")
        path = self.folder.file(TUM_FILE)
        if not info or not path.is_file():
            return None
        return read_tum(path, self.map_frame, str(info.get("child_frame_id", "")))

    @property
    def map_frame(self) -> str:
        """The frame of the map and the clouds: the trajectory's world frame (``map``)."""
        info = self.report.get("outputs", {}).get("trajectory") or {}
        return str(info.get("frame_id", "map"))

    @property
    def log_path(self) -> Path | None:
        """The processed log's (first) file, as ``run.json`` names it."""
        files = self.report.get("input", {}).get("files") or []
        return Path(files[0]) if files else None

    def static_transforms(self) -> list[Transform]:
        """The fixed extrinsics the run used (base to each sensor), from ``run.json``."""
        edges = self.report.get("context", {}).get("static_tf") or []
        start = int(self.report.get("input", {}).get("start_ns") or 0)
        return [
            Transform(start, str(e["parent"]), str(e["child"]), np.asarray(e["transform"]), True)
            for e in edges
        ]

    def clouds(self) -> Iterator[CloudItem]:
        """The labeled clouds in scan order, each read when it is next."""
        for path in self.folder.cloud_files():
            cloud = read_labeled_cloud(path)
            yield CloudItem(_stamp(cloud, path), _frame(cloud), cloud)

    def video_frames(self, video: str) -> Iterator[ImageItem]:
        """The frames of ``videos/<video>.mp4`` with their stamps (none without an index)."""
        entry = self.frames.videos.get(video)
        path = self.folder.video_path(video)
        if entry is None or not path.is_file():
            return
        import av

        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            decoded = container.decode(stream)
            for stamp, frame in zip(entry.stamps_ns, decoded, strict=False):
                rgb = frame.reformat(
                    format="rgb24", src_colorspace=_BT709, src_color_range=_RANGE_MPEG
                ).to_ndarray()
                yield ImageItem(video, stamp, entry.frame_id, np.ascontiguousarray(rgb))

    def detections(self, camera: str) -> Iterator[DetectionItem]:
        for dets in self.frames.detections.get(camera, []):
            yield DetectionItem(camera, dets)

    def poses(self) -> Iterator[PoseItem]:
        track = self.trajectory()
        if track is None:
            return
        for stamp, pose in zip(track.stamps_ns, track.poses, strict=True):
            yield PoseItem(PoseStamped(int(stamp), track.frame_id, track.child_frame_id, pose))

    def map_points(self) -> MapPoints | None:
        """The final map (long horizon where kept), or None when the run has no map; read
        part by part from the npz or, for a run whose map spilled, from its tiles.

        Raises:
            ExportInputError: a damaged map.
        """
        if not has_map(self.folder.map_dir):
            return None
        source = open_run_map(self.folder.map_dir)
        try:
            return read_map_points(source)
        finally:
            source.close()


def best_snapshot(voxel_map: SemanticVoxelMap) -> VoxelSnapshot:
    """The map's voxels of the infinite horizon where it keeps one, else the short one."""
    return voxel_map.snapshot("long" if voxel_map.config.keeps_long else "short")


def load_map_snapshot(path: str | Path) -> VoxelSnapshot:
    """The voxels of a stored map, read through the map's public API (the one place the
    exports and the report read a map file)."""
    return best_snapshot(SemanticVoxelMap.load_npz(path))


def timeline(contents: RunContents, *, images: bool = True) -> Iterator[Item]:
    """Clouds, poses, video frames and detections merged by stamp (clouds first at equal
    stamps, then poses, detections before the frames they belong to)."""
    streams: list[Iterator[tuple[int, int, Item]]] = [
        _keyed(contents.clouds(), 0),
        _keyed(contents.poses(), 1),
    ]
    if images:
        for camera in contents.frames.detections:
            streams.append(_keyed(contents.detections(camera), 2))
        for video in contents.frames.videos:
            streams.append(_keyed(contents.video_frames(video), 3))
    for _, _, item in heapq.merge(*streams, key=lambda e: (e[0], e[1])):
        yield item


def _keyed(items: Iterator[Item], rank: int) -> Iterator[tuple[int, int, Item]]:
    for item in items:
        yield item.stamp_ns, rank, item


def _stamp(cloud: LabeledCloud, path: Path) -> int:
    for comment in cloud.comments:
        key, _, value = comment.partition(" ")
        if key == "stamp_ns" and value.strip().lstrip("-").isdigit():
            return int(value)
    tail = path.stem.rsplit("_", 1)[-1]
    if tail.isdigit():
        return int(tail)
    raise ExportInputError(f"{path} names no stamp (no 'stamp_ns' comment, no stamp in its name).")


def _frame(cloud: LabeledCloud) -> str:
    for comment in cloud.comments:
        key, _, value = comment.partition(" ")
        if key == "frame_id" and value.strip():
            return value.strip()
    return "map"
