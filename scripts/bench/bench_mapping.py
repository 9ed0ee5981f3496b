"""Benchmark of the semantic voxel map (semfuse_cli.mapping).

Prints one ``name: value unit`` line per figure:

* integration speed (wall and CPU time) of 131,072-point street-canyon scans and of ~57,000-point
  UAV scans with random 15-class soft-max scores at 0.25 m, into a map that already holds ten
  scans (the window is full, so every scan also folds the one leaving it), for each horizon
  mode;
* the same for the real SemanticKITTI scan when ``../shared/real`` is present;
* the voxel hash index against Open3D's ``core.HashMap`` on the same keys;
* bytes per voxel of each mode, the window's size, read-out and export times;
* a simulated UAV flight that always sweeps new ground, measured for a few hundred scans and
  extrapolated to 10 minutes (6000 scans at 10 Hz) with the linear memory model;
* bounded memory, measured: the same flight for ``--memory-scans`` scans (10 minutes at
  10 Hz by default, about 10 minutes of bench time) into a map with a spill folder, in a
  fresh interpreter that reports its peak RSS (``ru_maxrss``) after 600 scans and at the
  end, and the ratio of the two (target <= 1.3).

Usage: ``python scripts/bench/bench_mapping.py [--flight-scans 200] [--repeats 20]
[--memory-scans 6000] [--memory-only] [--no-spill]``
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mapping_scenes import (
    NUM_CLASSES,
    canyon_scans,
    cast,
    city_blocks,
    lidar_rays,
    random_scores,
    uav_scans,
)

from semfuse_cli._arrays import F32, U64
from semfuse_cli.mapping import MapConfig, SemanticVoxelMap, write_map_ply
from semfuse_cli.mapping._keys import pack_coords, unpack
from semfuse_cli.mapping._voxel_hash import VoxelHashIndex
from semfuse_cli.mapping.memory import (
    bytes_per_observation,
    bytes_per_voxel,
    estimate_flight_memory,
)

VOXEL = 0.25
REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real" / "semantickitti_000000"


def emit(name: str, value: float, unit: str) -> None:
    print(f"{name}: {value:.4g} {unit}", flush=True)


# ---------------------------------------------------------------- measurements


@dataclass(frozen=True)
class Timing:
    median_ms: float
    mean_ms: float
    max_ms: float
    cpu_median_ms: float


def time_integration(
    scans: list[tuple[F32, F32]], config: MapConfig, warm: int
) -> tuple[Timing, SemanticVoxelMap]:
    voxel_map = SemanticVoxelMap(NUM_CLASSES, config)
    times, cpu = [], []
    for k, (xyz, probs) in enumerate(scans):
        start, start_cpu = time.perf_counter(), time.process_time()
        voxel_map.integrate(xyz, probs, stamp_ns=k * 100_000_000)
        if k >= warm:
            cpu.append((time.process_time() - start_cpu) * 1e3)
            times.append((time.perf_counter() - start) * 1e3)
    ms = np.array(times)
    timing = Timing(float(np.median(ms)), float(ms.mean()), float(ms.max()), float(np.median(cpu)))
    return timing, voxel_map


def bench_integration(repeats: int) -> SemanticVoxelMap:
    warm = 10
    modes = {
        "fold_n10_f16": MapConfig(),
        "drop_n10_f16": MapConfig(eviction="drop"),
        "long_only_n0": MapConfig(horizon_scans=0),
        "fold_n10_f32": MapConfig(deque_dtype="float32"),
        "fold_n10_f16_dynamic": MapConfig(dynamic_policy="short_only"),
    }
    default_map = None
    for scan_set, scans in (
        ("", canyon_scans(warm + repeats)),
        ("uav57k_", uav_scans(warm + repeats)),
    ):
        points = int(np.mean([xyz.shape[0] for xyz, _ in scans]))
        emit(f"mapping.{scan_set}scan_points", points, "points")
        voxels = np.unique(pack_coords(np.ascontiguousarray(scans[0][0].T), VOXEL)).size
        emit(f"mapping.{scan_set}scan_voxels_0.25m", voxels, "voxels")
        for name, config in modes.items():
            timing, voxel_map = time_integration(scans, config, warm)
            label = f"{scan_set}{name}"
            emit(f"mapping.integrate_median[{label}]", timing.median_ms, "ms/scan")
            emit(f"mapping.integrate_cpu_median[{label}]", timing.cpu_median_ms, "ms/scan")
            emit(f"mapping.integrate_rate[{label}]", points / timing.median_ms / 1e3, "Mpoints/s")
            emit(f"mapping.integrate_mean_with_growth[{label}]", timing.mean_ms, "ms/scan")
            emit(f"mapping.integrate_max[{label}]", timing.max_ms, "ms/scan")
            if default_map is None:
                default_map = voxel_map
    assert default_map is not None
    return default_map


def bench_real_scan(repeats: int) -> None:
    if not (REAL / "000000.bin").is_file():
        print(f"mapping.kitti: skipped (no {REAL})")
        return
    xyz = np.fromfile(REAL / "000000.bin", dtype=np.float32).reshape(-1, 4)[:, :3]
    rng = np.random.default_rng(1)
    voxel_map = SemanticVoxelMap(NUM_CLASSES, MapConfig())
    times = []
    for k in range(10 + repeats):  # the same scan, jittered, as a stationary sensor sees it
        jittered = xyz + rng.normal(scale=0.01, size=xyz.shape).astype(np.float32)
        probs = random_scores(rng, xyz.shape[0])
        start = time.perf_counter()
        voxel_map.integrate(jittered, probs, k)
        if k >= 10:
            times.append((time.perf_counter() - start) * 1e3)
    ms = float(np.median(times))
    emit("mapping.kitti_scan_points", xyz.shape[0], "points")
    emit("mapping.kitti_integrate_median", ms, "ms/scan")
    emit("mapping.kitti_integrate_rate", xyz.shape[0] / ms / 1e3, "Mpoints/s")


def current_rss_mib() -> float | None:
    """Resident set size of this process (Linux), or None where /proc is missing."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def best_of(fn: Callable[[], object], repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append((time.perf_counter() - start) * 1e3)
    return float(np.median(times))


