"""``semfuse process``: the whole pipeline over one log, into one run folder.

Pass 1 reads the trajectory, TF and camera models; the LiDAR normalization is adapted on a
few scans spread over the window; pass 2 streams the sensor frames through both
synchronizers into the cloud path (:class:`ScanStage`) and the image path
(:class:`ImageStage`). The run folder gets ``config.yaml`` first and ``run.json`` last; an
interruption (Ctrl-C) or an error still finishes what was done: the clouds written so far,
the videos up to the last frame, the map of the scans so far and a ``run.json`` that says
what happened.

Example::

    summary = process_log("flight.mcap", "runs/flight", ProcessConfig(), ProcessOptions())
    summary.report["outputs"]["clouds"]
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import platform
import queue
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semfuse_cli import __version__
from semfuse_cli.errors import SemfuseError
from semfuse_cli.export import RunFolder, write_json_atomic, write_text_atomic
from semfuse_cli.frames import LidarScan
from semfuse_cli.fusion import CloudFuser, ImageFuser, ImageRig
from semfuse_cli.geometry import CameraModel
from semfuse_cli.logs import Log, open_log
from semfuse_cli.logs.inspect import first_encodings
from semfuse_cli.mapping import SemanticVoxelMap, write_map_ply
from semfuse_cli.mapping.stored import TILES_DIR, TiledMap
from semfuse_cli.mapping.stream import write_map_ply_streamed
from semfuse_cli.models.lidar_input import ChannelStatisticsAccumulator
from semfuse_cli.pipeline.config import ProcessConfig, dump_config
from semfuse_cli.pipeline.context import LogContext, ScanSample, read_context
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.image_stage import ImageStage
from semfuse_cli.pipeline.interrupts import DeferredInterrupt
from semfuse_cli.pipeline.perception import Perception, load_perception
from semfuse_cli.pipeline.resolution import FrameScaler
from semfuse_cli.pipeline.scan_stage import LabeledScan, ScanStage
from semfuse_cli.pipeline.stream import FrameStream
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.pipeline.topics import TopicSelection, select_topics
from semfuse_cli.pipeline.worker import Worker
from semfuse_cli.sync import SyncedImage, SyncedScan, SyncGeometry
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

#: Called after each scan or image with (kind, scans done, scans expected or None).
Progress = Callable[[str, int, int | None], None]

# Pass 1 reads this far past the end of a --end window: the trajectory must cover the last
# scan's sweep and the frames matched to it.
_PASS1_MARGIN_NS = 2_000_000_000
# Jobs each path thread may have waiting. Deeper backlogs let the two paths drift further
# apart than the perception cache reaches (frames then segmented twice; see _Cache).
_BACKLOG = 2
MAP_FILES = {
    "short": "semantic_map_short.ply",
    "long": "semantic_map_long.ply",
    "npz": "semantic_map.npz",
}


@dataclass(frozen=True, slots=True)
class ProcessOptions:
    """Command-line options of one run.

    Attributes:
        max_scans: stop after this many scans (None: all).
        start_s, end_s: the time window, seconds from the log's first message.
        overwrite: replace an earlier run in the output folder.
        parallel: run the cloud path, the image path and the video encoder on threads of
            their own (False: all in one thread, e.g. to profile).
    """

    max_scans: int | None = None
    start_s: float | None = None
    end_s: float | None = None
    overwrite: bool = False
    parallel: bool = True

    def __post_init__(self) -> None:
        if self.max_scans is not None and self.max_scans < 1:
            raise PipelineError(f"--max-scans must be >= 1, got {self.max_scans}.")
        for name in ("start_s", "end_s"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise PipelineError(f"--{name[:-2]} must be >= 0 seconds, got {value}.")
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise PipelineError(f"--end ({self.end_s} s) must be after --start ({self.start_s} s).")


@dataclass(slots=True)
class RunSummary:
    """What a run did: its folder, the run report (``run.json``) and the notes."""

    run: RunFolder
    report: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    interrupted: bool = False


def process_log(
    log_path: str | Path | list[Path],
    out_dir: str | Path,
    config: ProcessConfig | None = None,
    options: ProcessOptions | None = None,
    *,
    progress: Progress | None = None,
    taxonomy: Taxonomy | None = None,
) -> RunSummary:
    """Run the whole pipeline over a log (see the module doc).

    Raises:
        SemfuseError: bad input (the log, the topics, a model, the config); the run folder
            then holds what was finished and a ``run.json`` with the error.
        KeyboardInterrupt: never; an interrupt ends the run early (``interrupted``).
    """
    cfg = config or ProcessConfig()
    opts = options or ProcessOptions()
    tax = taxonomy or load_taxonomy()

    def reopen(first_pass: bool = True) -> Log:
        # Pass 1 reads small topics: only as much of each MCAP chunk as holds them, and
        # checks the CRCs of the chunks it reads whole; pass 2 checks every chunk it reads.
        return open_log(log_path, mcap_library=True, partial_chunks=first_pass)

    # OpenCV calls on one thread each: the run's own threads keep both cores busy, and
    # OpenCV's pool on top cost 5-6 % more CPU (and wall) on the benchmark flight.
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with open_log(log_path, mcap_library=True, partial_chunks=True) as log:
            return _Run(log, cfg, opts, tax, progress, reopen=reopen).execute(out_dir)
    finally:
        cv2.setNumThreads(threads)


class _Run:
    def __init__(
        self,
        log: Log,
        config: ProcessConfig,
        options: ProcessOptions,
        taxonomy: Taxonomy,
        progress: Progress | None,
        *,
        reopen: Callable[[bool], Log] | None = None,
    ) -> None:
        self.log = log
        # More handles of the log: pass 1 reads its two halves at once, and pass 2 reads
        # chunks pass 1 has checked already, without their CRCs.
        self.reopen = reopen
        self.config = config
        self.options = options
        self.taxonomy = taxonomy
        self.progress = progress
        self.timer = StageTimer()
        self.notes: list[str] = []
        self.report: dict[str, Any] = {}

    # ----------------------------------------------------------------------- set-up
    def _window(self) -> tuple[int | None, int | None]:
        first = self.log.start_ns
        o = self.options
        if first is None:
            raise PipelineError(f"{self.log.name} holds no messages; nothing to process.")
        start = first + int(o.start_s * 1e9) if o.start_s is not None else None
        end = first + int(o.end_s * 1e9) if o.end_s is not None else None
        return start, end

    def _select(self) -> TopicSelection:
        topics = self.log.topics
        images = [t for t, s in topics.items() if s.msgtype.endswith("/Image")]
        with self.timer.stage("select_topics"):
            encodings = first_encodings(self.log, images)
            selection = select_topics(topics, encodings, self.config.topics)
        self.notes.extend(selection.skipped)
        if selection.lidar is None and selection.rgb is None:
            raise PipelineError(
                f"{self.log.name} has neither a LiDAR (PointCloud2) nor an RGB image topic "
                "semfuse can use; `semfuse info` lists its topics, and topics.lidar / "
                "topics.rgb in the config name them."
            )
        return selection

    def _adaptation_sample(
        self,
        perception: Perception,
        selection: TopicSelection,
        start: int | None,
        end: int | None,
    ) -> tuple[ScanSample | None, ChannelStatisticsAccumulator | None]:
        """The LiDAR scans pass 1 hands to the adaptation: ``models.adaptation_scans``
        spread evenly over the window (paper Sec. IV-B: statistics of the log itself)."""
        model, wanted = perception.lidar_raw, self.config.models.adaptation_scans
        if model is None or selection.lidar is None or wanted == 0:
            return None, None
        acc = ChannelStatisticsAccumulator(model.spec.channels)
        expected = self._expected_scans(selection, start, end, limit=False) or 1
        timer = self.timer

        def add(scan: LidarScan) -> None:
            with timer.stage("lidar_adaptation"):
                acc.add(model.range_image(scan))

        step = max(1, expected // wanted)
        return ScanSample(wanted, step, add, start, end), acc

    def _cameras(
        self, ctx: LogContext, perception: Perception
    ) -> tuple[CameraModel | None, CameraModel | None]:
        rectified = self.config.fusion.cloud.rectified
        rgb = thermal = None
        if ctx.rgb_info is not None:
            rgb = CameraModel.from_camera_info(ctx.rgb_info, rectified)
        if ctx.thermal_info is not None and perception.thermal_det is not None:
            thermal = CameraModel.from_camera_info(ctx.thermal_info, rectified)
        return rgb, thermal

    # ----------------------------------------------------------------------- the run
    def execute(self, out_dir: str | Path) -> RunSummary:
        cfg, timer = self.config, self.timer
        selection = self._select()
        start, end = self._window()
        available = {k for k in ("lidar", "rgb", "thermal") if getattr(selection, k)}
        perception, model_notes = load_perception(cfg.models, self.taxonomy, available, timer)
        self.notes.extend(model_notes)
        sample, statistics = self._adaptation_sample(perception, selection, start, end)
        with timer.stage("pass1_context"), contextlib.ExitStack() as stack:
            second = stack.enter_context(self.reopen(True)) if self.reopen is not None else None
            # From the start (static TF is latched there) to just past the window.
            until = None if end is None else end + _PASS1_MARGIN_NS
            ctx = read_context(
                self.log, selection, cfg.geometry, sample, window=(None, until), second=second
            )
        if statistics is not None:
            if statistics.count:
                perception.adapt(statistics.result())
            else:
                self.notes.append("lidar adaptation: no valid scan in the window; raw only")
        rgb_scale = FrameScaler(cfg.resolution.rgb_max_width)
        thermal_scale = FrameScaler(cfg.resolution.thermal_max_width)
        reductions = {"rgb": rgb_scale.jpeg_reduction(ctx.rgb_info)} if ctx.rgb_info else {}
        ctx = dataclasses.replace(
            ctx,
            rgb_info=rgb_scale.info(ctx.rgb_info) if ctx.rgb_info else None,
            thermal_info=thermal_scale.info(ctx.thermal_info) if ctx.thermal_info else None,
        )
        self.notes.extend(ctx.notes)
        run = RunFolder(out_dir, overwrite=self.options.overwrite)
        write_text_atomic(run.file("config.yaml"), dump_config(cfg))
        rgb_cam, thermal_cam = self._cameras(ctx, perception)
        traj = ctx.trajectory
        fuser = None
        if traj is not None and selection.lidar is not None:
            fuser = CloudFuser(
                cfg.fusion.cloud,
                self.taxonomy,
                traj,
                ctx.tf,
                rgb_camera=rgb_cam if perception.rgb_seg or perception.rgb_det else None,
                thermal_camera=thermal_cam,
            )
        elif selection.lidar is not None:
            self.notes.append(
                "no odometry: clouds stay in the LiDAR frame, without camera fusion or map"
            )
        voxel_map = None
        if cfg.output.map and fuser is not None:
            # Tiles far from the vehicle go to map/tiles (only on long flights).
            voxel_map = SemanticVoxelMap(
                self.taxonomy.num_classes, cfg.mapping, spill_dir=run.map_dir / TILES_DIR
            )
        scans = ScanStage(
            cfg,
            self.taxonomy,
            perception,
            fuser=fuser,
            trajectory=traj,
            run=run,
            voxel_map=voxel_map,
            timer=timer,
        )
        image_fuser = rig = None
        if rgb_cam is not None and perception.rgb_seg is not None:
            image_fuser = ImageFuser(cfg.fusion.image, self.taxonomy, rgb_cam, thermal_cam)
            if traj is not None:
                rig = ImageRig(
                    traj, ctx.tf, rgb_cam.frame_id, thermal_cam.frame_id if thermal_cam else None
                )
        images = ImageStage(
            cfg.output,
            self.taxonomy,
            perception,
            fuser=image_fuser,
            rig=rig,
            run=run,
            timer=timer,
        )
        geometry = SyncGeometry(traj, ctx.tf, ctx.camera_infos or None)
        handles = contextlib.ExitStack()
        log = handles.enter_context(self.reopen(False)) if self.reopen is not None else self.log
        stream = FrameStream(
            log,
            selection,
            cfg.sync,
            geometry,
            image_path=selection.rgb is not None,
            timer=timer,
            scalers={"rgb": rgb_scale, "depth": rgb_scale, "thermal": thermal_scale},
            jpeg_reduction=reductions,
        )
        self._describe(selection, ctx, perception, start, end)
        interrupted = False
        error: SemfuseError | None = None
        expected = self._expected_scans(selection, start, end)
        # The cloud path's models and fusion, and the image path (fusion, overlays, videos)
        # each run on a thread of their own (in order). This thread reads and decodes the
        # log and stores the labeled scans (map frame, map update) between messages; their
        # PLY files are written on the image path's thread, which has time to spare. Three
        # threads, not five, spend less of the two cores handing the GIL around.
        inline = not self.options.parallel
        cloud_path = Worker("cloud-path", max_pending=_BACKLOG, inline=inline)
        image_path = Worker("image-path", max_pending=_BACKLOG, inline=inline)
        scans.file_writer = image_path.submit
        labeled: queue.SimpleQueue[LabeledScan] = queue.SimpleQueue()
        guard = handles.enter_context(DeferredInterrupt())

        def store_ready() -> None:
            # The scans the cloud path finished, in order; a Ctrl-C waits for each to be
            # stored whole. At most the cloud path's backlog waits here.
            while True:
                try:
                    ready = labeled.get_nowait()
                except queue.Empty:
                    return
                with guard.critical():
                    scans.store(ready)
                self._tick("scan", scans.counts.scans, expected)

        def settle() -> None:
            # However the loop ended: the cloud path's last scans stored (a second Ctrl-C
            # stops that between two scans), then the image path's last frames and files.
            cloud_path.drain(raise_errors=False)
            try:
                store_ready()
            finally:
                image_path.drain(raise_errors=False)

        def scan_job(index: int, synced: SyncedScan) -> None:
            labeled.put(scans.label(index, synced))

        def image_job(synced: SyncedImage) -> None:
            images.process(synced)
            self._tick("image", scans.counts.scans, expected)

        submitted = 0
        try:
            try:
                for kind, item in stream.events(start, end, lazy=True):
                    store_ready()
                    if kind == "scan":
                        assert isinstance(item, SyncedScan)
                        synced = stream.resolve_scan(item)
                        cloud_path.submit(functools.partial(scan_job, submitted, synced))
                        submitted += 1
                        if self.options.max_scans and submitted >= self.options.max_scans:
                            break
                    else:
                        assert isinstance(item, SyncedImage)
                        if images.wants(item):
                            image = stream.resolve_image(item)
                            if image is not None:
                                image_path.submit(functools.partial(image_job, image))
            finally:
                settle()
            first = cloud_path.error or image_path.error
            if first is not None:
                raise first
        except KeyboardInterrupt:
            interrupted = True
            self.notes.append("interrupted (Ctrl-C): the outputs hold the scans finished so far")
        except SemfuseError as err:
            error = err
        finally:
            handles.close()
        self._finish(
            run,
            stream,
            scans=scans,
            images=images,
            voxel_map=voxel_map,
            interrupted=interrupted,
            error=error,
        )
        if error is not None:
            raise error
        return RunSummary(run, self.report, self.notes, interrupted)

    def _expected_scans(
        self, selection: TopicSelection, start: int | None, end: int | None, limit: bool = True
    ) -> int | None:
        if selection.lidar is None:
            return None
        total = self.log.topics[selection.lidar].count
        first, last = self.log.start_ns, self.log.end_ns
        if first is not None and last is not None and last > first and (start or end):
            lo, hi = start or first, end or last
            total = int(np.ceil(total * max(0, min(hi, last) - max(lo, first)) / (last - first)))
        if limit and self.options.max_scans:
            total = min(total, self.options.max_scans)
        return total

    def _tick(self, kind: str, done: int, expected: int | None) -> None:
        if self.progress is not None:
            self.progress(kind, done, expected)

    def _describe(
        self,
        selection: TopicSelection,
        ctx: LogContext,
        perception: Perception,
        start: int | None,
        end: int | None,
    ) -> None:
        paths = getattr(self.log, "paths", None)
        self.report.update(
            {
                "semfuse": __version__,
                "versions": _versions(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "input": {
                    "log": self.log.name,
                    "files": [str(p) for p in paths] if paths else [self.log.name],
                    "start_ns": self.log.start_ns,
                    "end_ns": self.log.end_ns,
                    "window_start_ns": start,
                    "window_end_ns": end,
                    "max_scans": self.options.max_scans,
                },
                "topics": selection.as_dict(),
                "context": {
                    "odometry_poses": ctx.poses,
                    "trajectory": ctx.trajectory is not None,
                    "rgb_camera": ctx.rgb_info.frame_id if ctx.rgb_info else None,
                    "thermal_camera": ctx.thermal_info.frame_id if ctx.thermal_info else None,
                },
                "models": dict(perception.names),
                "sources": list(self.config.sources),
            }
        )
        stats = perception.adaptation
        if stats is not None:
            lidar = perception.lidar_raw
            self.report["lidar_adaptation"] = {
                "adapted_channels": list(lidar.spec.adapt_channels) if lidar else [],
                "channels": list(stats.channels),
                "mean": [round(float(v), 5) for v in stats.mean],
                "std": [round(float(v), 5) for v in stats.std],
                "pixels": int(stats.count),
            }

    # ----------------------------------------------------------------------- finish
    def _finish(
        self,
        run: RunFolder,
        stream: FrameStream,
        *,
        scans: ScanStage,
        images: ImageStage,
        voxel_map: SemanticVoxelMap | None,
        interrupted: bool,
        error: SemfuseError | None,
    ) -> None:
        outputs: dict[str, Any] = {}
        scans.close()
        try:
            outputs["videos"] = images.close()
        except SemfuseError as err:
            self.notes.append(f"videos: {err}")
            images.abort()
        if voxel_map is not None and voxel_map.num_scans:
            with self.timer.stage("write_map"):
                outputs["map"] = self._write_map(run, voxel_map)
        c, ic = scans.counts, images.counts
        outputs["clouds"] = c.clouds_written
        outputs["clouds_dir"] = str(run.clouds_dir)
        sync: dict[str, Any] = {}
        if stream.scan_sync is not None:
            sync["scan"] = stream.scan_sync.diagnostics().to_dict()
        if stream.image_sync is not None:
            sync["image"] = stream.image_sync.diagnostics().to_dict()
        labels = {
            self.taxonomy.names[i]: int(n)
            for i, n in enumerate(c.label_histogram[: self.taxonomy.num_classes])
            if n
        }
        self.report.update(
            {
                "counts": {
                    "messages": dict(stream.stats.messages),
                    "undecodable": dict(stream.stats.undecodable),
                    "scans": c.scans,
                    "valid_points": c.points,
                    "points_in_camera_fov": c.points_in_fov,
                    "scans_with_rgb": c.with_rgb,
                    "scans_with_thermal": c.with_thermal,
                    "rgb_frames_matched": ic.frames_seen,
                    "image_frames_processed": ic.frames,
                    "image_frames_with_depth": ic.with_depth,
                    "image_frames_with_thermal": ic.with_thermal,
                    "image_frames_smoothed": ic.smoothed,
                    "fused_labels": labels,
                },
                "sync": sync,
                "timing_ms": self.timer.summary(),
                "load": self.timer.load({"scans": c.scans, "image_frames": ic.frames}),
                "outputs": outputs,
                "notes": list(self.notes),
                "interrupted": interrupted,
                "error": str(error) if error is not None else None,
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
        )
        if stream.stats.first_error:
            self.report["counts"]["first_decode_error"] = stream.stats.first_error
        write_json_atomic(run.file("run.json"), self.report)

    def _write_map(self, run: RunFolder, voxel_map: SemanticVoxelMap) -> dict[str, Any]:
        cfg = self.config.mapping
        horizons = ["short"] if cfg.horizon_scans > 0 else []
        if cfg.eviction == "fold":
            horizons.append("long")
        if voxel_map.spilled:
            return self._write_tiled_map(run, voxel_map, horizons)
        files: dict[str, Any] = {}
        colors = self.taxonomy.colors
        for horizon in horizons:
            snap = voxel_map.snapshot(horizon)  # type: ignore[arg-type]
            path = run.map_path(MAP_FILES[horizon])
            write_map_ply(snap, path, colors=colors)
            files[horizon] = {"file": str(path), "voxels": int(snap.labels.shape[0])}
        npz = run.map_path(MAP_FILES["npz"])
        voxel_map.save_npz(npz)
        files["npz"] = str(npz)
        files["voxels"] = voxel_map.num_voxels
        files["bytes"] = voxel_map.nbytes
        files["bytes_per_voxel"] = voxel_map.bytes_per_voxel
        return files

    def _write_tiled_map(
        self, run: RunFolder, voxel_map: SemanticVoxelMap, horizons: list[str]
    ) -> dict[str, Any]:
        """A map that spilled: its tiles and manifest in map/tiles, the PLY files streamed
        from them (no single npz; `semfuse export map --format npz` writes one)."""
        files: dict[str, Any] = {"tiles": str(voxel_map.save_tiles())}
        source = TiledMap.open(run.map_dir / TILES_DIR)
        for horizon in horizons:
            path = run.map_path(MAP_FILES[horizon])
            count = write_map_ply_streamed(
                source,
                path,
                horizon=horizon,  # type: ignore[arg-type]
                colors=self.taxonomy.colors,
            )
            files[horizon] = {"file": str(path), "voxels": count}
        source.close()
        files["voxels"] = voxel_map.num_voxels
        files["bytes"] = voxel_map.nbytes
        files["bytes_per_voxel"] = voxel_map.bytes_per_voxel
        files["spill"] = voxel_map.spill_stats
        return files


def _versions() -> dict[str, str]:
    import cv2
    import onnxruntime

    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": np.__version__,
        "onnxruntime": onnxruntime.__version__,
        "opencv": cv2.__version__,
    }
