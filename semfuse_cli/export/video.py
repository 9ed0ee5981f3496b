"""H.264 MP4 videos that browsers play, written with PyAV (OpenCV cannot write H.264 here).

Output: H.264 (High profile via libx264), ``yuv420p``, BT.709 limited range (tagged in the
stream so players convert colours back correctly), ``+faststart`` (the ``moov`` index at the
front, so a browser starts playing before the whole file has arrived), constant frame rate.

Frames are given in order and shown at a constant ``fps``: frame ``i`` has presentation
time ``i / fps``. Camera frames of a log arrive at nearly constant rates, so
:func:`fps_from_stamps` picks the rate from their stamps; a dropped frame shortens the video
by one frame period rather than freezing the previous frame.

The file is written as ``.<name>.partial`` beside the target and renamed on :meth:`close`;
:meth:`abort` deletes it. Used as a context manager, a normal exit and Ctrl-C
(``KeyboardInterrupt``) close the video, keeping what was finished; any other exception
aborts it.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from semfuse_cli._arrays import U8
from semfuse_cli.export.atomic import FinishOnExit, Partial
from semfuse_cli.export.errors import ExportInputError, VideoError
from semfuse_cli.io.errors import FileWriteError

if TYPE_CHECKING:
    from av.container import OutputContainer
    from av.video.stream import VideoStream

# Encoders of H.264 in the order they are tried; PyPI's PyAV wheels bundle libx264.
H264_ENCODERS = ("libx264", "libopenh264")
# ITU-T H.273 code points for BT.709 (colour primaries, transfer, matrix) and MPEG range.
_BT709 = 1
_RANGE_MPEG = 1


def available_h264_encoders() -> tuple[str, ...]:
    """Names of the H.264 encoders the installed PyAV can use, best first (may be empty)."""
    av = _import_av()
    found = []
    for name in H264_ENCODERS:
        try:
            av.codec.Codec(name, "w")
        except (av.error.FFmpegError, ValueError):
            continue
        found.append(name)
    return tuple(found)


def fps_from_stamps(stamps_ns: Sequence[int], default: float = 10.0) -> float:
    """A constant frame rate for frames with these stamps: 1 / the median frame interval.

    Args:
        stamps_ns: frame stamps in ns, in order.
        default: the rate when fewer than two distinct stamps are given.

    Returns:
        frames per second, rounded to 3 decimals.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    steps = np.diff(stamps)
    steps = steps[steps > 0]
    if steps.size == 0:
        return default
    return round(1e9 / float(np.median(steps)), 3)


