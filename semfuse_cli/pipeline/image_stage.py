"""The image path of one run: fused masks (Eq. 4-5) and the four videos.

Each RGB frame the image path takes (the one nearest to each scan, or at most
``output.image_rate_hz`` per second) is segmented, its
RGB and thermal detections found, fused with the warped previous frame and the detections
(:class:`~semfuse_cli.fusion.ImageFuser`), and appended to:

* ``videos/fused_mask.mp4``: the fused labels over the RGB image;
* ``videos/rgb_segmentation.mp4``: the RGB segmentation alone;
* ``videos/rgb_detections.mp4``: the RGB boxes;
* ``videos/thermal_detections.mp4``: the thermal image (after AGC) with its boxes.

Videos open on their first frame (their size is the first frame's) and play at the image
path's rate. ``image_frames.json`` gives every video frame its camera stamp and keeps the
detections; with ``output.mcap`` the same frames and boxes go to ``semantic.mcap``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from semfuse_cli._arrays import F32, U8
from semfuse_cli.export import (
    FRAME_INDEX_FILE,
    FrameIndex,
    RunFolder,
    VideoWriter,
    overlay,
)
from semfuse_cli.frames import Detections, ImageFrame
from semfuse_cli.fusion import FusedImage, ImageFuser, ImageObservation, ImageRig, Modality
from semfuse_cli.fusion._scores import argmax_labels
from semfuse_cli.fusion.config import ImageFusionConfig
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.models.thermal import agc_to_uint8
from semfuse_cli.pipeline.config import OutputConfig
from semfuse_cli.pipeline.frame_gate import FrameGate
from semfuse_cli.pipeline.mcap_stream import McapStream
from semfuse_cli.pipeline.perception import Perception
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.sync import SyncedImage
from semfuse_cli.taxonomy import Taxonomy


@dataclass(slots=True)
class ImageCounts:
    """What the image path produced."""

    frames_seen: int = 0
    frames: int = 0
    with_depth: int = 0
    with_thermal: int = 0
    smoothed: int = 0


class ImageFusers:
    """One image fuser per calibration of the RGB (and thermal) camera, by stamp: a frame
    is fused with the camera model in effect at its stamp, and a change of calibration
    starts the temporal smoothing afresh (the previous frame was another camera)."""

    def __init__(
        self,
        config: ImageFusionConfig,
        taxonomy: Taxonomy,
        rgb: CameraModels,
        thermal: CameraModels | None = None,
    ) -> None:
        self.config = config
        self.taxonomy = taxonomy
        self.rgb = rgb
        self.thermal = thermal
        self._fusers: dict[tuple[int, int], ImageFuser] = {}
        self._current: tuple[int, int] | None = None
        self.first = self._fuser((0, 0))

    @property
    def changes(self) -> bool:
        """True when some camera's calibration changes during the log."""
        more_thermal = self.thermal is not None and len(self.thermal.models) > 1
        return len(self.rgb.models) > 1 or more_thermal

    def _fuser(self, key: tuple[int, int]) -> ImageFuser:
        fuser = self._fusers.get(key)
        if fuser is None:
            thermal = self.thermal.models[key[1]] if self.thermal is not None else None
            fuser = ImageFuser(self.config, self.taxonomy, self.rgb.models[key[0]], thermal)
            self._fusers[key] = fuser
        return fuser

    def at(self, stamp_ns: int) -> ImageFuser:
        """The fuser for an RGB frame at ``stamp_ns`` (one kept per calibration: a frame
        fused after a change of calibration has no previous frame of that camera)."""
        thermal = self.thermal.index_at(stamp_ns) if self.thermal is not None else 0
        key = (self.rgb.index_at(stamp_ns), thermal)
        if key != self._current and self._current is not None:
            self._fusers.pop(key, None)  # back to an earlier calibration: start afresh
        self._current = key
        return self._fuser(key)


