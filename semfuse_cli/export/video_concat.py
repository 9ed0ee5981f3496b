"""Videos joined end to end without re-encoding (``process --workers``: one video per time
window, stitched in order).

The parts are MP4 files :class:`~semfuse_cli.export.video.VideoWriter` wrote with the same
settings: their H.264 packets are copied into one MP4 (``+faststart``), each part's
timestamps moved past the frames before it, so frame ``i`` of the result still shows at
``i / fps``. Parts whose streams differ (another frame size, so other codec parameters)
cannot be copied; they are decoded and encoded again at the first part's size.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from semfuse_cli.export.atomic import Partial
from semfuse_cli.export.errors import VideoError
from semfuse_cli.export.video import VideoWriter, _import_av
from semfuse_cli.io.errors import FileWriteError


def concat_videos(parts: Sequence[Path], target: Path, *, threads: int = 1) -> Path:
    """Join ``parts`` (in order) into ``target``, atomically; returns ``target``.

    Raises:
        VideoError: no part, a part that does not read, or the file cannot be written.
    """
    if not parts:
        raise VideoError(f"no video to join into {target}.")
    av = _import_av()
    try:
        same = len({_signature(av, p) for p in parts}) == 1
    except (av.error.FFmpegError, OSError) as err:
        raise VideoError(f"cannot read a video part to join into {target}: {err}.") from err
    if not same:
        return _reencode(av, parts, target, threads)
    try:
        partial = Partial(target)
    except FileWriteError as err:
        raise VideoError(str(err)) from err
    try:
        _copy_packets(av, parts, partial.tmp)
        partial.commit()
    except (av.error.FFmpegError, OSError, FileWriteError) as err:
        partial.discard()
        raise VideoError(f"joining the videos into {target} failed: {err}.") from err
    except BaseException:
        partial.discard()
        raise
    return target


def _signature(av: Any, path: Path) -> tuple[Any, ...]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        ctx = stream.codec_context
        return (ctx.name, ctx.width, ctx.height, bytes(ctx.extradata or b""), stream.time_base)


def _copy_packets(av: Any, parts: Sequence[Path], tmp: Path) -> None:
    with av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"}) as out:
        stream = None
        offset = 0
        for part in parts:
            with av.open(str(part)) as source:
                video = source.streams.video[0]
                if stream is None:
                    stream = out.add_stream_from_template(video)
                step = round(1 / (video.average_rate * video.time_base))
                frames = 0
                for packet in source.demux(video):
                    if packet.dts is None:  # the demuxer's end-of-stream packet
                        continue
                    packet.pts += offset
                    packet.dts += offset
                    packet.stream = stream
                    out.mux(packet)
                    frames += 1
                offset += frames * step


def _reencode(av: Any, parts: Sequence[Path], target: Path, threads: int) -> Path:
    """Decode every part and encode it into ``target`` at the first frame's size."""
    writer: VideoWriter | None = None
    try:
        for part in parts:
            with av.open(str(part)) as source:
                video = source.streams.video[0]
                for frame in source.decode(video):
                    image = frame.to_ndarray(format="rgb24")
                    if writer is None:
                        fps = float(video.average_rate or 10)
                        height, width = image.shape[:2]
                        writer = VideoWriter(target, fps, width, height, threads=threads)
                    if image.shape[:2] != (writer.height, writer.width):
                        import cv2

                        image = cv2.resize(image, (writer.width, writer.height))
                    writer.write(image)
    except (av.error.FFmpegError, OSError) as err:
        if writer is not None:
            writer.abort()
        raise VideoError(f"joining the videos into {target} failed: {err}.") from err
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    if writer is None or writer.close() is None:
        raise VideoError(f"the videos to join into {target} hold no frame.")
    return target