def bench_hash(scan_xyz: F32) -> None:
    """Find the scan's voxels in a 1M-voxel map and insert the missing ones: numpy index vs
    Open3D HashMap (CPU), same keys."""
    rng = np.random.default_rng(2)
    scan_keys = np.unique(pack_coords(np.ascontiguousarray(scan_xyz.T), VOXEL))
    base = np.unique(
        pack_coords(rng.uniform(-300, 300, size=(3, 1_000_000)).astype(np.float32), VOXEL)
    )
    present = scan_keys[: int(0.7 * scan_keys.size)]
    column = np.unique(np.concatenate([base, present]))
    emit("mapping.hash_map_voxels", column.size, "voxels")
    emit("mapping.hash_scan_voxels", scan_keys.size, "voxels")

    def numpy_index() -> None:
        index = VoxelHashIndex()
        index.rebuild(column)
        start = time.perf_counter()
        rows = index.find(scan_keys, column)
        new = scan_keys[rows < 0]
        grown = np.concatenate([column, new])
        index.insert(grown, column.size)
        index.find(scan_keys, grown)
        numpy_ms.append((time.perf_counter() - start) * 1e3)

    numpy_ms: list[float] = []
    for _ in range(5):
        numpy_index()
    emit("mapping.hash_numpy_find_insert", float(np.median(numpy_ms)), "ms/scan")
    bench_open3d_hash(column, scan_keys)


