"""Measure the fusion (issue 6 "done when") on a simulated flight with ground truth.

Simulates a held-out UAV flight (seed 11, never trained on) or reads ``--log``, runs the
bundled models (or, with ``--stand-in``, noisy scores and boxes derived from the ground
truth), and reports:

* Table II layout: LiDAR-only, fused, both inside the camera FoV, image overlay, per-class
  IoU and mIoU against the per-point ground truth (``/ground_truth/lidar/labels``);
* person false positives inside the FoV with / without clustering and occlusion test;
* label flicker on static classes and person IoU with / without temporal smoothing;
* entropy of correct vs. wrong points and pixels.

Run::

    .venv/bin/python scripts/measure_fusion.py                 # bundled models
    .venv/bin/python scripts/measure_fusion.py --stand-in      # GT-derived stand-in
    .venv/bin/python scripts/measure_fusion.py --log flight.mcap --out report.md
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from fusion_flight import Flight, nearest, read_flight

from semfuse_cli._arrays import F32, U8, Ints
from semfuse_cli.evaluation.fusion_measure import (
    BEHIND_ANGLE_DEG,
    BEHIND_MARGIN_M,
    CloudFusionReport,
    CloudSample,
    ImageFusionReport,
    ImageSample,
    measure_cloud_fusion,
    measure_image_fusion,
)
from semfuse_cli.frames import (
    DepthFrame,
    Detections,
    ImageFrame,
    LidarScan,
)
from semfuse_cli.fusion import (
    CameraObservation,
    CloudFuser,
    FusionConfig,
    ImageFuser,
    ImageRig,
)
from semfuse_cli.geometry import CameraModel
from semfuse_cli.models import load_model
from semfuse_cli.models.catalog import BUNDLED_DIR
from semfuse_cli.models.model import DetectionModel, LidarSegmentationModel, SegmentationModel
from semfuse_cli.sim import preset_config, simulate
from semfuse_cli.sync import SyncedImage
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

ROLES = ("rgb_segmentation", "rgb_detection", "thermal_detection", "lidar_segmentation")


# -------------------------------------------------------------------------- the models
@dataclass(slots=True)
class Models:
    """The four perception outputs as functions of the frame (and its stamp)."""

    rgb_scores: Callable[[ImageFrame], F32]
    rgb_detections: Callable[[ImageFrame], Detections | None]
    thermal_detections: Callable[[ImageFrame], Detections | None]
    lidar_scores: Callable[[LidarScan], F32]
    kind: str


def bundled_models(taxonomy: Taxonomy) -> Models | None:
    """The bundled sim set (the flight is simulated), or None when a model is missing."""
    paths = [BUNDLED_DIR / "sim" / role / "manifest.yaml" for role in ROLES]
    if not all(p.is_file() for p in paths):
        return None
    seg, det, th, lidar = (load_model(p, taxonomy=taxonomy) for p in paths)
    if not (
        isinstance(seg, SegmentationModel)
        and isinstance(det, DetectionModel)
        and isinstance(th, DetectionModel)
        and isinstance(lidar, LidarSegmentationModel)
    ):
        raise SystemExit("a bundled manifest has an unexpected role; reinstall the models")
    return Models(seg.predict, det.predict, th.predict, lidar.predict, "bundled models")


def _noisy_scores(
    labels: Ints,
    *,
    c: int,
    sharp: float,
    noise: float,
    flip: float,
    rng: np.random.Generator,
    confuse: dict[int, int],
) -> F32:
    """Soft-max of ``sharp * one_hot + N(0, noise)``, with ``flip`` of the labels (and of
    the ``confuse`` classes: ``k -> confuse[k]``) replaced by a wrong class, in blobs."""
    lab = labels.astype(np.int64).copy()
    lab[lab >= c] = 0
    shape = lab.shape
    flat = lab.reshape(-1)
    wrong = rng.random(flat.size) < flip
    flat[wrong] = rng.integers(0, c, int(wrong.sum()))
    for src, dst in confuse.items():
        sel = (flat == src) & (rng.random(flat.size) < 0.7)
        flat[sel] = dst
    logits = rng.normal(0.0, noise, (flat.size, c)).astype(np.float32)
    logits[np.arange(flat.size), flat] += np.float32(sharp)
    logits -= logits.max(axis=1, keepdims=True)
    e = np.exp(logits)
    out: F32 = (e / e.sum(axis=1, keepdims=True)).astype(np.float32).reshape(*shape, c)
    return out


def stand_in_models(flight: Flight, taxonomy: Taxonomy, seed: int = 0) -> Models:
    """GT-derived stand-ins: a good camera segmentation (blurred labels, noise), a poor
    LiDAR one (persons, bikes and cars mostly confused, as in the paper's Table II), boxes
    from the ground truth with jitter and detector-like scores."""
    c = taxonomy.num_classes
    rng = np.random.default_rng(seed)
    person, bike, car, veg = (taxonomy.id_of(n) for n in ("person", "bicycle", "car", "vegetation"))
    obj = taxonomy.id_of("other_object")

    def rgb_scores(frame: ImageFrame) -> F32:
        gt = flight.rgb_gt[frame.stamp_ns]
        small = cv2.resize(
            gt, (gt.shape[1] // 4, gt.shape[0] // 4), interpolation=cv2.INTER_NEAREST
        )
        coarse = np.asarray(
            cv2.resize(small, (gt.shape[1], gt.shape[0]), interpolation=cv2.INTER_NEAREST), np.uint8
        )
        return _noisy_scores(coarse, c=c, sharp=3.0, noise=1.2, flip=0.05, rng=rng, confuse={})

    def boxes(table: dict[int, Detections], frame: ImageFrame) -> Detections | None:
        det = table.get(frame.stamp_ns)
        if det is None or len(det) == 0:
            return det
        jittered = det.boxes + rng.normal(0.0, 2.0, det.boxes.shape).astype(np.float32)
        lo = np.minimum(jittered[:, :2], jittered[:, 2:])
        hi = np.maximum(jittered[:, :2], jittered[:, 2:])
        keep = rng.random(len(det)) < 0.9
        scores = rng.uniform(0.5, 0.95, int(keep.sum())).astype(np.float32)
        boxes = np.concatenate([lo, hi], axis=1)[keep]
        return Detections(det.stamp_ns, det.frame_id, boxes, det.class_ids[keep], scores)

    def lidar_scores(scan: LidarScan) -> F32:
        gt = flight.scan_gt[scan.stamp_ns]
        return _noisy_scores(
            gt,
            c=c,
            sharp=2.0,
            noise=1.5,
            flip=0.25,
            rng=rng,
            confuse={person: veg, bike: obj, car: obj},
        )

    return Models(
        rgb_scores,
        lambda f: boxes(flight.rgb_boxes, f),
        lambda f: boxes(flight.thermal_boxes, f),
        lidar_scores,
        "STAND-IN (ground truth + noise; not the bundled models)",
    )


# --------------------------------------------------------------------------- samples
def cloud_samples(flight: Flight, models: Models, tax: Taxonomy) -> Iterator[CloudSample]:
    rgb_stamps = sorted(flight.rgb)
    th_stamps = sorted(flight.thermal)
    for t in sorted(set(flight.scans) & set(flight.scan_gt)):
        scan = flight.scans[t]
        truth = flight.scan_gt[t].copy()
        truth[truth >= tax.num_classes] = 255
        t_rgb = nearest(rgb_stamps, t + 50_000_000)  # the camera frame nearest mid-sweep
        t_th = nearest(th_stamps, t + 50_000_000)
        if not flight.trajectory.covers([t, t + 100_000_000]).all():
            continue
        rgb = thermal = None
        if t_rgb is not None:
            frame = flight.rgb[t_rgb]
            rgb = CameraObservation(
                t_rgb,
                models.rgb_scores(frame),
                models.rgb_detections(frame),
                flight.depth.get(t_rgb),
            )
        if t_th is not None:
            thermal = CameraObservation(
                t_th, detections=models.thermal_detections(flight.thermal[t_th])
            )
        yield CloudSample(scan, models.lidar_scores(scan), truth, rgb, thermal)


def image_samples(
    flight: Flight, models: Models, tax: Taxonomy, rig: ImageRig
) -> Iterator[ImageSample]:
    th_stamps = sorted(flight.thermal)
    for t in sorted(set(flight.rgb) & set(flight.rgb_gt) & set(flight.depth)):
        if not flight.trajectory.covers([t]).all():
            continue
        frame = flight.rgb[t]
        t_th = nearest(th_stamps, t)
        thermal = (
            flight.thermal.get(t_th) if t_th is not None and abs(t_th - t) < 60_000_000 else None
        )
        synced = SyncedImage(
            frame,
            depth=DepthFrame(t, frame.frame_id, flight.depth[t]),
            thermal=thermal,
            pose=flight.trajectory.pose_at(t),
        )
        obs = rig.observation(
            synced,
            models.rgb_scores(frame),
            models.rgb_detections(frame),
            models.thermal_detections(thermal) if thermal is not None else None,
        )
        truth = flight.rgb_gt[t].copy()
        truth[truth >= tax.num_classes] = 255
        yield ImageSample(obs, truth)


# ------------------------------------------------------------------ entropy vs. error
@dataclass(slots=True)
class EntropyStats:
    """Sums of the normalized entropy of correct and wrong labels."""

    sums: dict[str, float] = field(default_factory=lambda: {"correct": 0.0, "wrong": 0.0})
    counts: dict[str, int] = field(default_factory=lambda: {"correct": 0, "wrong": 0})

    def add(self, entropy: F32, labels: U8, truth: U8, c: int) -> None:
        use = truth < c
        ok = use & (labels == truth)
        bad = use & (labels != truth)
        for key, sel in (("correct", ok), ("wrong", bad)):
            self.sums[key] += float(entropy[sel].sum(dtype=np.float64))
            self.counts[key] += int(np.count_nonzero(sel))

    def mean(self, key: str) -> float:
        n = self.counts[key]
        return self.sums[key] / n if n else float("nan")


def with_cloud_entropy(
    samples: Iterator[CloudSample], fuser: CloudFuser, stats: EntropyStats, c: int
) -> Iterator[CloudSample]:
    for s in samples:
        out = fuser.fuse(s.scan, s.lidar_scores, s.rgb, s.thermal)
        fov = out.in_fov & s.scan.valid
        stats.add(out.entropy[fov], out.labels[fov], s.truth[fov], c)
        yield s


def with_image_entropy(
    samples: Iterator[ImageSample], fuser: ImageFuser, stats: EntropyStats, c: int
) -> Iterator[ImageSample]:
    for s in samples:
        out = fuser.fuse(s.observation)
        stats.add(out.entropy.ravel(), out.labels.ravel(), s.truth.ravel(), c)
        yield s


# ---------------------------------------------------------------------------- report
def report(
    cloud: CloudFusionReport,
    *,
    image: ImageFusionReport,
    cloud_entropy: EntropyStats,
    image_entropy: EntropyStats,
    tax: Taxonomy,
    header: list[str],
) -> str:
    person = tax.id_of("person")
    fp = cloud.person_false_positives
    behind = cloud.person_false_positives_behind
    lines = [*header, "", "## Semantic cloud (Table II layout, IoU in %)", "", cloud.table(tax), ""]
    lines += [
        "## Person false positives inside the camera FoV (points labeled person, truth not)",
        "",
        f"ground-truth person points in the FoV: {cloud.person_points}",
        "",
        "| variant | person FPs | of which behind a person |",
        "|---|---:|---:|",
        f"| fused (clustering + occlusion test) | {fp['fused']} | {behind['fused']} |",
        f"| fused, no clustering | {fp['no_clustering']} | {behind['no_clustering']} |",
        f"| fused, no occlusion test | {fp['no_occlusion']} | {behind['no_occlusion']} |",
        "",
        f"Behind a person: a ground-truth person point lies within {BEHIND_ANGLE_DEG} deg of "
        f"the point's direction from the LiDAR and at least {BEHIND_MARGIN_M} m nearer.",
        "",
        "## Fused image (IoU in %)",
        "",
        image.table(tax),
        "",
        "## Temporal smoothing",
        "",
        f"static-class pixel pairs compared: {image.compared_pixels} over {image.frames} frames",
        "",
        "| method | static-class flicker | person IoU |",
        "|---|---:|---:|",
    ]
    for name, flicker in image.static_flicker.items():
        iou = float(image.iou[name][person])
        lines.append(f"| {name} | {100.0 * flicker:.2f} % | {100.0 * iou:.1f} |")
    lines += [
        "",
        "## Entropy (normalized, 0..1) of correct vs. wrong labels",
        "",
        "| where | correct | wrong | points/pixels correct / wrong |",
        "|---|---:|---:|---:|",
    ]
    for name, st in (("fused cloud, camera FoV", cloud_entropy), ("fused image", image_entropy)):
        lines.append(
            f"| {name} | {st.mean('correct'):.3f} | {st.mean('wrong'):.3f} | "
            f"{st.counts['correct']} / {st.counts['wrong']} |"
        )
    return "\n".join(lines) + "\n"


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument(
        "--log", type=Path, help="a simulated log with ground truth (default: simulate one)"
    )
    parser.add_argument(
        "--seed", type=int, default=11, help="simulator seed (11: held out from training)"
    )
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds")
    parser.add_argument("--stand-in", action="store_true", help="GT-derived stand-in models")
    parser.add_argument(
        "--out", type=Path, default=Path("fusion_report.md"), help="markdown report"
    )
    return parser.parse_args(argv)


def _measure(
    flight: Flight, models: Models, tax: Taxonomy
) -> tuple[CloudFusionReport, ImageFusionReport, EntropyStats, EntropyStats]:
    """The cloud and image measurements, and the entropy of correct and wrong labels."""
    cfg = FusionConfig()
    rgb_cam = CameraModel.from_camera_info(flight.rgb_info)
    th_cam = (
        None if flight.thermal_info is None else CameraModel.from_camera_info(flight.thermal_info)
    )
    fuser = CloudFuser(
        cfg.cloud, tax, flight.trajectory, flight.tf, rgb_camera=rgb_cam, thermal_camera=th_cam
    )
    c = tax.num_classes
    cloud_entropy, image_entropy = EntropyStats(), EntropyStats()
    cloud = measure_cloud_fusion(
        with_cloud_entropy(cloud_samples(flight, models, tax), fuser, cloud_entropy, c), fuser
    )
    rig = ImageRig(
        flight.trajectory,
        flight.tf,
        flight.rgb_info.frame_id,
        None if flight.thermal_info is None else flight.thermal_info.frame_id,
    )
    entropy_fuser = ImageFuser(cfg.image, tax, rgb_cam, th_cam)
    image = measure_image_fusion(
        with_image_entropy(
            image_samples(flight, models, tax, rig), entropy_fuser, image_entropy, c
        ),
        cfg.image,
        tax,
        rgb_cam,
        th_cam,
    )
    return cloud, image, cloud_entropy, image_entropy


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    cv2.setNumThreads(1)
    start = time.perf_counter()
    tax = load_taxonomy()
    with tempfile.TemporaryDirectory() as tmp:
        log = args.log
        if log is None:
            log = Path(tmp) / "flight.mcap"
            simulate(log, preset_config(duration_s=args.duration, seed=args.seed))
        t_sim = time.perf_counter() - start
        flight = read_flight(log)
    models = None if args.stand_in else bundled_models(tax)
    if models is None:
        if not args.stand_in:
            print("bundled models are not installed; using the STAND-IN models", file=sys.stderr)
        models = stand_in_models(flight, tax)
    cloud, image, cloud_entropy, image_entropy = _measure(flight, models, tax)
    header = [
        "# Fusion measured on a simulated flight",
        "",
        f"models: **{models.kind}**; flight: "
        + (str(args.log) if args.log else f"simulated, seed {args.seed}, {args.duration} s")
        + f"; {cloud.scans} scans, {image.frames} RGB frames; "
        f"{time.perf_counter() - start:.0f} s (simulation {t_sim:.0f} s).",
        "Reproduce: `.venv/bin/python scripts/measure_fusion.py"
        + (" --stand-in" if args.stand_in else "")
        + "`",
    ]
    text = report(
        cloud,
        image=image,
        cloud_entropy=cloud_entropy,
        image_entropy=image_entropy,
        tax=tax,
        header=header,
    )
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
