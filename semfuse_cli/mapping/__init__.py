"""Semantic mapping (paper Sec. III-D): a sparse voxel map fusing labeled scans.

Each voxel keeps the class log-probabilities of the log-space Bayes update (Eq. 6-13): a
deque of its per-scan observations from the last ``n`` scans (short horizon) and,
optionally, the infinite-horizon estimate older scans are folded into; plus mean position,
point and scan counts and first/last seen time.

Example::

    from semfuse_cli.mapping import MapConfig, SemanticVoxelMap, write_map_ply

    voxel_map = SemanticVoxelMap(num_classes=15, config=MapConfig(voxel_size=0.25))
    for scan in labeled_scans:
        voxel_map.integrate(scan.points_map, scan.scores, scan.stamp_ns)
    write_map_ply(voxel_map.snapshot("long"), "map.ply", colors=taxonomy_colors)

A map given a spill folder keeps only the tiles near the latest scans in memory (long
flights); its tiles stream to the same files::

    voxel_map = SemanticVoxelMap(15, MapConfig(), spill_dir="runs/f/map/tiles")
    ...
    write_map_ply_streamed(TiledMap.open(voxel_map.save_tiles()), "map.ply")
"""

from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.mapping.errors import (
    MapConfigError,
    MapFileError,
    MapHorizonError,
    MapInputError,
    MapMergeError,
    MappingError,
)
from semfuse_cli.mapping.log_bayes import log_bayes_update, log_normalize
from semfuse_cli.mapping.memory import bytes_per_voxel, estimate_flight_memory
from semfuse_cli.mapping.merge import merge_maps
from semfuse_cli.mapping.merge_tiles import merge_tiled_maps
from semfuse_cli.mapping.ply import default_palette, write_map_ply
from semfuse_cli.mapping.snapshot import VoxelSnapshot
from semfuse_cli.mapping.stored import MemoryTiles, StoredMap, TiledMap, open_stored_map
from semfuse_cli.mapping.stream import write_map_npz_streamed, write_map_ply_streamed
from semfuse_cli.mapping.voxel_map import SemanticVoxelMap

__all__ = [
    "MapConfig",
    "MapConfigError",
    "MapFileError",
    "MapHorizonError",
    "MapInputError",
    "MapMergeError",
    "MappingError",
    "MemoryTiles",
    "SemanticVoxelMap",
    "StoredMap",
    "TiledMap",
    "VoxelSnapshot",
    "bytes_per_voxel",
    "default_palette",
    "estimate_flight_memory",
    "log_bayes_update",
    "log_normalize",
    "merge_maps",
    "merge_tiled_maps",
    "open_stored_map",
    "write_map_npz_streamed",
    "write_map_ply",
    "write_map_ply_streamed",
]