def bench_open3d_hash(column: U64, scan_keys: U64) -> None:
    """The same find-and-insert with Open3D's HashMap (CPU), when open3d is installed."""
    try:
        import open3d as o3d
    except ImportError:
        print("mapping.hash_open3d: skipped (open3d not installed)")
        return
    device = o3d.core.Device("CPU:0")

    def o3d_map() -> o3d.core.HashMap:
        table = o3d.core.HashMap(
            2 * column.size,
            key_dtype=o3d.core.int32,
            key_element_shape=o3d.core.SizeVector([3]),
            value_dtypes=[o3d.core.int64],
            value_element_shapes=[o3d.core.SizeVector([1])],
            device=device,
        )
        table.insert(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(unpack(column))),
            o3d.core.Tensor.from_numpy(np.arange(column.size, dtype=np.int64)[:, None]),
        )
        return table

    scan_idx = o3d.core.Tensor.from_numpy(np.ascontiguousarray(unpack(scan_keys)))
    o3d_ms = []
    for _ in range(3):
        table = o3d_map()
        start = time.perf_counter()
        _, found = table.find(scan_idx)
        missing = unpack(scan_keys)[~found.numpy()]
        size = table.size()
        table.insert(
            o3d.core.Tensor.from_numpy(np.ascontiguousarray(missing)),
            o3d.core.Tensor.from_numpy(np.arange(size, size + missing.shape[0])[:, None]),
        )
        index, _ = table.find(scan_idx)
        table.value_tensor()[index].numpy()
        o3d_ms.append((time.perf_counter() - start) * 1e3)
    emit("mapping.hash_open3d_find_insert", float(np.median(o3d_ms)), "ms/scan")


def bench_memory_and_io(voxel_map: SemanticVoxelMap) -> None:
    c = NUM_CLASSES
    for name, config in {
        "fold": MapConfig(),
        "drop": MapConfig(eviction="drop"),
        "long_only": MapConfig(horizon_scans=0),
    }.items():
        emit(f"mapping.bytes_per_voxel[{name}]", bytes_per_voxel(c, config), "B")
    emit("mapping.window_bytes_per_observation[f16]", bytes_per_observation(c, MapConfig()), "B")
    v = voxel_map.num_voxels
    emit("mapping.canyon_map_voxels", v, "voxels")
    emit("mapping.canyon_map_nbytes", voxel_map.nbytes / 2**20, "MiB")
    emit("mapping.canyon_window_nbytes[n=10]", voxel_map.window_nbytes / 2**20, "MiB")
    emit(
        "mapping.canyon_nbytes_per_voxel_measured",
        (voxel_map.nbytes - voxel_map.window_nbytes) / v,
        "B (rows incl. slack + index)",
    )
    emit("mapping.snapshot_long", best_of(lambda: voxel_map.snapshot("long"), 3), "ms")
    emit("mapping.snapshot_short", best_of(lambda: voxel_map.snapshot("short"), 3), "ms")
    snap = voxel_map.snapshot("long")
    with tempfile.TemporaryDirectory() as tmp:
        emit(
            "mapping.write_ply", best_of(lambda: write_map_ply(snap, Path(tmp) / "m.ply"), 3), "ms"
        )
        emit("mapping.save_npz", best_of(lambda: voxel_map.save_npz(Path(tmp) / "m.npz"), 3), "ms")
        emit(
            "mapping.load_npz",
            best_of(lambda: SemanticVoxelMap.load_npz(Path(tmp) / "m.npz"), 3),
            "ms",
        )
        emit("mapping.npz_size", (Path(tmp) / "m.npz").stat().st_size / 2**20, "MiB")


# ---------------------------------------------------------------- a 10-minute flight


