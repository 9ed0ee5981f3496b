"""Pass 2's frame stream: lazy decoding gives the frames eager decoding gives."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.logs import open_log
from semfuse_cli.pipeline.context import read_context
from semfuse_cli.pipeline.stream import FrameStream
from semfuse_cli.pipeline.timing import StageTimer
from semfuse_cli.pipeline.topics import select_topics
from semfuse_cli.sync import SyncConfig, SyncedImage, SyncedScan, SyncGeometry

SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "urban_flight.mcap"


def _run(lazy: bool) -> tuple[list[SyncedScan], list[SyncedImage], StageTimer]:
    timer = StageTimer()
    scans: list[SyncedScan] = []
    images: list[SyncedImage] = []
    with open_log(SAMPLE, mcap_library=True) as log:
        sel = select_topics(log.topics)
        ctx = read_context(log, sel, GeometryConfig())
        geometry = SyncGeometry(ctx.trajectory, ctx.tf, ctx.camera_infos)
        stream = FrameStream(log, sel, SyncConfig(), geometry, image_path=True, timer=timer)
        for kind, item in stream.events(lazy=lazy):
            if isinstance(item, SyncedScan):
                scans.append(stream.resolve_scan(item))
            elif len(images) % 3 == 0 or not lazy:  # the lazy run keeps every third frame
                image = stream.resolve_image(item)
                assert image is not None and kind == "image"
                images.append(image)
            else:
                images.append(item)
    return scans, images, timer


def test_lazy_frames_decode_only_when_resolved_and_equal_the_eager_ones() -> None:
    eager_scans, eager_images, eager_timer = _run(lazy=False)
    lazy_scans, lazy_images, lazy_timer = _run(lazy=True)
    assert len(lazy_scans) == len(eager_scans) == 19  # the last scan has no pose
    for a, b in zip(eager_scans, lazy_scans, strict=True):
        assert a.rgb is not None and b.rgb is not None and a.depth is not None
        assert b.depth is not None
        assert (a.rgb.stamp_ns, a.dt_rgb_ns, a.dt_thermal_ns) == (
            b.rgb.stamp_ns,
            b.dt_rgb_ns,
            b.dt_thermal_ns,
        )
        assert np.array_equal(a.rgb.pixels, b.rgb.pixels) and a.rgb.encoding == b.rgb.encoding
        assert np.array_equal(a.depth.depth, b.depth.depth, equal_nan=True)
        assert (a.thermal is None) == (b.thermal is None)
        if a.thermal is not None and b.thermal is not None:
            assert np.array_equal(a.thermal.pixels, b.thermal.pixels)
    assert sum(s.thermal is not None for s in lazy_scans) >= 15
    assert len(lazy_images) == len(eager_images) == 60
    for k in range(0, 60, 3):
        a_img, b_img = eager_images[k], lazy_images[k]
        assert np.array_equal(a_img.rgb.pixels, b_img.rgb.pixels)
    # Eager: all 60 RGB frames decoded. Lazy: the scans' 20 (nearest to a scan) and every
    # third image-path frame; a frame both paths use is decoded once.
    eager = len(eager_timer.samples["decode_rgb"])
    lazy = len(lazy_timer.samples["decode_rgb"])
    used = {s.rgb.stamp_ns for s in lazy_scans if s.rgb is not None}
    used |= {lazy_images[k].rgb.stamp_ns for k in range(0, 60, 3)}
    assert eager == 60 and lazy == len(used) < 60
    # Frames left pending carry no pixels.
    assert lazy_images[1].rgb.pixels.size == 0
