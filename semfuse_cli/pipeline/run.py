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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from semfuse_cli.export import (
    PoseTrack,
    RunFolder,
    SemanticMcapWriter,
    check_inputs_outside,
    write_text_atomic,
)
from semfuse_cli.export.map_source import MapView
from semfuse_cli.geometry import TfTree, Trajectory
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.logs import Log, open_log
from semfuse_cli.logs.decode.bounds import ImageBounds
from semfuse_cli.logs.inspect import first_encodings, header_samples
from semfuse_cli.mapping.stored import TILES_DIR
from semfuse_cli.pipeline.build import (
    Parts,
    adaptation_sample,
    camera_models,
    make_fusers,
    make_image_stages,
    scaled_context,
)
from semfuse_cli.pipeline.config import ProcessConfig, dump_config
from semfuse_cli.pipeline.context import (
    LogContext,
    deskew_status,
    first_scan,
    read_context,
)
from semfuse_cli.pipeline.drops import DropReport
from semfuse_cli.pipeline.ending import Ending, raised_error
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.finish import RunEnd
from semfuse_cli.pipeline.interrupts import DeferredInterrupt
from semfuse_cli.pipeline.mcap_stream import McapStream
from semfuse_cli.pipeline.options import ProcessOptions
from semfuse_cli.pipeline.perception import Perception, load_perception
from semfuse_cli.pipeline.resolution import FrameScaler, image_bounds
from semfuse_cli.pipeline.run_report import (
    run_header,
)
from semfuse_cli.pipeline.runner import PassRunner, Stages
from semfuse_cli.pipeline.scan_stage import ScanStage
from semfuse_cli.pipeline.stream import FrameStream
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.pipeline.topics import TopicSelection, select_topics
from semfuse_cli.sync import SyncGeometry
from semfuse_cli.sync.synchronizer import Span
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

__all__ = ["ProcessOptions", "Progress", "RunSummary", "process_log"]

#: Called after each scan or image with (kind, scans done, scans expected or None).
Progress = Callable[[str, int, int | None], None]

# Pass 1 reads this far past the end of a --end window: the trajectory must cover the last
# scan's sweep and the frames matched to it.
_PASS1_MARGIN_NS = 2_000_000_000
MCAP_FILE = "semantic.mcap"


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


class _Run(RunEnd):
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
        self._snapshot: MapView | None = None  # the map the report pictures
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

    def execute(self, out_dir: str | Path) -> RunSummary:
        # SIGINT, SIGTERM and SIGHUP stop the run from here on (pipeline/interrupts.py);
        # before the folder exists that leaves nothing behind.
        with DeferredInterrupt() as guard, contextlib.ExitStack() as handles:
            parts = self._prepare(handles)
            ending = Ending()
            stages: Stages | None = None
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
            raised = raised_error(ending.error, run)
            if raised is ending.error:
                raise raised
            raise raised from ending.error
        interrupted = ending.status == "interrupted"
        return RunSummary(run, self.report, self.notes, interrupted, self.drops)

    def _prepare(self, handles: contextlib.ExitStack) -> Parts:
        """Everything a run needs from the log and the config, checked before the run
        folder exists: a bad input (no TF to a camera, a NaN CameraInfo, an unknown class
        in the config) fails here and creates nothing."""
        cfg = self.config
        cfg.mapping.check_classes(self.taxonomy.num_classes, any_policy=True)
        selection = self._select()
        start, end = self._window()
        available = {k for k in ("lidar", "rgb", "thermal") if getattr(selection, k)}
        perception, model_notes = load_perception(cfg.models, self.taxonomy, available, self.timer)
        if self.options.parallel:
            perception.run_in_parallel(handles)
        self.notes.extend(model_notes)
        ctx, scalers, reductions, bounds = self._context(selection, perception, start, end)
        if ctx.skipped_cameras:
            selection = selection.without(ctx.skipped_cameras)
        models = camera_models(selection, ctx, perception, cfg.fusion.cloud.rectified)
        self._camera_models, self._tf = models, ctx.tf
        self._camera_frames = [m.first.frame_id for m in models.values()]
        fuser, voxel_map, image_fusers = make_fusers(
            cfg, self.taxonomy, selection, ctx, perception, models=models, notes=self.notes
        )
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
            kept=self._ns(self.options.keep_s),
        )
        self._describe(selection, ctx, perception, start, end)
        return Parts(
            selection, ctx, perception, (start, end), fuser, voxel_map, image_fusers, stream
        )

    def _context(
        self, selection: TopicSelection, perception: Perception, start: int | None, end: int | None
    ) -> tuple[LogContext, dict[str, FrameScaler], dict[str, int], ImageBounds]:
        """Pass 1 (trajectory, TF, camera infos, the LiDAR adaptation), with the camera
        infos scaled to the processing resolution; the frame scalers, JPEG reductions and
        the sizes the frames may declare (the native ones)."""
        cfg = self.config
        window = self._ns(self.options.adaptation_s) if self.options.adaptation_s else (start, end)
        expected = self._expected_scans(selection, *window, limit=False) or 1
        sample, statistics = adaptation_sample(
            perception, self.config.models.adaptation_scans, expected, self.timer, window
        )
        if selection.lidar is None:
            sample = statistics = None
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
            # From the start (static TF is latched there) to just past the window (and
            # the adaptation's scans: read_context).
            until = None if end is None else end + _PASS1_MARGIN_NS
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
        ctx, scalers, reductions = scaled_context(ctx, selection, cfg.resolution, perception)
        self.notes.extend(ctx.notes)
        return ctx, scalers, reductions, bounds

    def _stages(self, run: RunFolder, parts: Parts) -> Stages:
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
        images = make_image_stages(
            self.config,
            self.taxonomy,
            parts.perception,
            run,
            timer=self.timer,
            rgb=parts.selection.of_kind("rgb"),
            image_fusers=parts.image_fusers,
        )
        if parts.voxel_map is not None:  # tiles far from the vehicle go to map/tiles
            parts.voxel_map.spill_to(run.map_dir / TILES_DIR)
        mcap = self._open_mcap(run, parts.ctx.trajectory)
        scans.mcap = mcap
        for stage in images.values():
            stage.mcap = mcap
        return Stages(scans, images, mcap=mcap)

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

    def _stream(self, parts: Parts, stages: Stages, guard: DeferredInterrupt) -> None:
        """Pass 2: every synced scan and image frame through its path, in order."""
        expected = self._expected_scans(parts.selection, *parts.window)

        def tick(kind: str, done: int) -> None:
            self._tick(kind, done, expected)

        runner = PassRunner(
            stages, guard, parallel=self.options.parallel, tick=tick, notes=self.notes
        )
        runner.run(parts.stream, parts.window, self.options.max_scans)

    def _ns(self, seconds: tuple[float | None, float | None]) -> Span:
        """Seconds from the log's first message as log times (None stays open)."""
        base = self.log.start_ns or 0
        lo, hi = (None if t is None else base + int(t * 1e9) for t in seconds)
        return lo, hi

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
        self.report.update(
            run_header(
                self.log,
                selection,
                ctx,
                perception,
                window=(start, end),
                max_scans=self.options.max_scans,
                deskew=self._deskew,
                sources=self.config.sources,
            )
        )
