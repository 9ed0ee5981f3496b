"""Training data from the simulator: short flights, cached as ``.npz`` under ``build/``.

Each flight is simulated once (``semfuse_cli.sim``) into ``<data>/<name>.mcap`` and read back
through semfuse's own log reader and decoders, so the models see exactly what the pipeline
feeds them. Arrays are cached in ``<data>/<name>.npz``; a second run reuses them.

Example::

    flight = load_flight(Path("build/train_data"), FLIGHTS["uav_s1"])
    flight["rgb"].shape  # (N, 240, 424, 3) uint8
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import F32, U8, U16, Array, Bool
from semfuse_cli.logs import decode_message, open_log
from semfuse_cli.sim import SimConfig, preset_config, simulate
from semfuse_cli.sim.config import uniform_beams

#: The bundled sample flight (sample_logs/urban_flight.mcap) is seed 7: never trained on.
SAMPLE_SEED = 7


@dataclass(frozen=True, slots=True)
class FlightSpec:
    """One simulated flight: platform, seed, length and which sensors are kept."""

    name: str
    kind: str  # "uav" or "car"
    seed: int
    duration_s: float
    start_fraction: float
    camera_hz: float = 0.0  # 0: camera off
    thermal_hz: float = 0.0
    lidar_hz: float = 0.5
    lidar_full: bool = False  # uav: OS0-128 x 1024 (else a cheap 64 x 512 the flight ignores)


TRAIN_SEEDS = (1, 2, 3, 4, 5, 6, 8, 9)
UAV_HELDOUT_SEED = 11
CAR_HELDOUT_SEED = 12


def _flights() -> dict[str, FlightSpec]:
    out: dict[str, FlightSpec] = {}
    for i, seed in enumerate(TRAIN_SEEDS):
        frac = (0.13 * i) % 1.0
        out[f"uav_s{seed}"] = FlightSpec(f"uav_s{seed}", "uav", seed, 20.0, frac, 3.0, 3.0)
        out[f"car_s{seed}"] = FlightSpec(f"car_s{seed}", "car", seed, 20.0, frac, lidar_hz=4.0)
    h = UAV_HELDOUT_SEED
    out[f"uav_s{h}"] = FlightSpec(f"uav_s{h}", "uav", h, 10.0, 0.4, 3.0, 3.0, 2.0, True)
    c = CAR_HELDOUT_SEED
    out[f"car_s{c}"] = FlightSpec(f"car_s{c}", "car", c, 10.0, 0.4, lidar_hz=2.0)
    assert all(f.seed != SAMPLE_SEED for f in out.values())
    return out


FLIGHTS = _flights()
UAV_TRAIN = [f"uav_s{s}" for s in TRAIN_SEEDS]
CAR_TRAIN = [f"car_s{s}" for s in TRAIN_SEEDS]
UAV_HELDOUT = f"uav_s{UAV_HELDOUT_SEED}"
CAR_HELDOUT = f"car_s{CAR_HELDOUT_SEED}"


def sim_config(spec: FlightSpec) -> SimConfig:
    """The simulator config of a flight (reduced camera sizes and rates, no annotated map)."""
    lidar = "hdl-64" if spec.kind == "car" else "os0-128"
    columns = 1024 if spec.lidar_full else 512
    base = preset_config(
        duration_s=spec.duration_s,
        seed=spec.seed,
        lidar=lidar,
        columns=columns,
        camera=spec.camera_hz > 0,
        thermal=spec.thermal_hz > 0,
    )
    li = replace(base.lidar, rate_hz=spec.lidar_hz)
    if spec.kind == "uav" and not spec.lidar_full:
        li = replace(li, beam_altitudes_deg=uniform_beams(45.0, -45.0, 32))
    cam = replace(
        base.camera,
        intrinsics=base.camera.intrinsics.scaled(424, 240),
        rate_hz=max(spec.camera_hz, 1.0),
        depth=False,
    )
    th = replace(
        base.thermal,
        intrinsics=base.thermal.intrinsics.scaled(320, 256),
        rate_hz=max(spec.thermal_hz, 1.0),
    )
    platform = replace(base.platform, start_fraction=spec.start_fraction)
    odom = replace(base.odometry, rate_hz=10.0)
    gt = replace(base.ground_truth, annotated_map=False)
    return replace(
        base,
        lidar=li,
        cameras=(cam,),
        thermal=th,
        platform=platform,
        odometry=odom,
        ground_truth=gt,
    )


def _boxes(text: str) -> F32:
    """GT boxes JSON as ``(M, 5)`` rows ``x0, y0, x1, y1, fused_id``."""
    d = json.loads(text)
    b = np.asarray(d["boxes"], np.float32).reshape(-1, 4)
    c = np.asarray(d["class_ids"], np.float32).reshape(-1, 1)
    return np.concatenate([b, c], axis=1)


def _gt_lidar_labels(data: object) -> U8:
    raw = np.frombuffer(bytes(data.data), np.uint8)  # type: ignore[attr-defined]
    step = int(data.point_step)  # type: ignore[attr-defined]
    return raw.reshape(-1, step)[:, 0].copy()


def _paired_frames(
    name: str,
    frames: Mapping[int, Array],
    labels: Mapping[int, U8],
    boxes: Mapping[int, F32],
) -> dict[str, Array]:
    """A camera's frames, label images and boxes (frame index first) at the stamps that
    have all three."""
    keys = sorted(set(frames) & set(labels) & set(boxes))
    return {
        name: np.stack([frames[k] for k in keys]),
        f"{name}_labels": np.stack([labels[k] for k in keys]),
        f"{name}_boxes": np.concatenate(
            [
                np.c_[np.full((len(boxes[k]), 1), i, np.float32), boxes[k]]
                for i, k in enumerate(keys)
            ]
        ),
    }


def extract(log_path: Path, spec: FlightSpec) -> dict[str, Array]:
    """The arrays of one simulated log, paired by stamp."""
    cam: dict[int, U8] = {}
    cam_lab: dict[int, U8] = {}
    cam_box: dict[int, F32] = {}
    th: dict[int, U16] = {}
    th_lab: dict[int, U8] = {}
    th_box: dict[int, F32] = {}
    scans: dict[int, tuple[F32, F32, Bool]] = {}
    scan_lab: dict[int, U8] = {}
    shape = (0, 0)
    want = spec.kind == "car" or spec.lidar_full
    with open_log(log_path) as log:
        for msg in log.messages():
            t, topic = msg.topic, msg.topic
            stamp = (
                int(msg.data.header.stamp.sec) * 10**9 + int(msg.data.header.stamp.nanosec)
                if hasattr(msg.data, "header")
                else 0
            )
            if t == "/camera/color/image_raw/compressed":
                cam[stamp] = decode_message(msg).pixels  # type: ignore[union-attr,assignment]
            elif t == "/ground_truth/camera/labels":
                cam_lab[stamp] = decode_message(msg).pixels  # type: ignore[union-attr,assignment]
            elif t == "/thermal/image_raw":
                th[stamp] = decode_message(msg).pixels  # type: ignore[union-attr,assignment]
            elif t == "/ground_truth/thermal/labels":
                th_lab[stamp] = decode_message(msg).pixels  # type: ignore[union-attr,assignment]
            elif topic in ("/ground_truth/camera/boxes", "/ground_truth/thermal/boxes"):
                d = json.loads(msg.data.data)
                target = cam_box if "camera" in topic else th_box
                target[int(d["stamp_ns"])] = _boxes(msg.data.data)
            elif want and t in ("/ouster/points", "/velodyne_points"):
                scan = decode_message(msg)
                assert scan.shape is not None  # type: ignore[union-attr]
                shape = scan.shape  # type: ignore[union-attr]
                scans[stamp] = (scan.xyz, scan.intensity, scan.valid)  # type: ignore[union-attr]
            elif want and t == "/ground_truth/lidar/labels":
                scan_lab[stamp] = _gt_lidar_labels(msg.data)
    out: dict[str, Array] = {}
    if cam:
        out.update(_paired_frames("rgb", cam, cam_lab, cam_box))
    if th:
        out.update(_paired_frames("thermal", th, th_lab, th_box))
    if scans:
        keys = sorted(set(scans) & set(scan_lab))
        out["lidar_xyz"] = np.stack([scans[k][0] for k in keys]).astype(np.float32)
        out["lidar_intensity"] = np.stack([scans[k][1] for k in keys]).astype(np.float32)
        out["lidar_valid"] = np.stack([scans[k][2] for k in keys])
        out["lidar_labels"] = np.stack([scan_lab[k] for k in keys])
        out["lidar_shape"] = np.asarray(shape, np.int64)
    return out


def load_flight(data_dir: Path, spec: FlightSpec) -> dict[str, Array]:
    """The cached arrays of a flight, simulating it first when the cache is missing."""
    data_dir.mkdir(parents=True, exist_ok=True)
    cache = data_dir / f"{spec.name}.npz"
    if not cache.is_file():
        log_path = data_dir / f"{spec.name}.mcap"
        t0 = time.perf_counter()
        simulate(log_path, sim_config(spec), overwrite=True)  # a log it left before
        t1 = time.perf_counter()
        arrays = extract(log_path, spec)
        np.savez(cache, **arrays)  # type: ignore[arg-type]
        log_path.unlink()
        print(
            f"  simulated {spec.name}: {t1 - t0:.1f} s sim, {time.perf_counter() - t1:.1f} s read"
        )
    with np.load(cache) as z:
        return {k: z[k] for k in z.files}
