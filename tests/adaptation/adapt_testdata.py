"""Tiny processed runs for the adaptation tests, made by hand (no pipeline run).

A 16-beam x 64-column LiDAR 3 m above the ground flies along x; it sees the ground (road
ahead, terrain behind), a round wall (building) 8 m away and a person in front. A run
folder holds what ``semfuse process`` writes for such a log: the marker, ``config.yaml``,
``run.json`` (complete, the log and the LiDAR topic) and one cloud per scan with the valid
returns in scan order, the fused labels (true inside the camera's view, columns 24-39,
with confident scores; the LiDAR network's guess outside), ``label_lidar``,
``label_image``, ``entropy``, ``in_fov``, ``range`` and the fused scores.

A tiny base model (:func:`tiny_base`): semfuse's LiDAR network at 16 x 64, randomly
initialized, exported to ONNX with a manifest.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from semfuse_cli.export import RunFolder, write_labeled_cloud
from semfuse_cli.fusion._scores import labels_and_entropy
from semfuse_cli.geometry import point_ranges
from semfuse_cli.logs import encode, open_writer
from semfuse_cli.pipeline.config import ProcessConfig, dump_config

H, W = 16, 64
T0 = 1_700_000_000_000_000_000
STEP_NS = 100_000_000
TOPIC = "/points"
FOV_COLUMNS = (24, 40)
ROAD, BUILDING, TERRAIN, PERSON = 0, 2, 7, 9
C = 15
SCANS_DEFAULT = 3


def scan_geometry(
    beams: int = H, columns: int = W
) -> tuple[NDArray[np.float32], NDArray[np.uint8]]:
    """``(beams * columns, 3)`` points (zeros where there is no return) and true labels."""
    el = np.radians(np.linspace(15.0, -45.0, beams))[:, None]
    az = (math.pi * (1.0 - 2.0 * (np.arange(columns) + 0.5) / columns))[None, :]
    d = np.stack(
        np.broadcast_arrays(np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)), -1
    )
    wall_r = 8.0 / np.cos(el)  # the round wall at 8 m
    ground_r = np.where(el < 0, 3.0 / np.maximum(-np.sin(el), 1e-6), np.inf)
    r = np.minimum(wall_r, ground_r)
    r = np.broadcast_to(r, (beams, columns)).copy()
    labels = np.where(wall_r <= ground_r, BUILDING, np.where(np.cos(az) > 0, ROAD, TERRAIN)).astype(
        np.uint8
    )
    labels = np.broadcast_to(labels, (beams, columns)).copy()
    xyz = d * r[..., None]
    xyz[xyz[..., 2] > 4.0] = 0.0  # no return above the wall
    labels[xyz[..., 2] > 4.0] = 255
    person = (slice(beams // 2, beams // 2 + 3), slice(31, 33))  # in front, closer
    xyz[person] = d[person] * 4.0
    labels[person] = PERSON
    xyz[0, :4] = 0.0  # a few missing returns
    labels[0, :4] = 255
    return xyz.reshape(-1, 3).astype(np.float32), labels.reshape(-1)


def write_log(
    path: Path, scans: int, *, beams: int = H, columns: int = W, organized: bool = True
) -> Path:
    """An MCAP log with ``scans`` LiDAR scans at 10 Hz on :data:`TOPIC`."""
    xyz, _ = scan_geometry(beams, columns)
    fields = {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "intensity": np.linspace(0, 100, xyz.shape[0], dtype=np.float32),
    }
    h, w = (beams, columns) if organized else (1, beams * columns)
    with open_writer(path, "mcap") as writer:
        for i in range(scans):
            t = T0 + i * STEP_NS
            writer.write(
                TOPIC,
                "sensor_msgs/msg/PointCloud2",
                t,
                encode.pointcloud2(t, "lidar", fields, h, w),
            )
    return path


def fused_scores(labels: NDArray[np.uint8], confidence: float) -> NDArray[np.float32]:
    """``(N, C)`` scores with ``confidence`` on each label, the rest spread evenly."""
    n = labels.shape[0]
    scores = np.full((n, C), (1.0 - confidence) / (C - 1), np.float32)
    ok = labels < C
    scores[np.flatnonzero(ok), labels[ok]] = confidence
    scores[~ok] = 1.0 / C
    return scores


def write_run(
    folder: Path,
    log: Path,
    scans: int,
    *,
    beams: int = H,
    columns: int = W,
    with_fov: bool = True,
    status: str = "complete",
) -> Path:
    """A run folder of ``log`` as ``semfuse process`` writes it (module doc)."""
    run = RunFolder(folder)
    (folder / "config.yaml").write_text(dump_config(ProcessConfig()), encoding="utf-8")
    xyz, truth = scan_geometry(beams, columns)
    valid = np.flatnonzero(np.any(xyz != 0, axis=1))
    cols = valid % columns
    fov = with_fov & (cols >= FOV_COLUMNS[0]) & (cols < FOV_COLUMNS[1])
    rng = np.random.default_rng(0)
    in_fov_points = 0
    for i in range(scans):
        t = T0 + i * STEP_NS
        true = truth[valid]
        lidar = np.where(rng.random(valid.size) < 0.5, true, ROAD).astype(np.uint8)
        fused = np.where(fov, true, lidar).astype(np.uint8)
        scores = np.where(fov[:, None], fused_scores(fused, 0.95), fused_scores(fused, 0.3))
        labels, entropy = labels_and_entropy(scores.astype(np.float32))
        image = np.where(fov, true, 255).astype(np.uint8)
        points = xyz[valid] + np.array([0.3 * i, 0.0, 3.0], np.float32)
        write_labeled_cloud(
            run.cloud_path(i, t),
            points,
            labels,
            None,
            scores=scores.astype(np.float32),
            in_fov=fov,
            extra={
                "label_lidar": lidar,
                "label_image": image,
                "range": point_ranges(xyz[valid]).astype(np.float32),
                "entropy": entropy,
            },
            comments=[f"stamp_ns {t}", "frame_id map"],
        )
        in_fov_points += int(fov.sum())
    report: dict[str, Any] = {
        "status": status,
        "input": {"log": str(log), "files": [str(log)]},
        "topics": {"lidar": TOPIC},
        "counts": {"scans": scans, "points_in_camera_fov": in_fov_points},
    }
    if status != "incomplete":
        (folder / "run.json").write_text(json.dumps(report), encoding="utf-8")
    return folder


def tiny_torch_net() -> Any:
    """semfuse's LiDAR network with seeded random weights and BatchNorm statistics (so
    that the folding matters), in eval mode."""
    import torch

    from semfuse_cli.adaptation.net import LidarNet

    torch.manual_seed(0)
    net = LidarNet(C)
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                assert m.running_mean is not None and m.running_var is not None
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
    return net.eval()


def tiny_base(folder: Path) -> Path:
    """:func:`tiny_torch_net` at 16 x 64 as ONNX + manifest."""
    from semfuse_cli.adaptation.export import export_onnx

    folder.mkdir(parents=True, exist_ok=True)
    export_onnx(tiny_torch_net(), (1, 5, H, W), folder / "model.onnx")
    from semfuse_cli.taxonomy import load_taxonomy

    names = ", ".join(f"{i}: {n}" for i, n in enumerate(load_taxonomy().names))
    (folder / "manifest.yaml").write_text(
        f"""role: lidar_segmentation
