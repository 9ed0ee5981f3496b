"""Test data for the evaluation tests: annotated maps and run clouds as PLY files.

They are written with semfuse's PLY writer (:func:`semfuse_cli.io.write_ply`), whose output
its own tests check byte by byte; the reader's tests (``tests/io``) write every encoding
independently.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.io import ply as ply_io


def write_ply(
    path: Path, fields: Mapping[str, NDArray[np.generic]], *, comments: Sequence[str] = ()
) -> Path:
    """A binary little-endian vertex element with one property per field (in order)."""
    n = len(next(iter(fields.values())))
    dtype = np.dtype([(k, np.asarray(v).dtype.newbyteorder("<")) for k, v in fields.items()])
    rec = np.empty(n, dtype=dtype)
    for k, v in fields.items():
        rec[k] = v
    element = ply_io.PlyElement("vertex", n, ply_io.ply_properties(dtype))
    return ply_io.write_ply(path, element, [rec], comments=comments)


def write_cloud(
    path: Path,
    xyz: NDArray[np.floating],
    labels: Mapping[str, NDArray[np.integer]],
    *,
    in_fov: NDArray[np.bool_] | None = None,
    range_m: NDArray[np.floating] | None = None,
) -> Path:
    """A run cloud: ``x y z`` float32, one uchar property per label, optional in_fov/range."""
    pts = np.asarray(xyz, dtype=np.float32)
    fields: dict[str, NDArray[np.generic]] = {
        "x": pts[:, 0],
        "y": pts[:, 1],
        "z": pts[:, 2],
    }
    for name, values in labels.items():
        fields[name] = np.asarray(values, dtype=np.uint8)
    if in_fov is not None:
        fields["in_fov"] = np.asarray(in_fov, dtype=np.uint8)
    if range_m is not None:
        fields["range"] = np.asarray(range_m, dtype=np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_ply(path, fields)


def voxel_centres(indices: NDArray[np.integer], voxel_size: float) -> NDArray[np.float32]:
    """Centres of voxels ``(M, 3)`` at integer indices, grid origin 0."""
    return ((np.asarray(indices, dtype=np.float64) + 0.5) * voxel_size).astype(np.float32)
