"""Pass 2's threads: the cloud path and the image path each on a worker of its own, the
reading thread storing the labeled scans in order, and signals that wait for what is being
stored (the recipes themselves are :meth:`ScanStage.label` / :meth:`ScanStage.store` and
:meth:`ImageStage.process`).

The cloud path's models and fusion, and the image path (fusion, overlays, videos) each run
on a thread of their own, in order. The reading thread reads and decodes the log and
stores the labeled scans (map frame, map update) between messages; their PLY files are
written on the image path's thread, which has time to spare. Three threads, not five,
spend less of the two cores handing the GIL around.
"""

from __future__ import annotations

import functools
import queue
from collections.abc import Callable
from dataclasses import dataclass

from semfuse_cli.pipeline.ending import describe_error
from semfuse_cli.pipeline.image_stage import ImageStage
from semfuse_cli.pipeline.interrupts import DeferredInterrupt
from semfuse_cli.pipeline.mcap_stream import McapStream
from semfuse_cli.pipeline.scan_stage import LabeledScan, ScanStage
from semfuse_cli.pipeline.stream import FrameStream
from semfuse_cli.pipeline.worker import Worker
from semfuse_cli.sync import SyncedImage, SyncedScan
from semfuse_cli.sync.synchronizer import within

# Jobs each path thread may have waiting. Deeper backlogs let the two paths drift further
# apart than the perception cache reaches (frames then segmented twice; see _Cache).
_BACKLOG = 2

#: Called after each scan or image with (kind, scans done).
Tick = Callable[[str, int], None]


@dataclass(slots=True)
class Stages:
    """The two paths of a run, writing into its folder: the cloud path, one image path
    per RGB camera (by camera name, the first camera first), the semantic MCAP."""

    scans: ScanStage
    images: dict[str, ImageStage]
    no_valid_points: int = 0  # scans dropped before the cloud path: no valid return
    mcap: McapStream | None = None


class PassRunner:
    """Runs pass 2 of a run over its stages (see the module doc)."""

    def __init__(
        self,
        stages: Stages,
        guard: DeferredInterrupt,
        *,
        parallel: bool,
        tick: Tick,
        notes: list[str],
    ) -> None:
        self.stages = stages
        self.guard = guard
        self.tick = tick
        self.notes = notes
        inline = not parallel
        self.cloud_path = Worker("cloud-path", max_pending=_BACKLOG, inline=inline)
        self.image_path = Worker("image-path", max_pending=_BACKLOG, inline=inline)
        stages.scans.file_writer = self.image_path.submit
        if stages.mcap is not None:
            stages.mcap.submit = self.image_path.submit
        self._labeled: queue.SimpleQueue[LabeledScan] = queue.SimpleQueue()

    def run(
        self,
        stream: FrameStream,
        window: tuple[int | None, int | None],
        max_scans: int | None,
    ) -> None:
        """Every synced scan and image frame of ``window`` through its path, in order; at
        most ``max_scans`` scans. Of the stream's kept span (``FrameStream.kept``), scans
        outside it are skipped, frames before it fused as a warm-up only, frames after it
        skipped. Raises the first error of the loop or of a path."""
        submitted = 0
        try:
            for kind, item in stream.events(*window, lazy=True):
                self._store_ready()
                if kind == "scan":
                    assert isinstance(item, SyncedScan)
                    if not within(item.scan.stamp_ns, stream.kept):
                        continue  # another window's scan
                    if not item.scan.num_valid:  # nothing to label, write or map
                        self.stages.no_valid_points += 1
                        continue
                    job = functools.partial(self._scan_job, submitted, stream.resolve_scan(item))
                    self.cloud_path.submit(job)
                    submitted += 1
                    if max_scans and submitted >= max_scans:
                        break
                else:
                    assert isinstance(item, SyncedImage)
                    self._image(stream, item)
        except BaseException as err:
            self._settle_after(err)
            raise
        self._settle()
        first = self.cloud_path.error or self.image_path.error
        if first is not None:
            raise first

    def _image(self, stream: FrameStream, item: SyncedImage) -> None:
        stage = self.stages.images.get(item.camera)
        t, (lo, hi) = item.rgb.stamp_ns, stream.kept
        if stage is None or (hi is not None and t >= hi):
            return  # another window's frame
        kept = lo is None or t >= lo  # before it: fused as a warm-up, neither written nor counted
        if stage.wants(item, counted=kept):
            image = stream.resolve_image(item)
            if image is not None:
                self.image_path.submit(functools.partial(self._image_job, stage, image, kept))

    def _scan_job(self, index: int, synced: SyncedScan) -> None:
        self._labeled.put(self.stages.scans.label(index, synced))

    def _image_job(self, stage: ImageStage, synced: SyncedImage, write: bool = True) -> None:
        stage.process(synced, write=write)
        self.tick("image", self.stages.scans.counts.scans)

    def _store_ready(self) -> None:
        """The scans the cloud path finished, in order; a signal waits for each to be
        stored whole. At most the cloud path's backlog waits here."""
        scans = self.stages.scans
        while True:
            try:
                ready = self._labeled.get_nowait()
            except queue.Empty:
                return
            with self.guard.critical():
                scans.store(ready)
            self.tick("scan", scans.counts.scans)

    def _settle(self) -> None:
        """However the loop ended: the cloud path's last scans stored (a second signal
        stops that between two scans), then the image path's last frames and files. Both
        threads are waited for whole: the outputs are closed after this."""
        try:
            with self.guard.critical():
                self.cloud_path.drain(raise_errors=False)
            self._store_ready()
        finally:
            with self.guard.critical():
                self.image_path.drain(raise_errors=False)

    def _settle_after(self, err: BaseException) -> None:
        """The loop's own error (or signal) is the one the run reports: what settling
        after it raises (the same full disk, a second signal) stops it, no more."""
        try:
            self._settle()
        except BaseException as later:
            if later is not err and not isinstance(later, KeyboardInterrupt):
                self.notes.append(f"after the error: {describe_error(later)}")
