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
from semfuse_cli.mapping.ply import default_palette, write_map_ply
from semfuse_cli.mapping.snapshot import VoxelSnapshot
from semfuse_cli.mapping.voxel_map import SemanticVoxelMap

__all__ = [
    "MapConfig",
    "MapConfigError",
    "MapFileError",
    "MapHorizonError",
    "MapInputError",
    "MapMergeError",
    "MappingError",
    "SemanticVoxelMap",
    "VoxelSnapshot",
    "bytes_per_voxel",
    "default_palette",
    "estimate_flight_memory",
    "log_bayes_update",
    "log_normalize",
    "merge_maps",
    "write_map_ply",
]