def bench_flight(scans: int) -> None:
    """UAV at 20 m, 3 m/s in a straight line (new ground in every scan: the worst case for
    map growth), Ouster OS-0-128-like LiDAR (128 x 1024 rays, ±45°, 75 m range), 10 Hz."""
    rng = np.random.default_rng(3)
    speed, altitude, max_range, rate_hz = 3.0, 20.0, 75.0, 10.0
    rays = lidar_rays(128, 1024, (-45.0, 45.0))
    blocks = city_blocks(rng, (-120.0, 120.0 + scans * speed / rate_hz))
    voxel_map = SemanticVoxelMap(NUM_CLASSES, MapConfig())
    rss_before = current_rss_mib()
    rss_mid, voxels_mid = None, 0
    voxels, per_scan = [], []
    for k in range(scans):
        if k == scans // 3:
            rss_mid, voxels_mid = current_rss_mib(), voxel_map.num_voxels
        origin = np.array([k * speed / rate_hz, 0.0, altitude])
        near = np.abs(blocks[:, 0] - origin[0]) < max_range + 30.0
        xyz = cast(origin, rays, blocks[near], max_range)
        xyz = xyz[np.isfinite(xyz[:, 0])]
        voxel_map.integrate(xyz, random_scores(rng, xyz.shape[0]), int(k * 1e9 / rate_hz))
        voxels.append(voxel_map.num_voxels)
        per_scan.append(np.unique(pack_coords(np.ascontiguousarray(xyz.T), VOXEL)).size)
    steady = np.arange(scans // 3, scans)  # after the first view has filled in
    rate, intercept = np.polyfit(steady, np.array(voxels)[steady], 1)
    emit("mapping.flight_measured_scans", scans, "scans")
    emit("mapping.flight_measured_voxels", voxels[-1], "voxels")
    emit("mapping.flight_voxels_per_scan_observed", float(np.mean(per_scan)), "voxels")
    emit("mapping.flight_new_voxels_per_scan", rate, "voxels/scan")
    emit("mapping.flight_measured_nbytes", voxel_map.nbytes / 2**20, "MiB")
    rss_after = current_rss_mib()
    marginal = None
    if rss_before is not None and rss_mid is not None and rss_after is not None:
        emit("mapping.flight_measured_rss_growth", rss_after - rss_before, "MiB")
        marginal = (rss_after - rss_mid) * 2**20 / max(voxels[-1] - voxels_mid, 1)
        emit("mapping.flight_measured_rss_per_new_voxel", marginal, "B")
    for name, config in {"fold": MapConfig(), "drop": MapConfig(eviction="drop")}.items():
        estimate = estimate_flight_memory(
            NUM_CLASSES,
            config,
            initial_voxels=int(intercept),
            new_voxels_per_scan=float(rate),
            voxels_per_scan=float(np.mean(per_scan)),
            num_scans=6000,
        )
        emit(f"mapping.flight_10min_voxels_extrapolated[{name}]", estimate.num_voxels, "voxels")
        if name == "fold" and marginal is not None and rss_after is not None and rss_before:
            rss_10min = (
                rss_after - rss_before + marginal * (estimate.num_voxels - voxels[-1]) / 2**20
            )
            emit("mapping.flight_10min_rss_extrapolated[fold]", rss_10min / 1024, "GiB")
        emit(
            f"mapping.flight_10min_memory_extrapolated[{name}]", estimate.bytes_total / 2**30, "GiB"
        )


# ---------------------------------------------------------------- bounded memory, measured

#: Scans after which the memory flight reports its first peak (1 minute at 10 Hz).
MEMORY_CHECKPOINT = 600


def peak_rss_mib() -> float:
    """The process's peak resident set so far (Linux reports ``ru_maxrss`` in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory_flight_child(scans: int, spill: bool) -> None:
    """The straight 3 m/s flight of :func:`bench_flight` for ``scans`` scans into a map with
    a spill folder (the default tile size and working radius); prints one JSON line per
    checkpoint. Runs alone in its interpreter, so ``ru_maxrss`` is this flight's peak."""
    rng = np.random.default_rng(3)
    speed, altitude, max_range, rate_hz = 3.0, 20.0, 75.0, 10.0
    rays = lidar_rays(128, 1024, (-45.0, 45.0))
    blocks = city_blocks(rng, (-120.0, 120.0 + scans * speed / rate_hz))
    with tempfile.TemporaryDirectory() as tmp:
        spill_dir = Path(tmp) / "tiles" if spill else None
        voxel_map = SemanticVoxelMap(NUM_CLASSES, MapConfig(), spill_dir=spill_dir)
        integrate_ms: list[float] = []
        start = time.perf_counter()
        for k in range(scans):
            origin = np.array([k * speed / rate_hz, 0.0, altitude])
            near = np.abs(blocks[:, 0] - origin[0]) < max_range + 30.0
            xyz = cast(origin, rays, blocks[near], max_range)
            xyz = xyz[np.isfinite(xyz[:, 0])]
            scores = random_scores(rng, xyz.shape[0])
            t0 = time.perf_counter()
            voxel_map.integrate(xyz, scores, int(k * 1e9 / rate_hz))
            integrate_ms.append((time.perf_counter() - t0) * 1e3)
            if k + 1 in (MEMORY_CHECKPOINT, scans):
                disk = sum(f.stat().st_size for f in spill_dir.glob("*")) if spill_dir else 0
                row = {
                    "scans": k + 1,
                    "peak_rss_mib": peak_rss_mib(),
                    "rss_mib": current_rss_mib(),
                    "voxels": voxel_map.num_voxels,
                    "nbytes_mib": voxel_map.nbytes / 2**20,
                    "integrate_ms_median": float(np.median(integrate_ms)),
                    "integrate_ms_mean": float(np.mean(integrate_ms)),
                    "disk_mib": disk / 2**20,
                    "wall_s": time.perf_counter() - start,
                    **voxel_map.spill_stats,
                }
                print(json.dumps(row), flush=True)
                integrate_ms = []


def bench_memory_flight(scans: int, spill: bool) -> None:
    """Run :func:`memory_flight_child` in a fresh interpreter and report its peaks."""
    cmd = [sys.executable, __file__, "--memory-child", str(scans)]
    if not spill:
        cmd.append("--no-spill")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    label = "spill" if spill else "in_memory"
    for row in rows:
        n = row["scans"]
        emit(f"mapping.memory_flight_peak_rss[{label},{n}]", row["peak_rss_mib"], "MiB")
        emit(f"mapping.memory_flight_voxels[{label},{n}]", row["voxels"], "voxels")
        emit(f"mapping.memory_flight_nbytes[{label},{n}]", row["nbytes_mib"], "MiB")
        emit(f"mapping.memory_flight_integrate_mean[{label},{n}]", row["integrate_ms_mean"], "ms")
        for key in ("voxels_in_memory", "tiles_written", "tiles_read"):
            if key in row:
                emit(f"mapping.memory_flight_{key}[{label},{n}]", row[key], "")
        if spill:
            emit(f"mapping.memory_flight_disk[{label},{n}]", row["disk_mib"], "MiB")
        emit(f"mapping.memory_flight_wall[{label},{n}]", row["wall_s"], "s")
    if len(rows) == 2:
        ratio = rows[1]["peak_rss_mib"] / rows[0]["peak_rss_mib"]
        emit(f"mapping.memory_flight_peak_ratio[{label}]", ratio, "x (target <= 1.3)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="timed scans per mode")
    parser.add_argument("--flight-scans", type=int, default=300, help="simulated flight scans")
    parser.add_argument(
        "--memory-scans", type=int, default=6000, help="bounded-memory flight scans (0: skip)"
    )
    parser.add_argument("--memory-only", action="store_true", help="only the memory flight")
    parser.add_argument("--no-spill", action="store_true", help="memory flight without spilling")
    parser.add_argument("--memory-child", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        memory_flight_child(args.memory_child, spill=not args.no_spill)
        return
    if args.memory_scans:
        bench_memory_flight(args.memory_scans, spill=not args.no_spill)
    if args.memory_only:
        return
    bench_flight(args.flight_scans)  # first in this process, so its RSS growth is the map's
    voxel_map = bench_integration(args.repeats)
    bench_real_scan(args.repeats // 2)
    bench_hash(canyon_scans(1)[0][0])
    bench_memory_and_io(voxel_map)


if __name__ == "__main__":
    main()