class ImageStage:
    """Fuses the image path's RGB frames and writes the videos (see the module doc)."""

    def __init__(
        self,
        output: OutputConfig,
        taxonomy: Taxonomy,
        perception: Perception,
        *,
        fuser: ImageFuser | None,
        rig: ImageRig | None,
        run: RunFolder,
        timer: StageTimer,
        retarget: Callable[[int], ImageFuser] | None = None,
        camera: str = "",
        frames: FrameIndex | None = None,
        thermal_video: bool = True,
        gate: FrameGate | None = None,
    ) -> None:
        """``retarget``: the fuser for a frame's stamp, where a camera's calibration
        changes during the log (:class:`ImageFusers`); None: ``fuser`` for every frame.

        ``camera``: the RGB camera's name where the rig has several; its videos are then
        ``<video>_<camera>.mp4`` and its detections ``rgb_<camera>`` in the frame index
        (``frames``, shared by the cameras' stages). ``thermal_video``: whether this
        stage writes the thermal video (one stage of a rig does). ``gate``: the frame
        budget of the image path (``models.image_rate_hz``), shared by its cameras."""
        self.output = output
        self.retarget = retarget
        self.taxonomy = taxonomy
        self.perception = perception
        self.fuser = fuser
        self.rig = rig
        self.run = run
        self.timer = timer
        self.counts = ImageCounts()
        self.videos: dict[str, VideoWriter] = {}
        rate = output.image_rate_hz
        self.period_ns = int(1e9 / rate) if rate > 0 else 0
        self._last_ns: int | None = None
        self._seen_ns: int | None = None
        self._lut = taxonomy.color_lut()
        self._legend: dict[int, U8] = {}
        self.frames = frames if frames is not None else FrameIndex()
        self.mcap: McapStream | None = None
        self.suffix = f"_{camera}" if camera else ""
        self.gate = gate or FrameGate(None)
        self._warm_up_gate = FrameGate(self.gate.rate_hz)
        self.thermal_video = thermal_video

    def wants(self, synced: SyncedImage, *, counted: bool = True) -> bool:
        """Whether the image path takes this frame (``counted``: in ``frames_seen`` and the
        frame budget's counts; a ``--workers`` window's warm-up frames are not).

        With ``output.image_follows_scans`` (default) and a LiDAR, the frames nearest to a
        scan are taken: the frames the cloud path fuses too, so each is segmented once.
        Otherwise at most ``image_rate_hz`` frames per second (10 % slack, so 30 Hz frames
        at 10 Hz are every third frame). Either way within the frame budget
        (``models.image_rate_hz``).
        """
        self.counts.frames_seen += counted
        if not self._wanted(synced):
            return False
        gate = self.gate if counted else self._warm_up_gate  # see pipeline/frame_gate.py
        return gate.admit(synced.rgb.frame_id, synced.rgb.stamp_ns)

    def _wanted(self, synced: SyncedImage) -> bool:
        t = synced.rgb.stamp_ns
        previous, self._seen_ns = self._seen_ns, t
        if self.output.image_follows_scans and synced.dt_scan_ns is not None:
            period = t - previous if previous is not None and t > previous else 0
            if period and 2 * abs(synced.dt_scan_ns) > period:
                return False
            self._last_ns = t
            return True
        last = self._last_ns
        if last is not None and self.period_ns and t - last < 0.9 * self.period_ns:
            return False
        self._last_ns = t
        return True

    def process(self, synced: SyncedImage, *, write: bool = True) -> FusedImage | None:
        """Fuse one RGB frame and append it to the videos (None without a segmentation);
        without ``write`` it only warms the temporal smoothing up, and is not counted."""
        p, c = self.perception, self.counts
        rgb = synced.rgb
        scores = p.rgb_scores(rgb)
        rgb_dets = p.rgb_detections(rgb)
        thermal_dets = p.thermal_detections(synced.thermal) if synced.thermal else None
        if write:
            c.frames += 1
            c.with_depth += synced.depth is not None
            c.with_thermal += synced.thermal is not None
            self._keep_detections(rgb_dets, thermal_dets)
        fused = None
        if self.retarget is not None:
            self.fuser = self.retarget(rgb.stamp_ns)
        if scores is not None and self.fuser is not None:
            with self.timer.stage("image_fusion"):
                obs = self._observation(synced, scores, rgb_dets, thermal_dets)
                # The segmentation video's labels come out of the fuser's own pass.
                fused = self.fuser.fuse(obs, input_labels=self.output.videos)
            if write:
                c.smoothed += int(np.any(fused.modalities & np.uint8(Modality.TEMPORAL)))
        if write and (self.output.videos or self.mcap is not None):
            with self.timer.stage("write_videos"):
                self._write_videos(synced, scores, fused, rgb_dets, thermal_dets)
        return fused

    def _keep_detections(self, rgb: Detections | None, thermal: Detections | None) -> None:
        given = [(f"rgb{self.suffix}", rgb)]
        if self.thermal_video:  # the thermal detections once, not once per RGB camera
            given.append(("thermal", thermal))
        for camera, dets in given:
            if dets is None:
                continue
            self.frames.add_detections(camera, dets)
            if self.mcap is not None:
                self.mcap.detections(camera, dets)

    def _observation(
        self,
        synced: SyncedImage,
        scores: F32,
        rgb_dets: Detections | None,
        thermal_dets: Detections | None,
    ) -> ImageObservation:
        if self.rig is not None:
            return self.rig.observation(synced, scores, rgb_dets, thermal_dets)
        return ImageObservation(
            stamp_ns=synced.rgb.stamp_ns,
            scores=scores,
            depth=synced.depth.depth if synced.depth is not None else None,
            rgb_detections=rgb_dets,
        )

    # ------------------------------------------------------------------------ videos
    def _overlay(self, base: U8, labels: U8) -> U8:
        colored = overlay.colorize_labels(labels, self._lut)
        mixed = overlay.blend(base, colored, self.output.overlay_opacity)
        return self._with_legend(mixed)

    def _with_legend(self, frame: U8) -> U8:
        width = frame.shape[1]
        strip = self._legend.get(width)
        if strip is None:
            strip = overlay.legend(self.taxonomy.names, self.taxonomy.colors, width)
            self._legend[width] = strip
        return overlay.append_legend(frame, strip)

    def _write_videos(
        self,
        synced: SyncedImage,
        scores: F32 | None,
        fused: FusedImage | None,
        rgb_dets: Detections | None,
        thermal_dets: Detections | None,
    ) -> None:
        rgb = synced.rgb
        base = overlay.to_display_rgb(rgb.pixels)
        names, colors = self.taxonomy.names, self.taxonomy.colors
        if fused is not None:
            self._append("fused_mask", self._overlay(base, fused.labels), rgb)
        if scores is not None:
            seg = fused.input_labels if fused is not None else None
            labels = _argmax(scores) if seg is None else seg
            self._append("rgb_segmentation", self._overlay(base, labels), rgb)
        if rgb_dets is not None:
            self._append(
                "rgb_detections", overlay.draw_detections(base, rgb_dets, names, colors), rgb
            )
        if thermal_dets is not None and synced.thermal is not None and self.thermal_video:
            image = overlay.draw_detections(
                _thermal_view(synced.thermal), thermal_dets, names, colors
            )
            self._append("thermal_detections", image, synced.thermal, camera_video=False)

    def _append(self, name: str, frame: U8, source: ImageFrame, camera_video: bool = True) -> None:
        """Hand one frame of video ``name`` (made from the camera image ``source``) to its
        video and to ``semantic.mcap`` (``camera_video``: one of this RGB camera's, named
        with its suffix)."""
        if camera_video:
            name += self.suffix
        if self.mcap is not None:
            self.mcap.image(name, source.stamp_ns, source.frame_id, frame)
        if self.output.videos:
            self._encode(name, frame)
            self.frames.add_frame(name, source.stamp_ns, source.frame_id)

    def _encode(self, name: str, frame: U8) -> None:
        """Encode a frame on this (the image path's) thread: a thread of its own for the
        encoder cost more in GIL hand-overs than it overlapped."""
        writer = self.videos.get(name)
        if writer is None:
            fps = self.output.image_rate_hz or 10.0
            writer = VideoWriter(
                self.run.video_path(name),
                fps=fps,
                width=frame.shape[1],
                height=frame.shape[0],
                crf=self.output.video_crf,
                preset=self.output.video_preset,
                threads=1,  # four videos on the image path's thread: x264's threads oversubscribe
            )
            self.videos[name] = writer
        if frame.shape[:2] != (writer.height, writer.width):  # a camera changed resolution
            frame = _fit(frame, writer.width, writer.height)
        with self.timer.stage("encode_video"):
            writer.write(frame)

    def close(self) -> dict[str, str]:
        """Finish every video; returns the written files by video name.

        Raises:
            VideoError: a frame could not be encoded or a file not finished.
        """
        closed = {name: writer.close() for name, writer in self.videos.items()}
        return {name: str(path) for name, path in closed.items() if path is not None}

    def write_frame_index(self) -> str | None:  # for the stages sharing ``frames``: once
        """Write ``image_frames.json`` (frame stamps, detections); its path, or None when
        the image path saw no frame."""
        if not self.frames.videos and not self.frames.detections:
            return None
        return str(self.frames.write(self.run.file(FRAME_INDEX_FILE)))

    def abort(self) -> None:
        """Discard unfinished videos (an error mid-run)."""
        for writer in self.videos.values():
            writer.abort()


def _argmax(scores: F32) -> U8:
    """``(H, W)`` labels of ``(H, W, C)`` scores (the class planes' argmax: several times
    faster than ``np.argmax`` over the short last axis)."""
    h, w, c = scores.shape
    return argmax_labels(scores.reshape(h * w, c)).reshape(h, w)


def _thermal_view(frame: ImageFrame) -> U8:
    if frame.pixels.dtype == np.uint16:
        return overlay.to_display_rgb(agc_to_uint8(frame.pixels))
    return overlay.to_display_rgb(frame.pixels)


def _fit(frame: U8, width: int, height: int) -> U8:
    import cv2

    out = cv2.resize(frame, (width, height), interpolation=cv2.INTER_AREA)
    return np.asarray(out, dtype=np.uint8)
