"""``semfuse process``: the whole pipeline over one log, into one run folder.

Pass 1 reads the trajectory, TF and camera models; the LiDAR normalization is adapted on a
few scans spread over the window; pass 2 streams the sensor frames through both
synchronizers into the cloud path (:class:`ScanStage`) and the image path
(:class:`ImageStage`). Everything that can be checked before (the topics, the models,
TF, the camera infos, the fusers' config) is, before the run folder is created: a bad
input creates nothing. The folder then gets ``config.yaml`` first and ``run.json`` last,
with a ``status``: ``complete``; ``interrupted`` (SIGINT, SIGTERM, SIGHUP) or ``failed``
(any error) still finish what was done: the clouds written so far, the videos up to the
last frame, the map of the scans so far, and ``run.json`` says what that was. A run that
goes to its end but drops most of its scans, or labels no point, fails too (``drops``).
Every run also gets the trajectory at the scan stamps (TUM and KITTI),
``image_frames.json`` and ``report.html``; with ``output.mcap``, ``semantic.mcap``.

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
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semfuse_cli import __version__
from semfuse_cli.errors import SemfuseError
from semfuse_cli.export import (
    PoseTrack,
    RunFolder,
    SemanticMcapWriter,
    check_inputs_outside,
    write_json_atomic,
    write_text_atomic,
    write_trajectory,
)
from semfuse_cli.export.report_html import REPORT_FILE, build_report_html, write_report_html
from semfuse_cli.frames import LidarScan
from semfuse_cli.fusion import CloudFuser, ImageRig
from semfuse_cli.geometry import TfTree, Trajectory
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.logs import Log, open_log
from semfuse_cli.logs.decode.bounds import ImageBounds
from semfuse_cli.logs.inspect import first_encodings, header_samples
from semfuse_cli.mapping import SemanticVoxelMap, VoxelSnapshot, write_map_ply
from semfuse_cli.mapping.stored import TILES_DIR, TiledMap
from semfuse_cli.mapping.stream import write_map_ply_streamed
from semfuse_cli.models.lidar_input import ChannelStatisticsAccumulator
from semfuse_cli.pipeline.config import ProcessConfig, dump_config
from semfuse_cli.pipeline.context import (
    LogContext,
    ScanSample,
    deskew_status,
    first_scan,
    read_context,
)
from semfuse_cli.pipeline.drops import DropReport, RunFacts, run_problem, tally_drops
from semfuse_cli.pipeline.errors import PipelineError, RunQualityError, UnexpectedError
from semfuse_cli.pipeline.image_stage import ImageCounts, ImageFusers, ImageStage
from semfuse_cli.pipeline.interrupts import DeferredInterrupt, Interrupted
from semfuse_cli.pipeline.mcap_stream import McapStream, sensor_extrinsics
from semfuse_cli.pipeline.perception import Perception, load_perception
from semfuse_cli.pipeline.resolution import FrameScaler, image_bounds
from semfuse_cli.pipeline.scan_stage import LabeledScan, ScanCounts, ScanStage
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
# --start / --end beyond this (about 30 years) cannot be a time in a log; it also keeps
# the window's nanoseconds inside int64.
_MAX_WINDOW_S = 1e9
# Jobs each path thread may have waiting. Deeper backlogs let the two paths drift further
# apart than the perception cache reaches (frames then segmented twice; see _Cache).
_BACKLOG = 2
MAP_FILES = {
    "short": "semantic_map_short.ply",
    "long": "semantic_map_long.ply",
    "npz": "semantic_map.npz",
}
MCAP_FILE = "semantic.mcap"


@dataclass(frozen=True, slots=True)
class ProcessOptions:
    """Command-line options of one run.

    Attributes:
        max_scans: stop after this many scans (None: all).
        start_s, end_s: the time window, seconds from the log's first message.
        overwrite: replace an earlier run in the output folder.
        skip_corrupt: read a damaged log up to the damage instead of failing.
        parallel: run the cloud path, the image path and the video encoder on threads of
            their own (False: all in one thread, e.g. to profile).
        keep_s: the part of the window that is kept, seconds from the log's first message
            (None: open): scans and RGB frames stamped before it only warm up (frames are
            fused, nothing is stored, mapped or written), those from its end on are
            skipped; one time window of ``process --workers`` (semfuse_cli/batch/windows.py).
        adaptation_s: the part of the log whose scans the LiDAR adaptation samples, seconds
            from its first message (None: the run's window); a flight's time windows all
            sample the flight's, as one process does.
    """

    max_scans: int | None = None
    start_s: float | None = None
    end_s: float | None = None
    overwrite: bool = False
    skip_corrupt: bool = False
    parallel: bool = True
    keep_s: tuple[float | None, float | None] = (None, None)
    adaptation_s: tuple[float | None, float | None] | None = None

    def __post_init__(self) -> None:
        if self.max_scans is not None and self.max_scans < 1:
            raise PipelineError(f"--max-scans must be >= 1, got {self.max_scans}.")
        for name in ("start_s", "end_s"):
            value = getattr(self, name)
            if value is not None and not 0 <= value <= _MAX_WINDOW_S:
                raise PipelineError(
                    f"--{name[:-2]} must be a number of seconds from 0 to {_MAX_WINDOW_S:.0e} "
                    f"(from the log's start), got {value}."
                )
        if self.start_s is not None and self.end_s is not None and self.end_s <= self.start_s:
            raise PipelineError(f"--end ({self.end_s} s) must be after --start ({self.start_s} s).")


@dataclass(slots=True)
class RunSummary:
    """What a run did: its folder, the run report (``run.json``), the notes and what it
    dropped."""

    run: RunFolder
    report: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    interrupted: bool = False
    drops: DropReport = field(default_factory=DropReport)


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
        SemfuseError: bad input (the log, the topics, a model, the config): before the run
            folder exists when it can be found then, else with the folder holding what was
            finished and a ``run.json`` with ``status: failed`` and the error. Also a run
            that dropped most of its scans or labeled no point (:class:`RunQualityError`),
            and any other exception once the folder exists, as :class:`UnexpectedError`.
        KeyboardInterrupt: only before the run folder exists (:class:`Interrupted` for
            SIGTERM and SIGHUP); after that a signal ends the run early (``interrupted``).
    """
    cfg = config or ProcessConfig()
    opts = options or ProcessOptions()
    tax = taxonomy or load_taxonomy()
    inputs: Sequence[str | Path] = [log_path] if isinstance(log_path, str | Path) else log_path
    check_inputs_outside(out_dir, inputs)  # before any work; RunFolder checks it again

    def reopen(first_pass: bool = True) -> Log:
        # Pass 1 reads small topics: only as much of each MCAP chunk as holds them, and
        # checks the CRCs of the chunks it reads whole; pass 2 checks every chunk it reads.
        return open_log(
            log_path,
            mcap_library=True,
            partial_chunks=first_pass,
            skip_corrupt=opts.skip_corrupt,
        )

    # OpenCV calls on one thread each: the run's own threads keep both cores busy, and
    # OpenCV's pool on top cost 5-6 % more CPU (and wall) on the benchmark flight.
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        with reopen(True) as log:
            run = _Run(log, cfg, opts, tax, progress, reopen=reopen, inputs=inputs)
            return run.execute(out_dir)
    finally:
        cv2.setNumThreads(threads)


@dataclass(slots=True, eq=False)
class _Parts:
    """What a run builds from the log and the config before its folder exists."""

    selection: TopicSelection
    ctx: LogContext
    perception: Perception
    window: tuple[int | None, int | None]
    fuser: CloudFuser | None
    voxel_map: SemanticVoxelMap | None
    image_fuser: ImageFusers | None
    rig: ImageRig | None
    stream: FrameStream


@dataclass(slots=True, eq=False)
class _Stages:
    """The two paths of a run, writing into its folder."""

    scans: ScanStage
    images: ImageStage
    no_valid_points: int = 0  # scans dropped before the cloud path: no valid return
    mcap: McapStream | None = None


@dataclass(slots=True)
class _Ending:
    """How a run ended: ``run.json``'s ``status`` (``complete``, ``interrupted`` or
    ``failed``), the first error, the signal, and errors that came after the first."""

    status: str = "complete"
    error: BaseException | None = None
    signal: str | None = None
    later_errors: list[str] = field(default_factory=list)

    def interrupt(self, err: KeyboardInterrupt) -> None:
        self.status = "interrupted"
        self.signal = err.signal_name if isinstance(err, Interrupted) else "SIGINT"

    def fail(self, err: BaseException) -> None:
        if self.error is None:
            self.status, self.error = "failed", err
        else:
            self.later_errors.append(_describe_error(err))

    def as_report(self) -> dict[str, Any]:
        err = self.error
        out: dict[str, Any] = {
            "interrupted": self.signal is not None,
            "signal": self.signal,
            "error": _describe_error(err) if err is not None else None,
        }
        if err is not None and not isinstance(err, SemfuseError):
            out["traceback"] = traceback.format_exception(err)
        if self.later_errors:
            out["later_errors"] = list(self.later_errors)
        return out


def _describe_error(err: BaseException) -> str:
    if isinstance(err, SemfuseError):
        return str(err)
    return f"{type(err).__name__}: {err}"


def _raised(err: BaseException, run: RunFolder) -> BaseException:
    """The error a failed run raises: its own when semfuse raised it on purpose (or it is
    no ``Exception``, e.g. ``SystemExit``), an :class:`UnexpectedError` otherwise."""
    if isinstance(err, RunQualityError):  # its outputs are worth a look
        return RunQualityError(
            f"{err} The run folder {run.root} keeps what it made (run.json: status failed)."
        )
    if isinstance(err, SemfuseError) or not isinstance(err, Exception):
        return err
    return UnexpectedError(
        f"unexpected {_describe_error(err)}. This is a bug in semfuse; please report it "
        f"with {run.file('run.json')}, which holds the traceback."
    )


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
        inputs: Sequence[str | Path] = (),
    ) -> None:
        self.log = log
        self.inputs = inputs
        self.pass2_log: Log | None = None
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
        self._snapshot: VoxelSnapshot | None = None  # the map the report pictures
        self._track: PoseTrack | None = None  # the poses of the trajectory files
        self._tf: TfTree | None = None
        self._camera_frames: list[str] = []
        self.drops = DropReport()
        self._camera_models: dict[str, CameraModels] = {}
        self._deskew: dict[str, object] = {}

    # ----------------------------------------------------------------------- set-up
    def _window(self) -> tuple[int | None, int | None]:
        first = self.log.start_ns
        o = self.options
        if first is None:
            raise PipelineError(f"{self.log.name} holds no messages; nothing to process.")
        start = first + int(o.start_s * 1e9) if o.start_s is not None else None
        end = first + int(o.end_s * 1e9) if o.end_s is not None else None
        last = self.log.end_ns
        if start is not None and last is not None and start > last:
            raise PipelineError(
                f"--start {o.start_s:g} s is after the log's end ({(last - first) / 1e9:.1f} s "
                f"from its start); nothing to process. Choose a start within the log."
            )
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
                "semfuse can use; `semfuse info` lists its topics and their roles, and "
                "--topic lidar=TOPIC or --topic rgb=TOPIC names one."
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
        if self.options.adaptation_s is not None:
            base, (lo, hi) = self.log.start_ns or 0, self.options.adaptation_s
            start = None if lo is None else base + int(lo * 1e9)
            end = None if hi is None else base + int(hi * 1e9)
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
    ) -> tuple[CameraModels | None, CameraModels | None]:
        """The camera models of the RGB and (with a thermal detector) the thermal camera,
        one per calibration the log has."""
        rectified = self.config.fusion.cloud.rectified
        rgb = thermal = None
        if ctx.rgb_calibration is not None:
            rgb = CameraModels(ctx.rgb_calibration, rectified)
        if ctx.thermal_calibration is not None and perception.thermal_det is not None:
            thermal = CameraModels(ctx.thermal_calibration, rectified)
        return rgb, thermal

    # ----------------------------------------------------------------------- the run
    def execute(self, out_dir: str | Path) -> RunSummary:
        # SIGINT, SIGTERM and SIGHUP stop the run from here on (pipeline/interrupts.py);
        # before the folder exists that leaves nothing behind.
        with DeferredInterrupt() as guard, contextlib.ExitStack() as handles:
            parts = self._prepare(handles)
            ending = _Ending()
            stages: _Stages | None = None
            made: RunFolder | None = None
            try:
                # A signal while the folder is made waits for it: the run then ends
                # interrupted, with a run.json (raised at the block's end, in this try).
                with guard.critical():
                    made = RunFolder(out_dir, overwrite=self.options.overwrite, inputs=self.inputs)
                run = made
                # The topics this run used, frozen: a rerun from config.yaml reads the same.
                frozen = self.config.with_overrides(topics=parts.selection.as_config())
                write_text_atomic(run.file("config.yaml"), dump_config(frozen))
                stages = self._stages(run, parts)
                self._stream(parts, stages, guard)
            except KeyboardInterrupt as err:
                if made is None:
                    raise  # before the folder: nothing was made
                ending.interrupt(err)
                self.notes.append(
                    f"interrupted ({ending.signal}): the outputs hold the scans finished so far"
                )
            except BaseException as err:  # written into run.json, then raised (below)
                if made is None:
                    raise  # the folder was refused (or could not be made): nothing to say
                ending.fail(err)
            run = made
            try:
                with guard.critical():  # the final writes are not cut: they end the run
                    handles.close()  # the log
                    damage = (self.pass2_log and self.pass2_log.damage) or self.log.damage
                    if damage:
                        self.notes.append(f"damaged log: read up to the damage ({damage})")
                    self._finish(run, parts, stages, ending)
            except KeyboardInterrupt:
                pass  # it came while the outputs were finished; they were, whole
        if ending.error is not None:
            raised = _raised(ending.error, run)
            if raised is ending.error:
                raise raised
            raise raised from ending.error
        interrupted = ending.status == "interrupted"
        return RunSummary(run, self.report, self.notes, interrupted, self.drops)

    def _prepare(self, handles: contextlib.ExitStack) -> _Parts:
        """Everything a run needs from the log and the config, checked before the run
        folder exists: a bad input (no TF to a camera, a NaN CameraInfo, an unknown class
        in the config) fails here and creates nothing."""
        cfg = self.config
        cfg.mapping.check_classes(self.taxonomy.num_classes, any_policy=True)
        selection = self._select()
        start, end = self._window()
        available = {k for k in ("lidar", "rgb", "thermal") if getattr(selection, k)}
        perception, model_notes = load_perception(cfg.models, self.taxonomy, available, self.timer)
        self.notes.extend(model_notes)
        ctx, scalers, reductions, bounds = self._context(selection, perception, start, end)
        fuser, voxel_map, image_fuser, rig = self._fusers(selection, ctx, perception)
        geometry = SyncGeometry(ctx.trajectory, ctx.tf, ctx.camera_infos or None)
        log = handles.enter_context(self.reopen(False)) if self.reopen is not None else self.log
        self.pass2_log = log
        stream = FrameStream(
            log,
            selection,
            cfg.sync,
            geometry,
            image_path=selection.rgb is not None,
            timer=self.timer,
            scalers=scalers,
            jpeg_reduction=reductions,
            bounds=bounds,
        )
        self._describe(selection, ctx, perception, start, end)
        return _Parts(
            selection, ctx, perception, (start, end), fuser, voxel_map, image_fuser, rig, stream
        )

    def _context(
        self, selection: TopicSelection, perception: Perception, start: int | None, end: int | None
    ) -> tuple[LogContext, dict[str, FrameScaler], dict[str, int], ImageBounds]:
        """Pass 1 (trajectory, TF, camera infos, the LiDAR adaptation), with the camera
        infos scaled to the processing resolution; the frame scalers, JPEG reductions and
        the sizes the frames may declare (the native ones)."""
        cfg = self.config
        sample, statistics = self._adaptation_sample(perception, selection, start, end)
        with self.timer.stage("pass1_context"), contextlib.ExitStack() as stack:
            sensors = [
                t
                for t in (selection.lidar, selection.rgb, selection.thermal, selection.odometry)
                if t is not None
            ]
            headers = header_samples(self.log, sensors)
            self._deskew, note = deskew_status(
                first_scan(self.log, selection.lidar), selection.lidar, cfg.fusion.cloud.deskew
            )
            if note is not None:
                self.notes.append(note)
            second = stack.enter_context(self.reopen(True)) if self.reopen is not None else None
            # From the start (static TF is latched there) to just past the window.
            until = None if end is None else end + _PASS1_MARGIN_NS
            if sample is not None and until is not None:  # and the adaptation's scans
                until = None if sample.end_ns is None else max(until, sample.end_ns)
            ctx = read_context(
                self.log,
                selection,
                cfg.geometry,
                sample,
                window=(None, until),
                second=second,
                headers=headers,
            )
        if statistics is not None:
            if statistics.count:
                perception.adapt(statistics.result())
            else:
                self.notes.append("lidar adaptation: no valid scan in the window; raw only")
        bounds = image_bounds(cfg.resolution, ctx.camera_infos, ctx.calibrations)  # native
        rgb_scale = FrameScaler(cfg.resolution.rgb_max_width)
        thermal_model = perception.thermal_det
        thermal_scale = FrameScaler(
            cfg.resolution.thermal_width(thermal_model.spec.width if thermal_model else None)
        )
        reductions = {}
        if ctx.rgb_calibration is not None and len(ctx.rgb_calibration.sizes) == 1:
            reductions["rgb"] = rgb_scale.jpeg_reduction(ctx.rgb_calibration.first)
        rgb_cal, thermal_cal = ctx.rgb_calibration, ctx.thermal_calibration
        ctx = dataclasses.replace(
            ctx,
            rgb_info=rgb_scale.info(ctx.rgb_info) if ctx.rgb_info else None,
            thermal_info=thermal_scale.info(ctx.thermal_info) if ctx.thermal_info else None,
            rgb_calibration=rgb_cal.map(rgb_scale.info) if rgb_cal else None,
            thermal_calibration=thermal_cal.map(thermal_scale.info) if thermal_cal else None,
        )
        self.notes.extend(ctx.notes)
        scalers = {"rgb": rgb_scale, "depth": rgb_scale, "thermal": thermal_scale}
        return ctx, scalers, reductions, bounds

    def _fusers(
        self, selection: TopicSelection, ctx: LogContext, perception: Perception
    ) -> tuple[CloudFuser | None, SemanticVoxelMap | None, ImageFusers | None, ImageRig | None]:
        """The cloud fuser and the map (with a LiDAR; a static rig's trajectory is
        constant), the image fusers and their rig (with an RGB camera and its
        segmentation)."""
        cfg = self.config
        rgb_cams, thermal_cams = self._cameras(ctx, perception)
        rgb_cam = rgb_cams.first if rgb_cams is not None else None
        thermal_cam = thermal_cams.first if thermal_cams is not None else None
        self._tf = ctx.tf
        self._camera_frames = [c.frame_id for c in (rgb_cam, thermal_cam) if c is not None]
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
            self.notes.append("no frame to put the rig's base at: clouds stay in the LiDAR frame")
        voxel_map = None
        if cfg.output.map and fuser is not None:
            voxel_map = SemanticVoxelMap(self.taxonomy.num_classes, cfg.mapping)
        image_fusers = rig = None
        if rgb_cams is not None and perception.rgb_seg is not None:
            image_fusers = ImageFusers(cfg.fusion.image, self.taxonomy, rgb_cams, thermal_cams)
            if traj is not None:
                rig = ImageRig(
                    traj,
                    ctx.tf,
                    rgb_cams.first.frame_id,
                    thermal_cam.frame_id if thermal_cam else None,
                )
        self._camera_models = {
            kind: cams for kind, cams in (("rgb", rgb_cams), ("thermal", thermal_cams)) if cams
        }
        return fuser, voxel_map, image_fusers, rig

    def _stages(self, run: RunFolder, parts: _Parts) -> _Stages:
        scans = ScanStage(
            self.config,
            self.taxonomy,
            parts.perception,
            fuser=parts.fuser,
            trajectory=parts.ctx.trajectory,
            run=run,
            voxel_map=parts.voxel_map,
            timer=self.timer,
            cameras=self._camera_models,
        )
        fusers = parts.image_fuser
        images = ImageStage(
            self.config.output,
            self.taxonomy,
            parts.perception,
            fuser=fusers.first if fusers is not None else None,
            rig=parts.rig,
            run=run,
            timer=self.timer,
            retarget=fusers.at if fusers is not None and fusers.changes else None,
        )
        if parts.voxel_map is not None:  # tiles far from the vehicle go to map/tiles
            parts.voxel_map.spill_to(run.map_dir / TILES_DIR)
        mcap = self._open_mcap(run, parts.ctx.trajectory)
        scans.mcap = images.mcap = mcap
        return _Stages(scans, images, mcap=mcap)

    def _open_mcap(self, run: RunFolder, traj: Trajectory | None) -> McapStream | None:
        """``semantic.mcap`` when ``output.mcap`` asks for it (the camera extrinsics
        first; the LiDAR's follow with its first scan)."""
        out = self.config.output
        if not out.mcap or self._tf is None:
            return None
        tax = self.taxonomy
        writer = SemanticMcapWriter(
            run.file(MCAP_FILE),
            class_names=tax.names,
            colors=tax.colors,
            metadata={"log": self.log.name},
        )
        stream = McapStream(
            writer,
            trajectory=traj,
            tf=self._tf,
            scores=out.mcap_scores,
            map_interval_s=out.mcap_map_interval_s,
        )
        for frame in self._camera_frames:
            stream.sensor_frame(self.log.start_ns or 0, frame)
        return stream

    def _stream(self, parts: _Parts, stages: _Stages, guard: DeferredInterrupt) -> None:
        """Pass 2: every synced scan and image frame through its path, in order."""
        scans, images, stream = stages.scans, stages.images, parts.stream
        start, end = parts.window
        expected = self._expected_scans(parts.selection, start, end)
        # The cloud path's models and fusion, and the image path (fusion, overlays, videos)
        # each run on a thread of their own (in order). This thread reads and decodes the
        # log and stores the labeled scans (map frame, map update) between messages; their
        # PLY files are written on the image path's thread, which has time to spare. Three
        # threads, not five, spend less of the two cores handing the GIL around.
        inline = not self.options.parallel
        cloud_path = Worker("cloud-path", max_pending=_BACKLOG, inline=inline)
        image_path = Worker("image-path", max_pending=_BACKLOG, inline=inline)
        scans.file_writer = image_path.submit
        if stages.mcap is not None:
            stages.mcap.submit = image_path.submit
        labeled: queue.SimpleQueue[LabeledScan] = queue.SimpleQueue()

        def store_ready() -> None:
            # The scans the cloud path finished, in order; a signal waits for each to be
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
            # However the loop ended: the cloud path's last scans stored (a second signal
            # stops that between two scans), then the image path's last frames and files.
            # Both threads are waited for whole: the outputs are closed after this.
            try:
                with guard.critical():
                    cloud_path.drain(raise_errors=False)
                store_ready()
            finally:
                with guard.critical():
                    image_path.drain(raise_errors=False)

        def settle_after(err: BaseException) -> None:
            # The loop's own error (or signal) is the one the run reports: what settling
            # after it raises (the same full disk, a second signal) stops it, no more.
            try:
                settle()
            except BaseException as later:
                if later is not err and not isinstance(later, KeyboardInterrupt):
                    self.notes.append(f"after the error: {_describe_error(later)}")

        def scan_job(index: int, synced: SyncedScan) -> None:
            labeled.put(scans.label(index, synced))

        def image_job(synced: SyncedImage, write: bool = True) -> None:
            images.process(synced, write=write)
            self._tick("image", scans.counts.scans, expected)

        submitted = 0
        base, (keep_from, keep_until) = self.log.start_ns or 0, self.options.keep_s
        lo = None if keep_from is None else base + int(keep_from * 1e9)
        hi = None if keep_until is None else base + int(keep_until * 1e9)
        try:
            for kind, item in stream.events(start, end, lazy=True):
                store_ready()
                if kind == "scan":
                    assert isinstance(item, SyncedScan)
                    t = item.scan.stamp_ns
                    if (lo is not None and t < lo) or (hi is not None and t >= hi):
                        continue  # another window's scan
                    if not item.scan.num_valid:  # nothing to label, write or map
                        stages.no_valid_points += 1
                        continue
                    synced = stream.resolve_scan(item)
                    cloud_path.submit(functools.partial(scan_job, submitted, synced))
                    submitted += 1
                    if self.options.max_scans and submitted >= self.options.max_scans:
                        break
                else:
                    assert isinstance(item, SyncedImage)
                    t = item.rgb.stamp_ns
                    if images.wants(item) and (hi is None or t < hi):
                        image = stream.resolve_image(item)
                        if image is not None:
                            warm = lo is not None and t < lo  # fused, not written
                            image_path.submit(functools.partial(image_job, image, not warm))
        except BaseException as err:
            settle_after(err)
            raise
        settle()
        first = cloud_path.error or image_path.error
        if first is not None:
            raise first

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
                "context": _context_report(ctx),
                "deskew": self._deskew,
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
        self, run: RunFolder, parts: _Parts, stages: _Stages | None, ending: _Ending
    ) -> None:
        """Close the outputs (the videos, the map of the scans stored) and write run.json,
        whatever ended the run; an error here is kept in ``ending``, after the first."""
        outputs: dict[str, Any] = {}
        stream = parts.stream
        if stages is not None:
            self._close_outputs(run, parts, stages, ending, outputs)
            try:
                with self.timer.stage("write_products"):
                    self._products(
                        run,
                        scans=stages.scans,
                        images=stages.images,
                        voxel_map=parts.voxel_map,
                        mcap=stages.mcap,
                        outputs=outputs,
                    )
            except Exception as err:
                ending.fail(err)
        c = stages.scans.counts if stages is not None else ScanCounts()
        ic = stages.images.counts if stages is not None else ImageCounts()
        sync: dict[str, Any] = {}
        scan_sync = stream.scan_sync.diagnostics() if stream.scan_sync is not None else None
        image_sync = stream.image_sync.diagnostics() if stream.image_sync is not None else None
        if scan_sync is not None:
            sync["scan"] = scan_sync.to_dict()
        if image_sync is not None:
            sync["image"] = image_sync.to_dict()
        drops = tally_drops(
            stream.stats.undecodable,
            scan_sync,
            image_sync,
            scans_stored=c.scans,
            no_valid_points=stages.no_valid_points if stages is not None else 0,
        )
        self.drops = drops
        if ending.status == "complete":
            self._check_result(parts, c, drops, ending)
        labels = {
            self.taxonomy.names[i]: int(n)
            for i, n in enumerate(c.label_histogram[: self.taxonomy.num_classes])
            if n
        }
        outputs["clouds"] = c.clouds_written
        outputs["clouds_dir"] = str(run.clouds_dir)
        self.report.update(
            {
                "status": ending.status,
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
                "dropped": drops.to_dict(),
                "sync": sync,
                "timing_ms": self.timer.summary(),
                "load": self.timer.load({"scans": c.scans, "image_frames": ic.frames}),
                "outputs": outputs,
                "completed": self._completed(parts, c, outputs),
                "notes": list(self.notes),
                **ending.as_report(),
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
        )
        if stream.stats.first_error:
            self.report["counts"]["first_decode_error"] = stream.stats.first_error
        self._write_report(run)
        try:
            self._write_run_json(run)
        except SemfuseError as err:  # the marker without run.json says: incomplete
            ending.fail(err)
        finally:
            run.release_reserve()

    def _write_run_json(self, run: RunFolder) -> None:
        """``run.json``; on a full disk, again once the room set aside for it is free."""
        try:
            write_json_atomic(run.file("run.json"), self.report)
        except SemfuseError:
            if not run.release_reserve():
                raise
            write_json_atomic(run.file("run.json"), self.report)

    def _close_outputs(
        self,
        run: RunFolder,
        parts: _Parts,
        stages: _Stages,
        ending: _Ending,
        outputs: dict[str, Any],
    ) -> None:
        """Finish the videos and write the map of the scans stored; each on its own, so
        that one failing (a full disk) does not lose the others."""
        try:
            stages.scans.close()
        except Exception as err:
            ending.fail(err)
        try:
            outputs["videos"] = stages.images.close()
        except Exception as err:
            stages.images.abort()
            ending.fail(err)
        voxel_map = parts.voxel_map
        if voxel_map is None or not voxel_map.num_scans:
            return
        if not stages.scans.map_intact:
            self.notes.append("map not written: an error cut a scan's map update in half")
            return
        try:
            with self.timer.stage("write_map"):
                outputs["map"] = self._write_map(run, voxel_map)
        except Exception as err:
            ending.fail(err)

    def _check_result(
        self, parts: _Parts, c: ScanCounts, drops: DropReport, ending: _Ending
    ) -> None:
        """Fail a run that went to its end but dropped most scans or labeled nothing."""
        traj = parts.ctx.trajectory
        facts = RunFacts(
            scans_stored=c.scans,
            points=c.points,
            labeled_points=c.points - int(c.label_histogram[self.taxonomy.unlabeled_id]),
            points_in_fov=c.points_in_fov,
            lidar_model=parts.perception.lidar is not None,
            camera_models=bool(parts.fuser is not None and parts.fuser.cameras),
            scan_stamps_ns=parts.stream.stats.scan_stamps_ns,
            odometry_ns=(traj.start_ns, traj.end_ns) if traj is not None else None,
            first_decode_error=parts.stream.stats.first_error,
        )
        problem = run_problem(drops, facts)
        if problem is not None:
            ending.fail(RunQualityError(problem))

    def _completed(self, parts: _Parts, c: ScanCounts, outputs: dict[str, Any]) -> dict[str, Any]:
        """What the run finished: scans, clouds (and how many are missing), the map."""
        voxel_map = parts.voxel_map
        map_scans = voxel_map.num_scans if voxel_map is not None else 0
        return {
            "scans": c.scans,
            "clouds_written": c.clouds_written,
            "clouds_missing": c.scans - c.clouds_written if self.config.output.clouds else 0,
            "map_scans": map_scans,
            "map_written": "map" in outputs,
            # Every scan with a pose enters the map: the map is whole when it holds them all.
            "map_complete": "map" in outputs and map_scans == c.scans,
            "videos": sorted(outputs.get("videos", {})),
        }

    def _products(
        self,
        run: RunFolder,
        *,
        scans: ScanStage,
        images: ImageStage,
        voxel_map: SemanticVoxelMap | None,
        mcap: McapStream | None,
        outputs: dict[str, Any],
    ) -> None:
        """The end-of-run files besides clouds, videos and map: the frame index, the
        trajectory, the extrinsics (into run.json) and the semantic MCAP. A product that
        cannot be written is a note, as a video is: run.json is still written."""
        try:
            index = images.write_frame_index()
            if index is not None:
                outputs["image_frames"] = index
        except SemfuseError as err:
            self.notes.append(f"image_frames.json: {err}")
        traj = scans.trajectory
        if traj is not None:
            try:
                written = self._write_trajectory(run, traj, scans.scan_stamps)
                if written is not None:
                    outputs["trajectory"] = written
            except SemfuseError as err:
                self.notes.append(f"trajectory files: {err}")
            frames = [*scans.lidar_frames, *self._camera_frames]
            if self._tf is not None:
                edges = sensor_extrinsics(self._tf, traj.child_frame_id, frames)
                self.report.setdefault("context", {})["static_tf"] = [
                    {
                        "parent": e.parent_frame_id,
                        "child": e.child_frame_id,
                        "transform": e.transform,
                    }
                    for e in edges
                ]
        elif scans.scan_stamps:
            self.notes.append("no odometry: no trajectory files")
        if scans.missing_fields:
            missing = ", ".join(sorted(scans.missing_fields))
            self.notes.append(f"output.cloud_fields: the LiDAR has no {missing}; clouds omit it")
        if mcap is not None:
            try:
                mcap.finish(scans.scan_stamps, voxel_map, self._snapshot)
                outputs["mcap"] = str(mcap.writer.close())
            except SemfuseError as err:
                mcap.writer.abort()
                self.notes.append(f"semantic.mcap: {err}")

    def _write_trajectory(
        self, run: RunFolder, traj: Trajectory, stamps: list[int]
    ) -> dict[str, Any] | None:
        """``trajectory_tum.txt``, ``trajectory_kitti.txt`` and the KITTI times: the
        odometry at the stored scans' stamps."""
        if not stamps:
            return None
        at = np.asarray(stamps, dtype=np.int64)
        track = PoseTrack(at, traj.poses_at(at), traj.frame_id, traj.child_frame_id)
        files = write_trajectory(run.root, track)
        self._track = track
        return {
            **files,
            "frame_id": traj.frame_id,
            "child_frame_id": traj.child_frame_id,
            "poses": len(track),
        }

    def _write_report(self, run: RunFolder) -> None:
        """``report.html`` from the finished report (a failure is a note, not an error:
        the run's products are all written by now)."""
        outputs = self.report["outputs"]
        outputs["report"] = str(run.file(REPORT_FILE))
        try:
            text = build_report_html(
                self.report,
                taxonomy=self.taxonomy,
                snapshot=self._snapshot,
                track=self._track,
                run_root=run.root,
            )
            write_report_html(run.file(REPORT_FILE), text)
        except Exception as err:  # the report pictures the run; it must not fail it
            del outputs["report"]
            self.notes.append(f"report.html: {_describe_error(err)}")
            self.report["notes"] = list(self.notes)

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
            self._snapshot = snap  # the long horizon where it is kept (best_snapshot's)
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


def _context_report(ctx: LogContext) -> dict[str, Any]:
    """``run.json``'s ``context``: what pass 1 found and decided."""
    traj = ctx.trajectory
    calibrations = {
        kind: [t.stamp_ns for t in timeline.infos]
        for kind, timeline in (("rgb", ctx.rgb_calibration), ("thermal", ctx.thermal_calibration))
        if timeline is not None
    }
    return {
        "odometry_poses": ctx.poses,
        "trajectory": traj is not None,
        "static_rig": ctx.static_rig,
        "map_frame": traj.frame_id if traj is not None else None,
        "base_frame": traj.child_frame_id if traj is not None else None,
        "rgb_camera": ctx.rgb_info.frame_id if ctx.rgb_info else None,
        "thermal_camera": ctx.thermal_info.frame_id if ctx.thermal_info else None,
        # Where each calibration starts (more than one: it changes during the log).
        "calibrations_from_ns": calibrations,
        "tf_static_changes": {
            f"{c.parent}->{c.child}": list(c.stamps_ns) for c in ctx.tf.static_changes
        },
        "header_minus_log_time_s": dict(ctx.clock),
    }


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