class VideoWriter(FinishOnExit):
    """Write RGB frames to an H.264 MP4 file.

    Example::

        with VideoWriter(run.video_path("fused_mask"), fps=10.0, width=848, height=480) as vw:
            for rgb in frames:          # (480, 848, 3) uint8
                vw.write(rgb)

    Odd sizes are padded to even ones by repeating the last column / row (``yuv420p``
    needs even dimensions); :attr:`encoded_size` is the size in the file.
    """

    def __init__(
        self,
        path: str | Path,
        fps: float,
        width: int,
        height: int,
        *,
        crf: int = 23,
        preset: str = "veryfast",
        keyframe_interval_s: float = 2.0,
        encoder: str | None = None,
        threads: int = 0,
    ) -> None:
        """Open the video for writing (creates ``.<name>.partial`` at once).

        Args:
            path: the final ``.mp4`` file; its folder must exist.
            fps: frame rate, > 0 (fractional rates like 29.97 are kept as fractions).
            width: frame width in pixels, >= 1.
            height: frame height in pixels, >= 1.
            crf: libx264 constant rate factor, 0 (lossless) .. 51; 23 is x264's default,
                18 is visually lossless. libopenh264 has no CRF; it gets a bitrate instead.
            preset: libx264 speed preset (``ultrafast`` .. ``veryslow``).
            keyframe_interval_s: seconds between keyframes (seeking granularity).
            encoder: an H.264 encoder name; the first of :data:`H264_ENCODERS` available
                when None.
            threads: threads of the encoder and of the colour conversion, 0 = automatic.

        Raises:
            ExportInputError: a bad fps, size or crf.
            VideoError: PyAV or an H.264 encoder is missing, or the file cannot be opened.
        """
        _check_video(fps, width, height, crf)
        av = _import_av()
        self.path = Path(path)
        self.width = int(width)
        self.height = int(height)
        self.encoded_size = (self.width + self.width % 2, self.height + self.height % 2)
        self.rate = Fraction(fps).limit_denominator(1001)
        self.frames_written = 0
        self._result: Path | None = None
        self._closed = False
        # One converter for the whole video: ``VideoFrame.reformat`` sets up a new one per
        # frame, and with it (threads=0) a pool of slice threads started and joined again.
        self._reformatter = av.video.reformatter.VideoReformatter()
        self._threads = threads
        name = encoder or _pick_encoder()
        self._partial = _partial_video(self.path)
        self._tmp = self._partial.tmp
        try:
            self._container: OutputContainer = av.open(
                str(self._tmp), "w", format="mp4", options={"movflags": "+faststart"}
            )
            self._stream: VideoStream = self._container.add_stream(name, rate=self.rate)
            self._configure(name, crf, preset, keyframe_interval_s, threads)
        except (av.error.FFmpegError, ValueError, OSError) as err:
            self._discard()
            raise VideoError(f"cannot open H.264 video {self.path} ({name}): {err}.") from err

    def _configure(
        self, encoder: str, crf: int, preset: str, keyframe_interval_s: float, threads: int
    ) -> None:
        stream = self._stream
        stream.width, stream.height = self.encoded_size
        stream.pix_fmt = "yuv420p"
        cc = stream.codec_context
        cc.time_base = 1 / self.rate
        cc.gop_size = max(1, round(keyframe_interval_s * float(self.rate)))
        cc.thread_count = threads
        cc.color_primaries = _BT709
        cc.color_trc = _BT709
        cc.colorspace = _BT709
        cc.color_range = _RANGE_MPEG
        if encoder == "libx264":
            stream.options = {"crf": str(crf), "preset": preset}
        else:
            # No CRF: about 0.1 bit per pixel, a fair quality for segmentation overlays.
            pixels = self.encoded_size[0] * self.encoded_size[1]
            cc.bit_rate = max(200_000, int(0.1 * pixels * float(self.rate)))

    def write(self, frame: U8) -> None:
        """Encode one frame: ``(height, width, 3) uint8`` RGB or ``(height, width) uint8``.

        Raises:
            ExportInputError: wrong shape or dtype.
            VideoError: the writer is closed, or the encoder failed.
        """
        import av

        if self._closed:
            raise VideoError(f"video {self.path} is already closed; open a new VideoWriter.")
        rgb = self._as_even_rgb(frame)
        picture = av.VideoFrame.from_ndarray(rgb, format="rgb24")
        # Convert to BT.709 ourselves: swscale's default matrix is BT.601, which would
        # not match the BT.709 tags that browsers honour.
        picture = self._reformatter.reformat(
            picture,
            format="yuv420p",
            dst_colorspace=_BT709,
            dst_color_range=_RANGE_MPEG,
            threads=self._threads,
        )
        picture.pts = self.frames_written
        picture.time_base = 1 / self.rate
        try:
            for packet in self._stream.encode(picture):
                self._container.mux(packet)
        except av.error.FFmpegError as err:
            raise VideoError(
                f"encoding frame {self.frames_written} of {self.path}: {err}."
            ) from err
        self.frames_written += 1

    def _as_even_rgb(self, frame: U8) -> U8:
        arr = np.asarray(frame)
        if arr.dtype != np.uint8 or arr.shape not in (
            (self.height, self.width, 3),
            (self.height, self.width),
        ):
            raise ExportInputError(
                f"video frames for {self.path.name} must be ({self.height}, {self.width}, 3) "
                f"uint8 RGB (or ({self.height}, {self.width}) uint8 grey), got {arr.shape} "
                f"{arr.dtype}."
            )
        if arr.ndim == 2:
            arr = np.repeat(arr[:, :, None], 3, axis=2)
        pad_w = self.encoded_size[0] - self.width
        pad_h = self.encoded_size[1] - self.height
        if pad_w or pad_h:
            arr = np.pad(arr, ((0, pad_h), (0, pad_w), (0, 0)), mode="edge")
        return np.ascontiguousarray(arr)

    def close(self) -> Path | None:
        """Flush the encoder, finish the MP4 and rename it onto :attr:`path`.

        Idempotent. A video without frames is not kept (an MP4 with no frames plays
        nowhere).

        Returns:
            the video's path, or None when no frame was written.

        Raises:
            VideoError: flushing or finishing the file failed (the partial file is removed).
        """
        import av

        if self._closed:
            return self._result
        self._closed = True
        if self.frames_written == 0:
            self._discard()
            return None
        try:
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except (av.error.FFmpegError, OSError) as err:
            self._discard()
            raise VideoError(f"finishing video {self.path} failed: {err}.") from err
        try:
            self._partial.commit()
        except FileWriteError as err:
            raise VideoError(str(err)) from err
        self._result = self.path
        return self.path

    def abort(self) -> None:
        """Stop writing and delete the partial file; :attr:`path` is left untouched."""
        if self._closed:
            return
        self._closed = True
        self._discard()

    def _discard(self) -> None:
        container = getattr(self, "_container", None)
        if container is not None:
            # The file is deleted next, so a failure to write its trailer does not matter.
            with contextlib.suppress(Exception):
                container.close()
        self._partial.discard()

    @property
    def closed(self) -> bool:
        return self._closed


def _pick_encoder() -> str:
    found = available_h264_encoders()
    if not found:
        import av

        h264 = sorted(c for c in av.codecs_available if "264" in c)
        raise VideoError(
            f"the installed PyAV ({av.__version__}) has no H.264 encoder (tried "
            f"{', '.join(H264_ENCODERS)}; its H.264 codecs: {', '.join(h264) or 'none'}). "
            "Install PyAV's wheel from PyPI (`pip install --force-reinstall av`), which "
            "bundles libx264."
        )
    return found[0]


def _import_av() -> Any:
    try:
        import av
    except ImportError as err:
        raise VideoError(
            "writing H.264 videos needs PyAV, which is not installed; run `pip install av`."
        ) from err
    return av


def _check_video(fps: float, width: int, height: int, crf: int) -> None:
    if not (math.isfinite(fps) and fps > 0):
        raise ExportInputError(f"fps must be a positive number, got {fps}.")
    if width < 1 or height < 1:
        raise ExportInputError(f"video size must be at least 1x1, got {width}x{height}.")
    if not 0 <= crf <= 51:
        raise ExportInputError(f"crf must lie in 0..51 (23 is the default), got {crf}.")


def _partial_video(path: Path) -> Partial:
    """The atomic writer of the video (its folder must exist)."""
    if not path.parent.is_dir():
        raise VideoError(f"cannot write video {path}: folder {path.parent} does not exist.")
    try:
        return Partial(path)
    except FileWriteError as err:
        raise VideoError(str(err)) from err