input:
  name: range_image
  width: {W}
  height: {H}
  channels: [range, x, y, z, intensity]
  mean: [8, 0, 0, -2, 50]
  std: [4, 6, 6, 1.5, 30]
  adapt_normalization: true
decoder: {{name: segmentation_logits, params: {{output: logits}}}}
label_map: {{{names}}}
""",
        encoding="utf-8",
    )
    return folder / "manifest.yaml"


def write_truth(path: Path, scans: int, *, beams: int = H, columns: int = W) -> Path:
    """The annotated map of :func:`write_run`'s clouds: 0.25 m voxels with the true label
    of their first point (``label_set: fused`` in the sidecar)."""
    from semfuse_cli.io import ply as ply_io

    xyz, truth = scan_geometry(beams, columns)
    valid = np.flatnonzero(np.any(xyz != 0, axis=1))
    points = np.concatenate(
        [xyz[valid] + np.array([0.3 * i, 0.0, 3.0], np.float32) for i in range(scans)]
    )
    labels = np.tile(truth[valid], scans)
    keys = np.floor(points / 0.25).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    centres = ((keys[first] + 0.5) * 0.25).astype(np.float32)
    rec = np.empty(first.size, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("label", "u1")])
    rec["x"], rec["y"], rec["z"] = centres[:, 0], centres[:, 1], centres[:, 2]
    rec["label"] = labels[first]
    element = ply_io.PlyElement("vertex", first.size, ply_io.ply_properties(rec.dtype))
    ply_io.write_ply(path, element, [rec], comments=["voxel_size 0.25"])
    path.with_suffix(".yaml").write_text("voxel_size: 0.25\nlabel_set: fused\n", encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def tiny_manifest(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The manifest of :func:`tiny_base`, exported once per session (exporting is slow;
    test modules import this fixture); skipped without torch."""
    pytest.importorskip("torch")
    folder = tmp_path_factory.getbasetemp() / "tiny_base"
    manifest = folder / "manifest.yaml"
    return manifest if manifest.is_file() else tiny_base(folder)
