"""``semfuse export objects``: the map's persons and cars (or other classes) as objects in a
GeoJSON file.

Clustering: the voxels whose label is one of the chosen classes are split per class into
connected components, two voxels being connected when they touch at a face, an edge or a
corner (26-neighbourhood on the voxel grid, i.e. centres at most ``sqrt(3)`` voxels apart).
A component is one object; components of fewer than ``min_voxels`` voxels are dropped as
noise. No distance threshold beyond touching is used, so two persons a voxel apart stay two.

Each object: its class, the mean of its voxel centres (``center``, m), its axis-aligned
extent (``size``, m: the voxels' span plus one voxel), its mean label probability
(``probability``), its voxel count, and first and last seen (the earliest and the latest
stamp of a scan that observed one of its voxels). Coordinates are in the map frame; with a
georeference (the log's ``NavSatFix``, :mod:`~semfuse_cli.export.georef`) the geometry is
a WGS84 point ``[longitude, latitude, height]`` as RFC 7946 asks and the map-frame centre
stays in the properties; without one the geometry holds the map-frame ``[x, y, z]`` and the
collection names its frame (``semfuse:frame``).
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, F64, I64, U8
from semfuse_cli.export.atomic import write_text_atomic
from semfuse_cli.export.errors import ExportInputError
from semfuse_cli.export.georef import GeoReference
from semfuse_cli.export.map_source import label_probability, map_parts
from semfuse_cli.mapping import StoredMap
from semfuse_cli.mapping.config import Horizon

DEFAULT_CLASSES = ("person", "car")
DEFAULT_MIN_VOXELS = 10
# Half of the 26 neighbour offsets: each pair of touching voxels is found once.
_HALF_OFFSETS = np.array(
    [
        (dx, dy, dz)
        for dx in (-1, 0, 1)
        for dy in (-1, 0, 1)
        for dz in (-1, 0, 1)
        if (dx, dy, dz) > (0, 0, 0)
    ],
    dtype=np.int64,
)


@dataclass(frozen=True, slots=True)
class MapObject:
    """One cluster of voxels of one class (see the module doc)."""

    class_id: int
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    probability: float
    voxels: int
    first_ns: int
    last_ns: int


@dataclass(frozen=True, slots=True, eq=False)
class _Voxels:
    """The chosen classes' voxels: ``keys (N, 3) int64``, ``centers (N, 3)``, ``labels``,
    ``probability``, ``first_ns``, ``last_ns``."""

    keys: I64
    centers: F64
    labels: U8
    probability: F32
    first_ns: I64
    last_ns: I64


def class_ids(names: Sequence[str], class_names: Sequence[str]) -> list[int]:
    """The ids of the class ``names`` in ``class_names``.

    Raises:
        ExportInputError: a name is not a class.
    """
    unknown = [n for n in names if n not in class_names]
    if unknown or not names:
        raise ExportInputError(
            f"unknown object class {', '.join(unknown) or '(none given)'}; choose from "
            f"{', '.join(class_names)}."
        )
    return [list(class_names).index(n) for n in names]


def find_objects(
    source: StoredMap,
    classes: Sequence[int],
    *,
    horizon: Horizon | None = None,
    min_voxels: int = DEFAULT_MIN_VOXELS,
) -> list[MapObject]:
    """The objects of ``classes`` in ``source``, ordered by class, then first seen.

    Raises:
        ExportInputError: ``min_voxels < 1``, or the map cannot be read.
    """
    if min_voxels < 1:
        raise ExportInputError(f"min_voxels must be >= 1, got {min_voxels}.")
    voxels = _gather(source, classes, horizon)
    components = connected_components(voxels.keys, voxels.labels)
    order = np.argsort(components, kind="stable")
    _, starts = np.unique(components[order], return_index=True)
    ends = np.append(starts[1:], order.shape[0])
    found = [
        _describe(voxels, order[a:b], float(source.config.voxel_size))
        for a, b in zip(starts.tolist(), ends.tolist(), strict=True)  # objects, not voxels
        if b - a >= min_voxels
    ]
    return sorted(found, key=lambda o: (o.class_id, o.first_ns, o.center))


def _gather(source: StoredMap, classes: Sequence[int], horizon: Horizon | None) -> _Voxels:
    wanted = np.asarray(list(classes), np.uint8)
    keep: list[dict[str, NDArray[Any]]] = []
    for part in map_parts(source, horizon):
        sel = np.isin(part.labels, wanted)
        keep.append(
            {
                "keys": part.keys[sel].astype(np.int64),
                "centers": part.centers[sel].astype(np.float64),
                "labels": part.labels[sel],
                "probability": label_probability(part)[sel],
                "first_ns": part.first_ns[sel],
                "last_ns": part.last_ns[sel],
            }
        )
    empty = {
        "keys": np.zeros((0, 3), np.int64),
        "centers": np.zeros((0, 3), np.float64),
        "labels": np.zeros(0, np.uint8),
        "probability": np.zeros(0, np.float32),
        "first_ns": np.zeros(0, np.int64),
        "last_ns": np.zeros(0, np.int64),
    }
    return _Voxels(**{k: np.concatenate([v, *(p[k] for p in keep)]) for k, v in empty.items()})


def connected_components(keys: I64, labels: U8) -> I64:
    """``(N,)`` component id of each voxel: voxels of one label that touch (26-neighbours)
    share an id (the smallest index among them)."""
    n = keys.shape[0]
    comp = np.arange(n, dtype=np.int64)
    if n < 2:
        return comp
    lo = keys.min(axis=0) - 1
    span = keys.max(axis=0) - lo + 2
    packed = _pack(keys - lo, span)
    order = np.argsort(packed)
    sorted_keys = packed[order]
    pairs_a, pairs_b = [], []
    for offset in _HALF_OFFSETS:  # 13 offsets, each vectorized over all voxels
        probe = _pack(keys - lo + offset, span)
        pos = np.minimum(np.searchsorted(sorted_keys, probe), n - 1)
        hit = sorted_keys[pos] == probe
        a, b = np.flatnonzero(hit), order[pos[hit]]
        same = labels[a] == labels[b]
        pairs_a.append(a[same])
        pairs_b.append(b[same])
    a, b = np.concatenate(pairs_a), np.concatenate(pairs_b)
    while True:  # min-label propagation with pointer jumping: O(log diameter) rounds
        before = comp.copy()
        np.minimum.at(comp, a, comp[b])
        np.minimum.at(comp, b, comp[a])
        comp = comp[comp]
        if np.array_equal(comp, before):
            return comp


def _pack(keys: I64, span: I64) -> I64:
    out: I64 = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    return out


def _describe(voxels: _Voxels, members: I64, voxel_size: float) -> MapObject:
    centers = voxels.centers[members]
    extent = centers.max(axis=0) - centers.min(axis=0) + voxel_size
    mean = centers.mean(axis=0)
    return MapObject(
        class_id=int(voxels.labels[members[0]]),
        center=(float(mean[0]), float(mean[1]), float(mean[2])),
        size=(float(extent[0]), float(extent[1]), float(extent[2])),
        probability=float(voxels.probability[members].mean()),
        voxels=int(members.shape[0]),
        first_ns=int(voxels.first_ns[members].min()),
        last_ns=int(voxels.last_ns[members].max()),
    )


def objects_geojson(
    objects: Sequence[MapObject],
    class_names: Sequence[str],
    *,
    frame: str,
    geo: GeoReference | None = None,
) -> dict[str, Any]:
    """A GeoJSON FeatureCollection of ``objects`` (see the module doc)."""
    features = []
    where = geo.to_geodetic(np.array([o.center for o in objects])) if geo and objects else None
    for i, obj in enumerate(objects):
        if where is not None:
            lat, lon, height = (float(v) for v in where[i])
            coordinates = [round(lon, 9), round(lat, 9), round(height, 3)]
        else:
            coordinates = [round(v, 3) for v in obj.center]
        features.append(
            {
                "type": "Feature",
                "id": i,
                "geometry": {"type": "Point", "coordinates": coordinates},
                "properties": {
                    "class": class_names[obj.class_id],
                    "class_id": obj.class_id,
                    "center": [round(v, 3) for v in obj.center],
                    "size": [round(v, 3) for v in obj.size],
                    "probability": round(obj.probability, 4),
                    "voxels": obj.voxels,
                    "first_seen_ns": obj.first_ns,
                    "last_seen_ns": obj.last_ns,
                    "first_seen": _iso(obj.first_ns),
                    "last_seen": _iso(obj.last_ns),
                },
            }
        )
    collection: dict[str, Any] = {"type": "FeatureCollection", "features": features}
    collection["semfuse:frame"] = "WGS84" if geo is not None else frame
    collection["semfuse:map_frame"] = frame
    if geo is not None:
        collection["semfuse:georeference"] = geo.describe()
    return collection


def write_objects_geojson(path: str | Path, collection: dict[str, Any]) -> Path:
    """Write a collection of :func:`objects_geojson` atomically."""
    return write_text_atomic(Path(path), json.dumps(collection, indent=1) + "\n")


def _iso(stamp_ns: int) -> str:
    when = dt.datetime.fromtimestamp(stamp_ns / 1e9, dt.UTC)
    return when.isoformat(timespec="milliseconds").replace("+00:00", "Z")
