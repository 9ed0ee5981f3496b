"""Small stand-in ONNX models for pipeline tests (the bundled models are tested in
tests/models). They run through the real manifests, decoders and runtime, so the pipeline
is exercised end to end without depending on trained weights."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from models_testdata import constant_graph, conv1x1_graph, write_manifest

from semfuse_cli.logs import open_log, open_writer
from semfuse_cli.logs.records import LogMessage

SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "urban_flight.mcap"
SAMPLE_MAP = SAMPLE.with_suffix(".ply")
REAL = Path(__file__).resolve().parents[3] / "shared" / "real"


def standin_models(folder: Path) -> dict[str, Path]:
    """Four tiny models: a 1x1-conv RGB segmenter (15 classes), a constant YOLOv8 detector
    for RGB and for thermal (one confident person box), a 1x1-conv LiDAR segmenter."""
    rng = np.random.default_rng(0)
    seg = conv1x1_graph(
        folder / "seg" / "model.onnx",
        rng.normal(0, 1, (15, 3)).astype(np.float32),
        np.zeros(15, np.float32),
        48,
        80,
    )
    write_manifest(
        seg.parent / "manifest.yaml",
        """\
        role: image_segmentation
        input: {width: 80, height: 48}
        label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: pole, 5: traffic_sign,
                    6: vegetation, 7: terrain, 8: sky, 9: person, 10: bicycle, 11: car,
                    12: truck, 13: water, 14: other_object}
        """,
    )
    raw = np.zeros((1, 84, 3), np.float32)  # yolov8: (1, 4 + classes, anchors), cx cy w h
    raw[0, :4, 0] = [32, 32, 16, 24]
    raw[0, 4, 0] = 0.9  # coco person
    paths = {"rgb_segmentation": seg.parent / "manifest.yaml"}
    for role, channels in (("rgb_detection", 3), ("thermal_detection", 1)):
        onnx = constant_graph(
            folder / role / "model.onnx", {"output0": raw}, input_shape=(1, channels, 64, 64)
        )
        paths[role] = write_manifest(
            onnx.parent / "manifest.yaml",
            f"""\
            role: detection
            input: {{width: 64, height: 64, channels: {channels}}}
            decoder: yolov8
            label_map: coco_contiguous
            postprocess: {{score_threshold: 0.5}}
            """,
        )
    lidar = conv1x1_graph(
        folder / "lidar" / "model.onnx",
        rng.normal(0, 1, (15, 5)).astype(np.float32),
        np.zeros(15, np.float32),
        64,
        512,
    )
    paths["lidar_segmentation"] = write_manifest(
        lidar.parent / "manifest.yaml",
        """\
        role: lidar_segmentation
        input: {width: 512, height: 64}
        label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: pole, 5: traffic_sign,
                    6: vegetation, 7: terrain, 8: sky, 9: person, 10: bicycle, 11: car,
                    12: truck, 13: water, 14: other_object}
        """,
    )
    return paths


def standin_config(folder: Path, **sections: object) -> Path:
    """A config file using the stand-in models, plus any other sections."""
    models = {role: str(p) for role, p in standin_models(folder / "models").items()}
    data: dict[str, object] = {"models": {**models, "adaptation_scans": 5}}
    for key, value in sections.items():
        if key == "models" and isinstance(value, dict):
            data["models"] = {**models, **value}
        else:
            data[key] = value
    path = folder / "config.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def rewrite_sample(
    dst: Path, change: Callable[[LogMessage], Any], *, seconds: float | None = None
) -> Path:
    """The sample flight (its first ``seconds``, or all of it) with each message's data
    replaced by ``change(message)`` (the message's own data to keep it, None to leave the
    message out), as MCAP."""
    with open_log(SAMPLE) as log, open_writer(dst, "mcap") as writer:
        end = None
        if seconds is not None and log.start_ns is not None:
            end = log.start_ns + int(seconds * 1e9)
        for msg in log.messages(None, None, end):
            data = change(msg)
            if data is not None:
                latched = msg.topic == "/tf_static"
                writer.write(msg.topic, msg.msgtype, msg.log_time_ns, data, latched=latched)
    return dst


def with_stamp(data: Any, stamp_ns: int) -> Any:
    """A copy of a message with its header stamp set."""
    stamp = dataclasses.replace(
        data.header.stamp, sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
    )
    return dataclasses.replace(data, header=dataclasses.replace(data.header, stamp=stamp))
