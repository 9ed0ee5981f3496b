"""The cloud path of one run: each synced scan to a labeled cloud, a PLY file and the map.

The recipe per scan (the cloud path of the paper's Fig. 2), in :meth:`ScanStage.label`
(on the cloud path's thread) and :meth:`ScanStage.store` (in scan order):

1. LiDAR segmentation of the range image, adapted normalization (and raw);
2. the valid returns only from here on;
3. each camera's segmentation and detections, the points deskewed into each camera
   (Eq. 1), occlusion-tested and blended (Eq. 2-3), and the image-only cloud;
4. without LiDAR segmentation, only the points a camera labeled;
5. per camera its FoV flags, per source its labels;
6. the points into the map frame, each with the pose at its time;
7. the per-point properties (range, entropy, modalities, the LiDAR's fields);
8. the semantic MCAP and the PLY file;
9. the map update (Eq. 6-13);
10. the counts.

Per-point label sources in each PLY (``evaluate`` reads each as one row of Table II):
``label`` (fused), ``label_lidar`` (adapted normalization), ``label_lidar_raw`` (training
normalization) and ``label_image`` (image segmentation and detections only; ``unlabeled``
outside the camera's view). Only valid returns become vertices. ``output.cloud_fields``
keeps the LiDAR's ``time``, ``ring`` and ``intensity`` too; with ``output.mcap`` each
stored scan also goes to ``semantic.mcap`` (:class:`~semfuse_cli.pipeline.mcap_stream.McapStream`).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F32, I64, U8, Array, Index
from semfuse_cli.export import ReleaseBehind, RunFolder, best_snapshot, write_labeled_cloud
from semfuse_cli.frames import ImageFrame, LidarScan
from semfuse_cli.fusion import CloudFuser, FusedCloud, Modality
from semfuse_cli.fusion._scores import argmax_labels, labels_and_entropy
from semfuse_cli.fusion.records import CameraHits, CameraObservation
from semfuse_cli.geometry import CameraModel, MotionChain, Trajectory, point_ranges
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.mapping import SemanticVoxelMap
from semfuse_cli.pipeline.config import ProcessConfig
from semfuse_cli.pipeline.frame_gate import FrameBudget
from semfuse_cli.pipeline.mcap_stream import McapStream
from semfuse_cli.pipeline.perception import Perception
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.sync import SyncedScan, SyncedView
from semfuse_cli.taxonomy import Taxonomy

_IMAGE_BITS = np.uint8(Modality.RGB_SEG | Modality.RGB_DET | Modality.THERMAL_DET)
_INT32 = np.iinfo(np.int32)


@dataclass(frozen=True, slots=True, eq=False)
class LabeledScan:
    """A scan between labeling and storing: the fused cloud and the extra properties.

    ``synced.scan`` holds the scan's valid returns only (:meth:`ScanStage.label`)."""

    index: int
    synced: SyncedScan
    fused: FusedCloud
    extra: dict[str, Array]


@dataclass(slots=True)
class ScanCounts:
    """What the cloud path produced."""

    scans: int = 0
    points: int = 0
    points_in_fov: int = 0
    with_rgb: int = 0
    with_thermal: int = 0
    clouds_written: int = 0
    label_histogram: I64 = field(default_factory=lambda: np.zeros(256, dtype=np.int64))
    cameras: dict[str, dict[str, int]] = field(default_factory=dict)

    def add_camera(self, name: str, hits: CameraHits | None) -> None:
        """Count one scan's view of one camera (None: it had no frame near the scan)."""
        c = self.cameras.setdefault(
            name,
            {
                "scans_with_frame": 0,
                "scans_without_frame": 0,
                "points_in_fov": 0,
                "points_visible": 0,
            },
        )
        c["scans_without_frame"] += hits is None
        if hits is not None:
            c["scans_with_frame"] += 1
            c["points_in_fov"] += int(hits.in_image.size)
            c["points_visible"] += int(hits.visible.size)


def field_name(camera: str) -> str:
    """A camera name as part of a PLY property name (letters, digits and ``_``)."""
    return re.sub(r"\W", "_", camera)


