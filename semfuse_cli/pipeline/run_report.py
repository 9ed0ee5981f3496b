"""The parts of ``run.json`` that describe what a run found and used: the log context,
the cameras, the LiDAR adaptation, the library versions."""

from __future__ import annotations

import dataclasses
import platform
import sys
import time
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from semfuse_cli import __version__
from semfuse_cli.geometry.calibration import CameraModels
from semfuse_cli.logs import Log
from semfuse_cli.pipeline.context import LogContext
from semfuse_cli.pipeline.image_stage import ImageCounts, ImageStage
from semfuse_cli.pipeline.perception import Perception
from semfuse_cli.pipeline.scan_stage import ScanStage
from semfuse_cli.pipeline.stream import FrameStream
from semfuse_cli.pipeline.topics import TopicSelection


def camera_report(
    selection: TopicSelection,
    stream: FrameStream,
    *,
    perception: Perception,
    models: Mapping[str, CameraModels],
    scans: ScanStage | None,
    images: Mapping[str, ImageStage],
) -> dict[str, Any]:
    """``run.json``'s ``cameras``: per camera its topics, frame, the scans it saw, its
    image path's counts and sync, and its models' timing."""
    out: dict[str, Any] = {}
    syncs = {sync.camera: sync for sync, _ in stream.image_syncs}
    scan_counts = scans.counts.cameras if scans is not None else {}
    for cam in selection.cameras:
        model = models.get(cam.key)
        frame = model.first.frame_id if model is not None else None
        entry: dict[str, Any] = {**cam.as_dict(), "frame_id": frame}
        entry["cloud"] = dict(scan_counts.get(cam.name, {}))
        if scans is not None and scans.budget.gate.period_ns:
            entry["cloud"]["frames_over_budget"] = scans.budget.gate.skipped.get(frame or "", 0)
            entry["cloud"]["scans_with_held_frame"] = scans.budget.hold.used.get(frame or "", 0)
        stage = images.get(cam.name)
        if stage is not None:
            entry["image_path"] = dataclasses.asdict(stage.counts)
            if stage.gate.period_ns:
                entry["image_path"]["frames_over_budget"] = stage.gate.skipped.get(frame or "", 0)
        sync = syncs.get(cam.name)
        if sync is not None:
            entry["image_sync"] = sync.diagnostics().to_dict()
        timer = perception.camera_timers.get(frame or "")
        if timer is not None:
            entry["timing_ms"] = timer.summary()
        out[cam.name] = entry
    return out


def adaptation_report(perception: Perception) -> dict[str, Any] | None:
    """``run.json``'s ``lidar_adaptation``: the log's channel statistics (None: none)."""
    stats = perception.adaptation
    if stats is None:
        return None
    lidar = perception.lidar_raw
    return {
        "adapted_channels": list(lidar.spec.adapt_channels) if lidar else [],
        "channels": list(stats.channels),
        "mean": [round(float(v), 5) for v in stats.mean],
        "std": [round(float(v), 5) for v in stats.std],
        "pixels": int(stats.count),
    }


def image_counts(stages: Iterable[ImageStage]) -> ImageCounts:
    """The image path's counts over every RGB camera."""
    total = ImageCounts()
    for stage in stages:
        for f in dataclasses.fields(ImageCounts):
            setattr(total, f.name, getattr(total, f.name) + getattr(stage.counts, f.name))
    return total


def context_report(ctx: LogContext) -> dict[str, Any]:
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


def versions() -> dict[str, str]:
    import cv2
    import onnxruntime

    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "numpy": np.__version__,
        "onnxruntime": onnxruntime.__version__,
        "opencv": cv2.__version__,
    }


def run_header(
    log: Log,
    selection: TopicSelection,
    ctx: LogContext,
    perception: Perception,
    *,
    window: tuple[int | None, int | None],
    max_scans: int | None,
    deskew: Mapping[str, object],
    sources: Iterable[str],
) -> dict[str, Any]:
    """``run.json``'s description of the run before it starts: versions, the input and
    its window, the topics, the context, deskewing, the models and the LiDAR adaptation."""
    paths = getattr(log, "paths", None)
    out: dict[str, Any] = {
        "semfuse": __version__,
        "versions": versions(),
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "input": {
            "log": log.name,
            "files": [str(p) for p in paths] if paths else [log.name],
            "start_ns": log.start_ns,
            "end_ns": log.end_ns,
            "window_start_ns": window[0],
            "window_end_ns": window[1],
            "max_scans": max_scans,
        },
        "topics": selection.as_dict(),
        "context": context_report(ctx),
        "deskew": dict(deskew),
        "models": dict(perception.names),
        "sources": list(sources),
    }
    adaptation = adaptation_report(perception)
    if adaptation is not None:
        out["lidar_adaptation"] = adaptation
    return out
