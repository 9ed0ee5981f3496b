"""``export map --format las|laz``: the map as an ASPRS LAS 1.4 point cloud (laspy; LAZ
through lazrs), one point per voxel centre, for GIS and survey tools.

Point format 7 (x y z, RGB, classification 0-255). Coordinates are map-frame metres at
0.1 mm resolution. Each fused class gets the ASPRS standard code where LAS 1.4 defines
one (:data:`ASPRS_CODES`), and a user code ``64 + class id`` otherwise, so every class
stays its own code; voxels without a label are 1 (unclassified). Extra bytes:
``entropy`` (float32, normalized 0..1) and ``probability`` (float32, of the label);
``label`` (uint8, the fused class id) keeps the taxonomy's ids besides the codes. The
mapping is in ``docs/export.md``.

Points are written one snapshot part at a time, so a tiled map is never held whole.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from semfuse_cli._arrays import U8
from semfuse_cli.export.atomic import atomic_write
from semfuse_cli.export.errors import ExportError, ExportFileError, ExportInputError
from semfuse_cli.export.map_source import label_probability, map_parts
from semfuse_cli.mapping import StoredMap
from semfuse_cli.mapping.config import Horizon
from semfuse_cli.mapping.ply import normalized_entropy

#: ASPRS LAS 1.4 (R15) standard classes of the fused class names that have one.
ASPRS_CODES: Mapping[str, int] = {
    "terrain": 2,  # ground
    "vegetation": 5,  # high vegetation: trees and bushes (3-5 split by height; one class)
    "building": 6,
    "water": 9,
    "road": 11,  # road surface
}
#: The first user-definable class code; class id ``i`` without a standard code is 64 + i.
USER_CODE_BASE = 64
UNCLASSIFIED = 1
LAS_SCALE = 1e-4
POINT_FORMAT = 7
EXTRA_BYTES = (("entropy", np.float32), ("probability", np.float32), ("label", np.uint8))


def las_codes(class_names: Sequence[str]) -> U8:
    """``(256,) uint8`` LAS classification of each fused class id (unlabeled: 1).

    Raises:
        ExportInputError: a class id would need a user code above 255.
    """
    if USER_CODE_BASE + len(class_names) - 1 > 255:
        raise ExportInputError(
            f"{len(class_names)} classes do not fit LAS's user codes 64-255; export a map "
            "of at most 192 classes."
        )
    table = np.full(256, UNCLASSIFIED, np.uint8)
    for i, name in enumerate(class_names):
        table[i] = ASPRS_CODES.get(name, USER_CODE_BASE + i)
    return table


def write_map_las(
    source: StoredMap,
    path: str | Path,
    *,
    class_names: Sequence[str],
    colors: U8,
    horizon: Horizon | None = None,
    compressed: bool = False,
) -> int:
    """Write ``source`` as LAS (``compressed``: LAZ) at ``path`` atomically; returns the
    number of points.

    Raises:
        ExportInputError: the map does not keep ``horizon``, a damaged tile, bad classes.
        ExportFileError: the file cannot be written (or LAZ without lazrs).
    """
    import laspy

    codes = las_codes(class_names)
    lut = np.zeros((256, 3), np.uint16)
    lut[: len(colors)] = np.asarray(colors, np.uint16) * 257  # 8 to 16 bits, 255 -> 65535
    header = laspy.LasHeader(point_format=POINT_FORMAT, version="1.4")
    header.add_extra_dims([laspy.ExtraBytesParams(name=n, type=t) for n, t in EXTRA_BYTES])
    header.scales = np.full(3, LAS_SCALE)
    header.offsets = np.zeros(3)
    header.generating_software = "semfuse"
    total = 0
    try:
        with atomic_write(path) as tmp:
            backend = laspy.LazBackend.Lazrs if compressed else None
            with laspy.open(
                tmp, mode="w", header=header, do_compress=compressed, laz_backend=backend
            ) as writer:
                for part in map_parts(source, horizon):
                    if not part.num_voxels:
                        continue
                    points = laspy.ScaleAwarePointRecord.zeros(part.num_voxels, header=header)
                    centers = part.centers.astype(np.float64)
                    points.x, points.y, points.z = centers[:, 0], centers[:, 1], centers[:, 2]
                    points.classification = codes[part.labels]
                    rgb = lut[part.labels]
                    points.red, points.green, points.blue = rgb[:, 0], rgb[:, 1], rgb[:, 2]
                    points.entropy = normalized_entropy(part.entropy, part.num_classes)
                    points.probability = label_probability(part)
                    points.label = part.labels
                    writer.write_points(points)
                    total += part.num_voxels
    except ExportError:
        raise
    except (OSError, laspy.LaspyException) as err:
        raise ExportFileError(f"the LAS map {path} was not written: {err}.") from err
    return total
