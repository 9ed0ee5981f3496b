"""H.264 videos: decode back with PyAV and check codec, pixel format, size, count, colours."""

from __future__ import annotations

import struct
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.export import (
    ExportInputError,
    VideoError,
    VideoWriter,
    available_h264_encoders,
    fps_from_stamps,
    partial_path,
)
from semfuse_cli.taxonomy import load_taxonomy

av = pytest.importorskip("av", reason="PyAV (`pip install av`) writes the H.264 videos")


def _frames(n: int, width: int, height: int) -> list[NDArray[np.uint8]]:
    """Smooth moving gradients: what a codec reproduces well (like camera images)."""
    yy, xx = np.mgrid[0:height, 0:width]
    out = []
    for i in range(n):
        r = (xx * 255 // max(width - 1, 1) + 4 * i) % 256
        g = yy * 255 // max(height - 1, 1)
        b = np.full_like(xx, 40 + 10 * i)
        out.append(np.stack([r, g, b], axis=-1).astype(np.uint8))
    return out


def _decode(path: Path) -> tuple[list[NDArray[np.uint8]], dict[str, object]]:
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        info: dict[str, object] = {
            "codec": stream.codec_context.name,
            "pix_fmt": stream.codec_context.pix_fmt,
            "size": (stream.codec_context.width, stream.codec_context.height),
            "rate": stream.average_rate,
            "duration_s": float(stream.duration * stream.time_base),
            "colorspace": stream.codec_context.colorspace,
        }
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(stream)]
    return frames, info


def _top_level_atoms(path: Path) -> list[str]:
    data = path.read_bytes()
    atoms, pos = [], 0
    while pos + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[pos : pos + 8])
        atoms.append(kind.decode("latin-1"))
        if size == 1:
            size = struct.unpack(">Q", data[pos + 8 : pos + 16])[0]
        pos += size if size else len(data)
    return atoms


def test_libx264_is_available_in_the_pyav_wheel() -> None:
    assert available_h264_encoders()[0] == "libx264"


def test_video_decodes_as_browser_playable_h264(tmp_path: Path) -> None:
    frames = _frames(12, 64, 48)
    target = tmp_path / "fused.mp4"
    with VideoWriter(target, fps=5.0, width=64, height=48) as vw:
        for f in frames:
            vw.write(f)
        assert partial_path(target).exists() and not target.exists()
    assert vw.frames_written == 12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fused.mp4"]
    decoded, info = _decode(target)
    assert info["codec"] == "h264"
    assert info["pix_fmt"] == "yuv420p"
    assert info["size"] == (64, 48)
    assert info["rate"] == 5
    assert info["duration_s"] == pytest.approx(12 / 5.0, abs=0.01)
    assert info["colorspace"] == 1  # tagged BT.709
    assert len(decoded) == 12
    assert decoded[0].shape == (48, 64, 3)
    mae = np.abs(decoded[0].astype(np.int16) - frames[0].astype(np.int16)).mean()
    assert mae < 3.0
    # faststart: the index (moov) comes before the media data (mdat)
    atoms = _top_level_atoms(target)
    assert atoms[0] == "ftyp" and atoms.index("moov") < atoms.index("mdat")


def test_label_colours_survive_encoding_in_rgb_order(tmp_path: Path) -> None:
    colors = load_taxonomy().colors[[0, 8, 9, 11]]  # road, sky, person, car
    frame = np.repeat(np.repeat(colors.reshape(2, 2, 3), 32, axis=0), 32, axis=1)
    with VideoWriter(tmp_path / "c.mp4", fps=10, width=64, height=64, crf=18) as vw:
        for _ in range(3):
            vw.write(frame)
    decoded, _ = _decode(tmp_path / "c.mp4")
    for k, (r, c) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        block = decoded[0][r * 32 + 8 : r * 32 + 24, c * 32 + 8 : c * 32 + 24]
        mean = block.reshape(-1, 3).mean(axis=0)
        np.testing.assert_allclose(mean, colors[k], atol=4.0)


def test_odd_size_is_padded_to_even_by_repeating_the_edge(tmp_path: Path) -> None:
    frames = _frames(4, 65, 49)
    with VideoWriter(tmp_path / "odd.mp4", fps=10, width=65, height=49) as vw:
        assert vw.encoded_size == (66, 50)
        for f in frames:
            vw.write(f)
    decoded, info = _decode(tmp_path / "odd.mp4")
    assert info["size"] == (66, 50)
    assert len(decoded) == 4
    mae = np.abs(decoded[0][:49, :65].astype(np.int16) - frames[0].astype(np.int16)).mean()
    assert mae < 3.0
    edge = np.abs(decoded[0][:, 65].astype(np.int16) - decoded[0][:, 64].astype(np.int16))
    assert edge.mean() < 3.0


