"""Regenerate ``sample_logs/``: a short simulated UAV flight with every sensor.

Usage: ``python scripts/make_sample.py [FOLDER]`` (``make sample``; default ``sample_logs``).
The output is bit-identical on every run: the simulator is deterministic, the log writer
writes the same bytes for the same messages, and the README below holds no timings.

The full-resolution sensors produce ~42 MB of log per second of flight (the PointCloud2
and the noisy 16-bit depth and thermal images barely compress), so the committed sample
(at most 15 MB for the folder) trades resolution for length, as documented in its README.
"""

from __future__ import annotations

import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from semfuse_cli.sim import SimConfig, SimResult, preset_config, simulate
from semfuse_cli.sim.config import uniform_beams

SAMPLE_NAME = "urban_flight"
SAMPLE_SEED = 7
SAMPLE_DURATION_S = 2.0
MAX_FOLDER_BYTES = 15_000_000


def sample_config() -> SimConfig:
    """The sample flight: the paper's UAV at reduced sensor resolution."""
    base = preset_config(duration_s=SAMPLE_DURATION_S, seed=SAMPLE_SEED, columns=512)
    lidar = replace(base.lidar, model="OS-0-64", beam_altitudes_deg=uniform_beams(45.0, -45.0, 64))
    camera = replace(
        base.camera,
        intrinsics=base.camera.intrinsics.scaled(424, 240),
        jpeg_quality=80,
    )
    thermal = replace(base.thermal, intrinsics=base.thermal.intrinsics.scaled(320, 256))
    return replace(base, lidar=lidar, cameras=(camera,), thermal=thermal)


def _size(path: Path) -> int:
    return path.stat().st_size if path.is_file() else 0


def _files_table(result: SimResult) -> str:
    """The README's rows of the sample's files: name, bytes, what it holds."""
    cfg = result.config
    log, ply = result.log_path, result.map_path
    side = result.map_sidecar_path
    assert ply is not None and side is not None
    return "\n".join(
        f"| `{path.name}` | {_size(path):,} | {what} |"
        for path, what in (
            (log, "MCAP (ROS 2, CDR, zstd): every sensor, odometry, `/tf_static`, ground truth"),
            (
                ply,
                f"annotated map: {result.num_voxels:,} voxels of "
                f"{cfg.ground_truth.voxel_size_m} m, `x y z` float32 + `label` uint8",
            ),
            (side, "its sidecar: `voxel_size`, `label_set: fused`, class names and counts"),
        )
    )


def readme(result: SimResult, folder: Path) -> str:
    """The sample's README: how it was made and what it holds (no timings: reproducible)."""
    cfg = result.config
    log = result.log_path
    rows = "\n".join(f"| `{topic}` | {count} |" for topic, count in sorted(result.messages.items()))
    cam, th, li = cfg.camera.intrinsics, cfg.thermal.intrinsics, cfg.lidar
    files = _files_table(result)
    thermal = f"FLIR ADK-like at {th.width} x {th.height}, {cfg.thermal.rate_hz:g} Hz"
    return f"""# Sample flight: `{log.name}`

A {cfg.duration_s:g} s synthetic flight of the paper's UAV (DJI M210, Bultmann et al. 2021,
Sec. III-A) ~{cfg.platform.height_m:g} m above a procedural city, made by `semfuse simulate`'s
library (`semfuse_cli.sim`) with seed {cfg.seed}. Regenerate it bit-identically with
`make sample` (`python scripts/make_sample.py sample_logs`).

It shows the start of a clockwise loop around a city block, nose along the street: persons
on both sidewalks and one crossing the street, a cyclist riding ahead, parked and moving
cars and trucks, lamp posts, signs, trees, fences and buildings of several shapes; the
LiDAR sees the whole neighbourhood, the cameras look ahead and 45 deg down.

| file | bytes | what |
|---|---|---|
{files}

## Sensors (resolution reduced to fit 15 MB; rates as on the UAV)

- LiDAR: Ouster OS0-64-like, {li.beams} beams over +-45 deg, {li.columns} columns,
  {li.rate_hz:g} Hz (the paper's network input resolution, 64 x 512), organized `PointCloud2` in the
  ouster-ros layout (point_step 48) on `{li.topic}`, frame `{li.frame_id}`; every column is
  taken from the pose at its own time (no deskewing).
- RGB-D: RealSense D455 at {cam.width} x {cam.height} (a native D455 mode; 848 x 480 is the
  simulator's default), {cfg.camera.rate_hz:g} Hz, JPEG colour and aligned 16UC1 depth (mm).
- Thermal: {thermal}, raw mono16 counts (apply AGC).
- Odometry: `nav_msgs/Odometry` at {cfg.odometry.rate_hz:g} Hz with noise and drift; the true
  trajectory is on `/ground_truth/odom`.

The full-resolution defaults (OS0-128 at 1024 columns, 848 x 480 at 30 Hz, 640 x 512
thermal) write ~42 MB per second of flight; make such a flight with
`semfuse simulate flight.mcap --duration 10`, or the 60 s benchmark flight with
`python scripts/bench/bench_sim.py --keep bench_flight.mcap`.

## Messages

| topic | messages |
|---|---|
{rows}

Ground truth (never read by the pipeline) is on `/ground_truth/...`: per-point labels of
every sweep (`PointCloud2` with `label` uint8 and `instance` uint32, aligned with the
scan), per-pixel labels of every colour and thermal frame (`mono8` fused ids) and 2-D
boxes of persons, bicycles, cars and trucks (`std_msgs/String` JSON, fused class ids
9/10/11/12). See `docs/simulator.md`.
"""


def _simulate_into(folder: Path) -> SimResult:
    """The sample flight, simulated beside and then moved onto the sample's files: this
    script owns them, and `simulate` itself replaces only logs that carry its mark."""
    with tempfile.TemporaryDirectory(dir=folder, prefix=".make_sample.") as tmp:
        staged = simulate(Path(tmp) / f"{SAMPLE_NAME}.mcap", sample_config())
        moved = {}
        for path in (staged.log_path, staged.map_path, staged.map_sidecar_path):
            if path is not None:
                moved[path] = folder / path.name
                os.replace(path, moved[path])
    return replace(
        staged,
        log_path=moved[staged.log_path],
        map_path=moved.get(staged.map_path) if staged.map_path else None,
        map_sidecar_path=(moved.get(staged.map_sidecar_path) if staged.map_sidecar_path else None),
    )


def main(argv: list[str]) -> int:
    folder = Path(argv[1]) if len(argv) > 1 else Path("sample_logs")
    folder.mkdir(parents=True, exist_ok=True)
    result = _simulate_into(folder)
    (folder / "README.md").write_text(readme(result, folder), encoding="utf-8")
    total = sum(p.stat().st_size for p in folder.iterdir() if p.is_file())
    print(f"wrote {folder} ({total / 1e6:.2f} MB)")
    if total > MAX_FOLDER_BYTES:
        print(f"error: {folder} holds {total} bytes, more than {MAX_FOLDER_BYTES}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
