"""Test data for the evaluation tests: PLY files written independently of the reader."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

_PLY_NAMES = {
    "i1": "char",
    "u1": "uchar",
    "i2": "short",
    "u2": "ushort",
    "i4": "int",
    "u4": "uint",
    "f4": "float",
    "f8": "double",
}


def write_ply(
    path: Path,
    fields: Mapping[str, NDArray[np.generic]],
    *,
    fmt: str = "binary_little_endian",
    comments: Sequence[str] = (),
    before: Sequence[tuple[str, int]] = (),
) -> Path:
    """Write a vertex element with one property per field (in order).

    ``before``: extra elements (name, count) with one ``uchar`` property ``v`` written before
    the vertex element, to check that readers skip them.
    """
    names = list(fields)
    n = len(next(iter(fields.values()))) if fields else 0
    order = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": "<"}[fmt]
    dtype = np.dtype([(k, order + np.asarray(fields[k]).dtype.str[1:]) for k in names])
    rec = np.empty(n, dtype=dtype)
    for k in names:
        rec[k] = fields[k]
    lines = ["ply", f"format {fmt} 1.0", *(f"comment {c}" for c in comments)]
    for name, count in before:
        lines += [f"element {name} {count}", "property uchar v"]
    lines.append(f"element vertex {n}")
    lines += [f"property {_PLY_NAMES[dtype[k].str[1:]]} {k}" for k in names]
    lines.append("end_header")
    head = ("\n".join(lines) + "\n").encode("ascii")
    if fmt == "ascii":
        extra = "".join("7\n" * count for _, count in before)
        columns = [rec[k].tolist() for k in names]
        body = "".join(" ".join(repr(v) for v in row) + "\n" for row in zip(*columns, strict=True))
        path.write_bytes(head + (extra + body).encode("ascii"))
    else:
        extra_bytes = b"".join(bytes([7]) * count for _, count in before)
        path.write_bytes(head + extra_bytes + rec.tobytes())
    return path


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