class ScanStage:
    """Labels, writes and maps every synced scan of a run (see the module doc)."""

    def __init__(
        self,
        config: ProcessConfig,
        taxonomy: Taxonomy,
        perception: Perception,
        *,
        fuser: CloudFuser | None,
        trajectory: Trajectory | None,
        run: RunFolder,
        voxel_map: SemanticVoxelMap | None,
        timer: StageTimer,
        cameras: Mapping[str, CameraModels] | None = None,
    ) -> None:
        """``cameras``: the camera models by kind (``rgb``, ``thermal``) over the log; a
        camera with several calibrations projects each scan with the one in effect at its
        frame's stamp."""
        self.config = config
        self.changing = {k: c for k, c in (cameras or {}).items() if len(c.models) > 1}
        self.taxonomy = taxonomy
        self.perception = perception
        self.fuser = fuser
        self.image_source = fuser is not None and "image" in config.sources and bool(fuser.cameras)
        self.trajectory = trajectory
        self.run = run
        self.voxel_map = voxel_map
        self.timer = timer
        self.counts = ScanCounts()
        self.budget = FrameBudget(config.models.image_rate_hz, config.models.hold_frames)
        # False while a scan's map update is cut by an error: that map is not written.
        self.map_intact = True
        # The clouds are written once and not read again in the run (see io.page_cache).
        self._behind = None if config.output.keep_clouds_cached else ReleaseBehind()
        self._to_base: dict[str, MotionChain] = {}
        # Where the PLY files are written: at once (None), or handed to another thread's
        # queue (the run's image path, which has time to spare; see pipeline.run).
        self.file_writer: Callable[[Callable[[], object]], None] | None = None
        self.mcap: McapStream | None = None
        # The stamps of the stored scans (the trajectory files' poses) and the LiDAR
        # frames seen (their extrinsics go into run.json).
        self.scan_stamps: list[int] = []
        self.lidar_frames: dict[str, None] = {}
        self.missing_fields: set[str] = set()
        c = taxonomy.num_classes
        self._uniform = np.float32(1.0 / c)

    def _lidar(self, scan: LidarScan, index: Index) -> tuple[F32, U8 | None, bool]:
        """(adapted scores, raw labels or None, whether a LiDAR model ran) of the points
        ``index`` of ``scan``."""
        scores, raw = self.perception.lidar_scores(
            scan, raw="lidar_raw" in self.config.sources, index=index
        )
        if scores is None:
            c = self.taxonomy.num_classes
            return np.full((index.size, c), self._uniform, dtype=np.float32), None, False
        return scores, raw, True

    def _fuse(
        self, synced: SyncedScan, lidar: F32, fuser: CloudFuser
    ) -> tuple[FusedCloud, FusedCloud | None]:
        """The fused cloud and, when the ``image`` source is kept, the image-only cloud."""
        p = self.perception
        more = self._more_observations(synced, fuser)
        rgb, thermal = _first_frames(synced, fuser)
        rgb_obs, thermal_obs = fuser.observations(
            synced,
            rgb_scores=p.rgb_scores(rgb) if rgb is not None else None,
            rgb_detections=p.rgb_detections(rgb) if rgb is not None else None,
            thermal_detections=p.thermal_detections(thermal) if thermal is not None else None,
            rgb_camera=self._camera("rgb", rgb.stamp_ns) if rgb is not None else None,
            thermal_camera=(
                self._camera("thermal", thermal.stamp_ns) if thermal is not None else None
            ),
        )
        observations = {"rgb": rgb_obs, "thermal": thermal_obs, **more}
        image_only = self.image_source and any(o is not None for o in observations.values())
        with self.timer.stage("cloud_fusion"):
            return fuser.fuse_sources(synced.scan, lidar, observations, image_only=image_only)

    def _prefetch(self, synced: SyncedScan, fuser: CloudFuser) -> None:
        """Start the image models of the frames :meth:`_fuse` will ask for."""
        first_rgb, first_thermal = _first_frames(synced, fuser)
        rgb = [f for f in (first_rgb,) if f is not None]
        thermal = [f for f in (first_thermal,) if f is not None]
        for view, frame in _other_frames(synced, fuser):
            (rgb if view.kind == "rgb" else thermal).append(frame)
        self.perception.prefetch(rgb, thermal)

    def _more_observations(
        self, synced: SyncedScan, fuser: CloudFuser
    ) -> dict[str, CameraObservation]:
        """The observations of the rig's cameras beyond the first RGB and thermal one, by
        stream key (a camera without a frame near the scan says nothing)."""
        p, out = self.perception, {}
        for view, frame in _other_frames(synced, fuser):
            key = view.key
            camera = self._camera(key, frame.stamp_ns)
            if view.kind == "rgb":
                depth = view.depth.depth if view.depth is not None else None
                scores, dets = p.rgb_scores(frame), p.rgb_detections(frame)
                out[key] = CameraObservation(frame.stamp_ns, scores, dets, depth, camera)
            else:
                dets = p.thermal_detections(frame)
                out[key] = CameraObservation(frame.stamp_ns, detections=dets, camera=camera)
        return out

    def _camera(self, kind: str, stamp_ns: int) -> CameraModel | None:
        cams = self.changing.get(kind)
        return cams.at(stamp_ns) if cams is not None else None

    def _camera_fields(self, fused: FusedCloud) -> dict[str, Array]:
        """``in_fov_<camera>`` (projects into its image) and ``visible_<camera>`` (passed
        its occlusion test) for every camera of the rig, 0 where it had no frame."""
        out: dict[str, Array] = {}
        if self.fuser is None:
            return out
        n = fused.num_points
        for cam in self.fuser.rig.values():
            hits = fused.cameras.get(cam.name)
            name = field_name(cam.name)
            for flag, rows in (
                ("in_fov", hits.in_image if hits else None),
                ("visible", hits.visible if hits else None),
            ):
                mask = np.zeros(n, dtype=np.uint8)
                if rows is not None:
                    mask[rows] = 1
                out[f"{flag}_{name}"] = mask
            self.counts.add_camera(cam.name, hits)
        return out

    def points_in_map(self, synced: SyncedScan) -> tuple[F32, bool]:
        """The scan's valid points in the map frame, deskewed (each point moved with the
        pose at its own time), ``(V, 3) float32``; in the scan's own frame without odometry.
        The second value says which."""
        scan = synced.scan
        if self.trajectory is None or self.fuser is None:
            return scan.xyz[scan.valid].astype(np.float32, copy=False), False
        chain = self._to_base.get(scan.frame_id)
        if chain is None:
            base = self.fuser.base_frame
            chain = MotionChain(self.trajectory, self.fuser.tf, scan.frame_id, base)
            self._to_base[scan.frame_id] = chain
        # A labeled scan holds its valid returns only (label): no copy of a subset then.
        valid = None if scan.valid.all() else np.flatnonzero(scan.valid)
        world = chain.points_in_world(scan, deskew=self.fuser.config.deskew, index=valid)
        return world.astype(np.float32), True

    def process(self, index: int, synced: SyncedScan) -> FusedCloud:
        """Label, write and map one scan; returns the fused cloud."""
        labeled = self.label(index, synced)
        self.store(labeled)
        return labeled.fused

    def label(self, index: int, synced: SyncedScan) -> LabeledScan:
        """The cloud path's recipe for one scan (paper Fig. 2, models and late fusion).

        The LiDAR model sees the whole scan (its range image); everything after it works on
        the valid returns alone (:meth:`LidarScan.subset`; about half an OS0's points are
        missing returns), so the labeled scan's points are its valid ones.
        """
        keep = np.flatnonzero(synced.scan.valid)
        # 0. The camera frames the frame budget takes (or holds); their image models start
        #    beside the LiDAR model.
        taken = synced
        if self.fuser is not None:
            taken = self.budget.apply(synced)
            self._prefetch(taken, self.fuser)
        # 1. LiDAR segmentation of the range image, adapted normalization (and raw).
        lidar, raw, has_lidar_model = self._lidar(synced.scan, keep)
        # 2. The valid returns only; the driver's other fields are not used after this.
        if keep.size != synced.scan.num_points:
            synced = dataclasses.replace(synced, scan=synced.scan.subset(keep, fields=False))
        # 3. Each camera's segmentation and detections, the points deskewed into each
        #    camera (Eq. 1), occlusion-tested and blended (Eq. 2-3); the image-only cloud.
        if self.fuser is not None:
            fused, only = self._fuse(
                dataclasses.replace(taken, scan=synced.scan), lidar, self.fuser
            )
        else:
            fused, only = self._lidar_only(synced.scan, lidar), None
        # 4. Without LiDAR segmentation only the points a camera labeled count.
        if not has_lidar_model:
            fused = self._camera_labeled_only(fused)
        # 5. Per camera its flags, per source its labels (the rows of Table II).
        extra = self._camera_fields(fused)
        extra.update(self._source_labels(lidar, raw, has_lidar_model, only, fused.num_points))
        return LabeledScan(index, synced, fused, extra)

    def _lidar_only(self, scan: LidarScan, lidar: F32) -> FusedCloud:
        """The cloud of a scan without a camera rig: the LiDAR's labels."""
        labels, entropy = labels_and_entropy(lidar)
        return FusedCloud(
            scores=lidar,
            labels=labels,
            colors=self.taxonomy.colorize(labels),
            in_fov=np.zeros(scan.num_points, dtype=bool),
            modalities=np.full(scan.num_points, np.uint8(Modality.LIDAR)),
            entropy=entropy,
            stamp_ns=scan.stamp_ns,
            frame_id=scan.frame_id,
        )

    def _camera_labeled_only(self, fused: FusedCloud) -> FusedCloud:
        tax = self.taxonomy
        labels = fused.labels.copy()
        labels[(fused.modalities & _IMAGE_BITS) == 0] = tax.unlabeled_id
        return dataclasses.replace(fused, labels=labels, colors=tax.colorize(labels))

    def _source_labels(
        self,
        lidar: F32,
        raw: U8 | None,
        has_lidar_model: bool,
        only: FusedCloud | None,
        n: int,
    ) -> dict[str, Array]:
        """``label_lidar``, ``label_lidar_raw`` and ``label_image`` as ``sources`` keeps
        them (``unlabeled`` where the cameras said nothing)."""
        tax, sources = self.taxonomy, self.config.sources
        out: dict[str, Array] = {}
        if has_lidar_model and "lidar" in sources:
            out["label_lidar"] = argmax_labels(lidar)
        if raw is not None:
            out["label_lidar_raw"] = raw
        elif has_lidar_model and "lidar_raw" in sources:  # no adaptation: the same labels
            same = out.get("label_lidar")
            out["label_lidar_raw"] = same if same is not None else argmax_labels(lidar)
        if only is not None:
            image_labels = only.labels.copy()
            image_labels[(only.modalities & _IMAGE_BITS) == 0] = tax.unlabeled_id
            out["label_image"] = image_labels
        elif self.image_source:  # no camera frame for this scan: the cameras said nothing
            out["label_image"] = np.full(n, tax.unlabeled_id, np.uint8)
        return out

    def store(self, labeled: LabeledScan) -> None:
        """The rest of the recipe for a labeled scan, scans in order: map frame, PLY file,
        map update (Eq. 6-13)."""
        synced, fused, extra = labeled.synced, labeled.fused, labeled.extra
        scan = synced.scan
        # 6. The valid points into the map frame, each with the pose at its time (Eq. 1).
        with self.timer.stage("to_map_frame"):
            points, in_map = self.points_in_map(synced)
        # 7. The per-point properties every cloud keeps.
        extra["range"] = point_ranges(scan.xyz).astype(np.float32, copy=False)
        extra["entropy"] = fused.entropy
        extra["modalities"] = fused.modalities
        extra.update(self._lidar_fields(scan))
        self.scan_stamps.append(scan.stamp_ns)
        self.lidar_frames[scan.frame_id] = None
        frame = self._frame(scan, in_map)
        # 8. The semantic MCAP and the PLY file (written on the image path's thread).
        if self.mcap is not None:
            self.mcap.scan(
                scan.stamp_ns,
                frame,
                points=points,
                labels=fused.labels,
                entropy=fused.entropy,
                scores=fused.scores,
                extra=extra,
                sensor_frame=scan.frame_id,
            )
        if self.config.output.clouds:
            self._hand_over_cloud(labeled, points, in_map)
        # 9. The map update: log-space Bayes over the labeled points (Eq. 6-13).
        if self.voxel_map is not None and in_map:
            self._integrate(points, fused, scan.stamp_ns, frame)
        # 10. Counted once stored: a scan whose PLY write is refused (the image path
        #     failed, a full disk) is not stored, and a stored scan whose PLY fails later
        #     is a missing cloud (scans - clouds_written).
        self._count(synced, fused)

    def _hand_over_cloud(self, labeled: LabeledScan, points: F32, in_map: bool) -> None:
        def write() -> None:
            with self.timer.stage("write_cloud"):
                self._write(
                    labeled.index,
                    labeled.synced,
                    points=points,
                    fused=labeled.fused,
                    extra=labeled.extra,
                    in_map=in_map,
                )

        if self.file_writer is None:
            write()
        else:  # the arrays are not changed after this: the map update only reads them
            self.file_writer(write)

    def _integrate(self, points: F32, fused: FusedCloud, stamp_ns: int, frame: str) -> None:
        assert self.voxel_map is not None
        keep = fused.labels != self.taxonomy.unlabeled_id  # the valid points (label)
        self.map_intact = False  # until the update is done: an error would cut it
        with self.timer.stage("mapping"):
            if keep.all():  # usually: no copies of the points and scores
                self.voxel_map.integrate(points, fused.scores, stamp_ns)
            else:
                self.voxel_map.integrate(points[keep], fused.scores[keep], stamp_ns)
        self.map_intact = True
        if self.mcap is not None and self.mcap.map_due(stamp_ns):
            with self.timer.stage("mcap_map"):
                self.mcap.voxel_map(stamp_ns, frame, best_snapshot(self.voxel_map))

    def _lidar_fields(self, scan: LidarScan) -> dict[str, Array]:
        """The LiDAR fields ``output.cloud_fields`` keeps, of those the scan has (``time``:
        int32 ns after the scan stamp; PLY has no 64-bit integers)."""
        found: dict[str, Array | None] = {
            "intensity": scan.intensity,
            "ring": scan.ring,
            "time": None
            if scan.time_offset_ns is None
            else np.clip(scan.time_offset_ns, _INT32.min, _INT32.max).astype(np.int32),
        }
        out: dict[str, Array] = {}
        for name in self.config.output.cloud_fields:
            values = found[name]
            if values is None:
                self.missing_fields.add(name)
            else:
                out[name] = values
        return out

    def _frame(self, scan: LidarScan, in_map: bool) -> str:
        """The frame of a stored scan's points."""
        if in_map and self.trajectory is not None:
            return self.trajectory.frame_id
        return "map" if in_map else scan.frame_id

    def _write(
        self,
        index: int,
        synced: SyncedScan,
        *,
        points: F32,
        fused: FusedCloud,
        extra: dict[str, Array],
        in_map: bool,
    ) -> Path:
        scan = synced.scan
        frame = self._frame(scan, in_map)
        # A labeled scan holds its valid returns only (see label): one vertex per point.
        path = write_labeled_cloud(
            self.run.cloud_path(index, max(scan.stamp_ns, 0)),
            points,
            fused.labels,
            fused.colors,
            scores=fused.scores if self.config.output.cloud_scores else None,
            in_fov=fused.in_fov,
            extra=extra,
            class_names=self.taxonomy.names,
            comments=[f"stamp_ns {scan.stamp_ns}", f"frame_id {frame}"],
        )
        self.counts.clouds_written += 1
        if self._behind is not None:
            self._behind.written(path)
        return path

    def close(self) -> None:
        """The run is over: release the last clouds' pages too."""
        if self._behind is not None:
            self._behind.flush()

    def _count(self, synced: SyncedScan, fused: FusedCloud) -> None:
        c = self.counts
        c.scans += 1
        c.points += int(synced.scan.num_valid)
        c.points_in_fov += int(np.count_nonzero(fused.in_fov))
        c.with_rgb += synced.rgb is not None
        c.with_thermal += synced.thermal is not None
        c.label_histogram += np.bincount(fused.labels, minlength=256)


def _first_frames(
    synced: SyncedScan, fuser: CloudFuser
) -> tuple[ImageFrame | None, ImageFrame | None]:
    """The scan's first RGB and thermal frame, each where the fuser has that camera: the
    frames :meth:`ScanStage._fuse` fuses and :meth:`ScanStage._prefetch` starts."""
    rgb = synced.rgb if "rgb" in fuser.cameras else None
    return rgb, synced.thermal if "thermal" in fuser.cameras else None


def _other_frames(synced: SyncedScan, fuser: CloudFuser) -> Iterator[tuple[SyncedView, ImageFrame]]:
    """The rig's further cameras with a frame near the scan that the fuser has."""
    for view in synced.others:
        if view.image is not None and view.key in fuser.cameras:
            yield view, view.image
