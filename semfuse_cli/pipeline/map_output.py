"""The run's map files and trajectory files, written at its end.

The map: the short and long horizon as PLY and the whole state as npz; a map that spilled
tiles to disk keeps them (``map/tiles``) and its PLY files are streamed from them. The
trajectory: the odometry at the stored scans' stamps, in the TUM and KITTI formats.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from semfuse_cli.export import PoseTrack, RunFolder, write_trajectory
from semfuse_cli.export.map_source import MapView, read_map_points
from semfuse_cli.geometry import Trajectory
from semfuse_cli.mapping import MapConfig, SemanticVoxelMap, write_map_ply
from semfuse_cli.mapping.stored import TILES_DIR, TiledMap
from semfuse_cli.mapping.stream import write_map_ply_streamed
from semfuse_cli.taxonomy import Taxonomy

MAP_FILES = {
    "short": "semantic_map_short.ply",
    "long": "semantic_map_long.ply",
    "npz": "semantic_map.npz",
}


def horizons_of(config: MapConfig) -> list[str]:
    """The horizons a run writes a PLY of: short with a window, long when it folds."""
    out = ["short"] if config.horizon_scans > 0 else []
    if config.keeps_long:
        out.append("long")
    return out


def write_map(
    run: RunFolder,
    voxel_map: SemanticVoxelMap,
    config: MapConfig,
    taxonomy: Taxonomy,
    plys: bool = True,
) -> tuple[dict[str, Any], MapView | None]:
    """The map's files (``run.json``'s ``outputs.map``) and the map the report pictures
    (the long horizon where it is kept; a spilled map read back part by part). Without
    ``plys`` only the state (npz or tiles), for a window that a stitch merges."""
    colors = taxonomy.colors
    horizons = horizons_of(config)
    if not plys:
        return _state_only(run, voxel_map), None
    if voxel_map.spilled:
        return _write_tiled_map(run, voxel_map, horizons, taxonomy)
    files: dict[str, Any] = {}
    snapshot: MapView | None = None
    for horizon in horizons:
        snap = voxel_map.snapshot(horizon)  # type: ignore[arg-type]
        path = run.map_path(MAP_FILES[horizon])
        write_map_ply(snap, path, colors=colors, class_names=taxonomy.names)
        files[horizon] = {"file": str(path), "voxels": int(snap.labels.shape[0])}
        snapshot = snap
    npz = run.map_path(MAP_FILES["npz"])
    voxel_map.save_npz(npz)
    files["npz"] = str(npz)
    files.update(_sizes(voxel_map))
    return files, snapshot


def _write_tiled_map(
    run: RunFolder, voxel_map: SemanticVoxelMap, horizons: list[str], taxonomy: Taxonomy
) -> tuple[dict[str, Any], MapView]:
    """A map that spilled: its tiles and manifest in map/tiles, the PLY files streamed
    from them (no single npz; `semfuse export map --format npz` writes one), and the map
    read back part by part for the report's picture."""
    files: dict[str, Any] = {"tiles": str(voxel_map.save_tiles())}
    source = TiledMap.open(run.map_dir / TILES_DIR)
    for horizon in horizons:
        path = run.map_path(MAP_FILES[horizon])
        count = write_map_ply_streamed(
            source,
            path,
            horizon=horizon,  # type: ignore[arg-type]
            colors=taxonomy.colors,
            class_names=taxonomy.names,
        )
        files[horizon] = {"file": str(path), "voxels": count}
    picture = read_map_points(source)
    source.close()
    files.update(_sizes(voxel_map))
    files["spill"] = voxel_map.spill_stats
    return files, picture


def _state_only(run: RunFolder, voxel_map: SemanticVoxelMap) -> dict[str, Any]:
    """The map's state alone (npz, or its tiles when it spilled), for a window that the
    stitch of ``process --workers`` merges."""
    if voxel_map.spilled:
        files: dict[str, Any] = {"tiles": str(voxel_map.save_tiles())}
        return files | _sizes(voxel_map) | {"spill": voxel_map.spill_stats}
    npz = run.map_path(MAP_FILES["npz"])
    voxel_map.save_npz(npz)
    return {"npz": str(npz), **_sizes(voxel_map)}


def _sizes(voxel_map: SemanticVoxelMap) -> dict[str, Any]:
    return {
        "voxels": voxel_map.num_voxels,
        "bytes": voxel_map.nbytes,
        "bytes_per_voxel": voxel_map.bytes_per_voxel,
    }


def write_trajectory_files(
    run: RunFolder, traj: Trajectory, stamps: list[int]
) -> tuple[dict[str, Any] | None, PoseTrack | None]:
    """``trajectory_tum.txt``, ``trajectory_kitti.txt`` and the KITTI times: the odometry
    at the stored scans' stamps (``run.json``'s ``outputs.trajectory``), and the poses."""
    if not stamps:
        return None, None
    at = np.asarray(stamps, dtype=np.int64)
    track = PoseTrack(at, traj.poses_at(at), traj.frame_id, traj.child_frame_id)
    files = write_trajectory(run.root, track)
    written = {
        **files,
        "frame_id": traj.frame_id,
        "child_frame_id": traj.child_frame_id,
        "poses": len(track),
    }
    return written, track
