"""Labelled point clouds of a run: ``RUN/clouds/*.ply``, one scan per file.

Vertex properties (DESIGN.md's run layout, the contract with the export stage):

- ``x y z`` float: the points in the ``map`` frame, metres;
- ``label``: the fused result (uchar fused id ``0..C-1``, 255 unlabeled);
- ``label_<source>`` (optional, one per source: ``label_lidar``, ``label_lidar_adapted``,
  ``label_image``, ...): the labels of that source alone, same encoding;
- ``in_fov`` (optional, uchar 0/1): inside any camera's field of view;
- ``range`` (optional, float): distance from the sensor in metres, for the distance bins.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, U8, Bool
from semfuse_cli.evaluation.errors import EvaluationError, ply_errors
from semfuse_cli.io.ply import read_ply, require_xyz

#: Source name of the fused result, stored in the plain ``label`` property.
FUSED_SOURCE = "fused"
_LABEL = "label"
_PREFIX = "label_"


def source_of_property(name: str) -> str | None:
    """The source a vertex property holds labels of (``label`` -> ``fused``), or None."""
    if name == _LABEL:
        return FUSED_SOURCE
    if name.startswith(_PREFIX) and len(name) > len(_PREFIX):
        return name[len(_PREFIX) :]
    return None


def property_of_source(source: str) -> str:
    """The vertex property that holds a source's labels (``fused`` -> ``label``)."""
    return _LABEL if source == FUSED_SOURCE else _PREFIX + source


@dataclass(frozen=True, slots=True, eq=False)
class LabeledCloud:
    """One labelled scan.

    Attributes:
        name: where it came from (the file name), for messages.
        xyz: ``(N, 3) float32`` points in the map frame, metres.
        labels: source name -> ``(N,) uint8`` fused ids (255 unlabeled); the fused result is
            ``"fused"``. Read-only mapping.
        in_fov: ``(N,) bool`` inside a camera's field of view, or None when not recorded.
        range_m: ``(N,) float32`` distance from the sensor, or None when not recorded.
        camera_fov: per camera name, ``(N,) bool`` inside that camera's field of view
            (the ``in_fov_<camera>`` properties of a rig's clouds).
    """

    name: str
    xyz: F32
    labels: Mapping[str, U8]
    in_fov: Bool | None = None
    range_m: F32 | None = None
    camera_fov: Mapping[str, Bool] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.xyz.shape[0]
        if self.xyz.ndim != 2 or self.xyz.shape[1] != 3:
            raise EvaluationError(f"cloud {self.name}: xyz must be (N, 3), got {self.xyz.shape}.")
        for source, values in self.labels.items():
            if values.shape != (n,):
                raise EvaluationError(
                    f"cloud {self.name}: labels of {source!r} have shape {values.shape}, "
                    f"expected ({n},)."
                )
        for what, arr in (("in_fov", self.in_fov), ("range", self.range_m)):
            if arr is not None and arr.shape != (n,):
                raise EvaluationError(
                    f"cloud {self.name}: {what} has shape {arr.shape}, expected ({n},)."
                )
        object.__setattr__(self, "labels", MappingProxyType(dict(self.labels)))

    @property
    def num_points(self) -> int:
        """``N``."""
        return int(self.xyz.shape[0])


def read_labeled_cloud(path: str | Path) -> LabeledCloud:
    """Read one labelled cloud PLY (see the module doc for its properties).

    Raises:
        EvaluationError: the file is missing or unreadable, lacks ``x y z`` or any label
            property, or a label property is not integer.
    """
    path = Path(path)
    with ply_errors():
        v = read_ply(path)  # property -> (N,) array
        require_xyz(v, path)
    names = tuple(v)
    labels: dict[str, U8] = {}
    for prop in names:
        source = source_of_property(prop)
        if source is None:
            continue
        if v[prop].dtype.kind not in "iu":
            raise EvaluationError(
                f"cloud {path}: label property {prop!r} is {v[prop].dtype}, expected an "
                "integer type (uchar fused ids)."
            )
        labels[source] = _as_uint8(v[prop], path, prop)
    if not labels:
        raise EvaluationError(
            f"cloud {path} has no label property (it has: {', '.join(names)}); expected "
            "`label` (the fused result) and/or `label_<source>` per source."
        )
    xyz = np.stack([v[a] for a in "xyz"], axis=1).astype(np.float32, copy=False)
    in_fov = np.asarray(v["in_fov"] != 0) if "in_fov" in names else None
    range_m = v["range"].astype(np.float32, copy=False) if "range" in names else None
    cameras = {p[len("in_fov_") :]: np.asarray(v[p] != 0) for p in names if p.startswith("in_fov_")}
    return LabeledCloud(path.name, xyz, labels, in_fov, range_m, cameras)


def _as_uint8(values: NDArray[Any], path: Path, prop: str) -> U8:
    if values.dtype == np.uint8:
        return np.ascontiguousarray(values)
    if values.size and (values.min() < 0 or values.max() > 255):
        raise EvaluationError(
            f"cloud {path}: property {prop!r} holds ids outside 0..255 "
            f"({int(values.min())}..{int(values.max())}); expected fused ids, 255 unlabeled."
        )
    return values.astype(np.uint8)


def run_cloud_paths(run_dir: str | Path) -> list[Path]:
    """The cloud files of a run, ``RUN/clouds/*.ply`` in name order.

    Raises:
        EvaluationError: the run folder or its ``clouds`` folder is missing or empty.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise EvaluationError(
            f"run folder {run} does not exist; give the output folder of `semfuse process`."
        )
    clouds = run / "clouds"
    if not clouds.is_dir():
        raise EvaluationError(
            f"run folder {run} has no clouds/ folder; `semfuse process` writes the labelled "
            "clouds there (was the run made without point cloud output?)."
        )
    paths = sorted(p for p in clouds.glob("*.ply") if p.is_file())
    if not paths:
        raise EvaluationError(f"{clouds} holds no .ply clouds; nothing to evaluate.")
    return paths


def iter_run_clouds(run_dir: str | Path) -> Iterator[LabeledCloud]:
    """Stream the clouds of a run, one file at a time."""
    for path in run_cloud_paths(run_dir):
        yield read_labeled_cloud(path)