def test_grey_frames_and_fractional_rate(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "g.mp4", fps=29.97, width=32, height=32) as vw:
        for i in range(3):
            vw.write(np.full((32, 32), 50 * i + 20, dtype=np.uint8))
    decoded, info = _decode(tmp_path / "g.mp4")
    assert info["rate"] == Fraction(2997, 100)
    assert len(decoded) == 3
    np.testing.assert_allclose(decoded[2].mean(axis=(0, 1)), [120, 120, 120], atol=2.0)


def test_close_is_idempotent_and_write_after_close_fails(tmp_path: Path) -> None:
    vw = VideoWriter(tmp_path / "v.mp4", fps=10, width=16, height=16)
    vw.write(np.zeros((16, 16, 3), np.uint8))
    assert vw.close() == tmp_path / "v.mp4"
    assert vw.close() == tmp_path / "v.mp4"
    assert vw.closed
    with pytest.raises(VideoError, match="already closed"):
        vw.write(np.zeros((16, 16, 3), np.uint8))


def test_video_without_frames_is_not_kept(tmp_path: Path) -> None:
    vw = VideoWriter(tmp_path / "empty.mp4", fps=10, width=16, height=16)
    assert vw.close() is None
    assert list(tmp_path.iterdir()) == []


def test_abort_deletes_the_partial_file_and_keeps_the_old_video(tmp_path: Path) -> None:
    target = tmp_path / "v.mp4"
    target.write_bytes(b"previous video")
    vw = VideoWriter(target, fps=10, width=16, height=16)
    vw.write(np.zeros((16, 16, 3), np.uint8))
    vw.abort()
    vw.abort()
    assert vw.close() is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
    assert target.read_bytes() == b"previous video"


def test_error_in_the_block_aborts_but_ctrl_c_keeps_finished_frames(tmp_path: Path) -> None:
    frames = _frames(5, 32, 32)
    with pytest.raises(RuntimeError), VideoWriter(tmp_path / "a.mp4", 10, 32, 32) as vw:
        vw.write(frames[0])
        raise RuntimeError("a stage failed")
    with pytest.raises(KeyboardInterrupt), VideoWriter(tmp_path / "b.mp4", 10, 32, 32) as vw:
        for f in frames[:3]:
            vw.write(f)
        raise KeyboardInterrupt
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.mp4"]
    decoded, _ = _decode(tmp_path / "b.mp4")
    assert len(decoded) == 3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fps": 0.0}, "fps must be a positive number"),
        ({"fps": float("nan")}, "fps must be a positive number"),
        ({"width": 0}, "video size must be at least 1x1"),
        ({"crf": 60}, r"crf must lie in 0\.\.51"),
    ],
)
def test_bad_settings(tmp_path: Path, kwargs: dict[str, float], match: str) -> None:
    args: dict[str, float] = {"fps": 10.0, "width": 16, "height": 16}
    args.update(kwargs)
    with pytest.raises(ExportInputError, match=match):
        VideoWriter(
            tmp_path / "v.mp4",
            args["fps"],
            int(args["width"]),
            int(args["height"]),
            crf=int(args.get("crf", 23)),
        )


def test_bad_frames_missing_folder_and_unknown_encoder(tmp_path: Path) -> None:
    with VideoWriter(tmp_path / "v.mp4", fps=10, width=16, height=8) as vw:
        with pytest.raises(ExportInputError, match=r"must be \(8, 16, 3\) uint8 RGB"):
            vw.write(np.zeros((16, 8, 3), np.uint8))
        with pytest.raises(ExportInputError, match="got \\(8, 16, 3\\) float32"):
            vw.write(np.zeros((8, 16, 3), np.float32))
    with pytest.raises(VideoError, match=r"folder .* does not exist"):
        VideoWriter(tmp_path / "no" / "v.mp4", fps=10, width=16, height=16)
    with pytest.raises(VideoError, match=r"cannot open H\.264 video"):
        VideoWriter(tmp_path / "v.mp4", fps=10, width=16, height=16, encoder="no_such_codec")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_fps_from_stamps() -> None:
    ms = 1_000_000
    assert fps_from_stamps([0, 100 * ms, 200 * ms, 350 * ms, 450 * ms]) == 10.0
    assert fps_from_stamps([0, 33_366_667, 66_733_334]) == pytest.approx(29.97, abs=1e-3)
    assert fps_from_stamps([5], default=12.5) == 12.5
    assert fps_from_stamps([5, 5]) == 10.0
