"""The annotated ground-truth map: labelled voxels read from a PLY file and a YAML sidecar.

DESIGN.md's format: a PLY point cloud of voxel centres (or centroids, any point inside its
voxel) with an integer ``label`` vertex property; the voxel size and the label set come from
a YAML sidecar or from the caller. Voxel index = ``floor((xyz - voxel_origin) / voxel_size)``.
Labels are mapped to fused ids through the taxonomy once, at load time, so the lookup of a
cloud's points is a ``searchsorted`` over sorted packed voxel keys.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from semfuse_cli._arrays import F64, I64, U8, U64, Array, Bool
from semfuse_cli.evaluation.errors import EvaluationError, ply_errors
from semfuse_cli.io.mapping_files import FileWording, read_yaml_mapping
from semfuse_cli.io.ply import read_ply, read_ply_header
from semfuse_cli.mapping import _keys
from semfuse_cli.taxonomy import Taxonomy, TaxonomyError, load_taxonomy

#: Label-set name of maps that already hold fused ids (0..C-1, anything else is ignored).
FUSED_LABEL_SET = "fused"
#: Where the voxel size came from, for the report.
VoxelSizeSource = Literal["argument", "sidecar", "ply_comment"]


@dataclass(frozen=True, slots=True, eq=False)
class VoxelLookup:
    """Ground truth of a set of points.

    Attributes:
        labels: ``(N,) uint8`` fused id of each point's voxel; ``unlabeled_id`` where the
            voxel is unlabeled or the point lies outside the map.
        inside: ``(N,) bool``, the point falls into a voxel of the map.
    """

    labels: U8
    inside: Bool


@dataclass(frozen=True, slots=True, eq=False)
class AnnotatedMap:
    """Labelled voxels of a ground-truth map, in fused ids.

    Attributes:
        keys: ``(M,) uint64`` packed voxel indices (the map's layout, ``mapping/_keys.py``),
            sorted and unique.
        labels: ``(M,) uint8`` fused id per voxel (``unlabeled_id``: ignored voxel).
        voxel_size: voxel edge length in metres.
        origin: ``(3,) float64`` corner of voxel (0, 0, 0) in the map frame, metres.
        num_classes: ``C`` of the taxonomy the labels belong to.
        unlabeled_id: the ignored fused id (255).
        label_set: the label set of the file (``"semantickitti"``, ``"fused"``, ...).
        path: the PLY file, ``None`` for a map built in memory.
        sidecar: the YAML sidecar used, if any.
        voxel_size_source: ``"argument"``, ``"sidecar"`` or ``"ply_comment"``.
    """

    keys: U64
    labels: U8
    voxel_size: float
    origin: F64
    num_classes: int
    unlabeled_id: int = 255
    label_set: str = FUSED_LABEL_SET
    path: Path | None = None
    sidecar: Path | None = None
    voxel_size_source: VoxelSizeSource = "argument"

    @property
    def num_voxels(self) -> int:
        """Number of voxels ``M`` (labelled or not)."""
        return int(self.keys.shape[0])

    @property
    def indices(self) -> I64:
        """``(M, 3) int64`` voxel indices, in key order."""
        return _keys.unpack(self.keys).astype(np.int64)

    def class_voxel_counts(self) -> I64:
        """``(C,) int64`` voxels per fused class (ignored voxels are not counted)."""
        counts = np.bincount(self.labels, minlength=256)[: self.num_classes]
        return counts.astype(np.int64)

    def lookup(self, xyz: ArrayLike) -> VoxelLookup:
        """Ground-truth label of each point: the label of the voxel it falls into.

        Args:
            xyz: ``(N, 3)`` point coordinates in the map frame (any float dtype).

        Returns:
            The per-point labels and the inside-map mask; non-finite points are outside.
        """
        points = np.asarray(xyz)
        if points.ndim != 2 or points.shape[1] != 3:
            raise EvaluationError(f"points must have shape (N, 3), got {points.shape}.")
        idx, valid = _keys.voxel_indices_within(points, self.voxel_size, self.origin)
        query = _keys.pack(idx)
        labels = np.full(points.shape[0], self.unlabeled_id, dtype=np.uint8)
        if self.num_voxels == 0:
            return VoxelLookup(labels=labels, inside=np.zeros(points.shape[0], dtype=bool))
        # Sorted needles make searchsorted's binary searches cache-friendly (5x faster for
        # 100k voxels); sorting them costs less than it saves.
        order = np.argsort(query)
        pos = np.empty_like(order)
        pos[order] = np.searchsorted(self.keys, query[order])
        np.minimum(pos, self.num_voxels - 1, out=pos)
        inside = valid & (self.keys[pos] == query)
        labels[inside] = self.labels[pos[inside]]
        return VoxelLookup(labels=labels, inside=inside)


def build_annotated_map(
    positions: ArrayLike,
    labels: ArrayLike,
    voxel_size: float,
    *,
    origin: ArrayLike = (0.0, 0.0, 0.0),
    taxonomy: Taxonomy | None = None,
    label_set: str = FUSED_LABEL_SET,
    path: Path | None = None,
    sidecar: Path | None = None,
    voxel_size_source: VoxelSizeSource = "argument",
) -> AnnotatedMap:
    """Build a map from one point per voxel (centre or centroid) and its fused label.

    Args:
        positions: ``(M, 3)`` points, each inside its voxel.
        labels: ``(M,)`` fused ids; ids outside ``0..C-1`` become ``unlabeled_id``.
        voxel_size: voxel edge in metres, > 0.
        origin: corner of voxel (0, 0, 0).
        taxonomy: the fused class set (the bundled one when omitted).
        label_set, path, sidecar, voxel_size_source: provenance, kept for the report.

    Raises:
        EvaluationError: bad shapes, non-finite positions, a bad voxel size, or two points
            in one voxel with different labels (a sign of a wrong voxel size).
    """
    tax = taxonomy or load_taxonomy()
    where = f"annotated map {path}" if path else "annotated map"
    size = _check_voxel_size(voxel_size, where)
    xyz = np.asarray(positions, dtype=np.float64)
    ids = np.asarray(labels)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or ids.shape != (xyz.shape[0],):
        raise EvaluationError(
            f"{where}: positions must be (M, 3) and labels (M,), got {xyz.shape} and {ids.shape}."
        )
    corner = np.asarray(origin, dtype=np.float64).reshape(-1)
    if corner.shape != (3,) or not np.all(np.isfinite(corner)):
        raise EvaluationError(f"{where}: voxel_origin must be 3 finite numbers, got {origin!r}.")
    keys, fused = _unique_voxels(_voxel_keys(xyz, size, corner, where), _fused_ids(ids, tax))
    _check_conflicts(keys, fused, size, where)
    keep = np.concatenate([np.ones(min(keys.size, 1), dtype=bool), keys[1:] != keys[:-1]])
    return AnnotatedMap(
        keys=keys[keep],
        labels=fused[keep],
        voxel_size=size,
        origin=corner,
        num_classes=tax.num_classes,
        unlabeled_id=tax.unlabeled_id,
        label_set=label_set,
        path=path,
        sidecar=sidecar,
        voxel_size_source=voxel_size_source,
    )


def _voxel_keys(xyz: F64, size: float, corner: F64, where: str) -> U64:
    """The packed voxel key of every map position; an error names the first outside one."""
    idx, valid = _keys.voxel_indices_within(xyz, size, corner)
    if not np.all(valid):
        bad = int(np.count_nonzero(~valid))
        first = int(np.flatnonzero(~valid)[0])
        raise EvaluationError(
            f"{where}: {bad} voxel positions are non-finite or outside voxels "
            f"{_keys.INDEX_MIN.tolist()}..{_keys.INDEX_MAX.tolist()} of the origin "
            f"(first: vertex {first} at "
            f"{xyz[first].tolist()}); fix the file or its voxel_origin."
        )
    return _keys.pack(idx)


def _unique_voxels(keys: U64, fused: U8) -> tuple[U64, U8]:
    """Keys and labels in key order (stable: repeats keep their file order)."""
    order = np.argsort(keys, kind="stable")
    return keys[order], fused[order]


def _check_conflicts(keys: U64, fused: U8, size: float, where: str) -> None:
    """Two points of one voxel (sorted ``keys``) must carry one label."""
    conflict = (keys[1:] == keys[:-1]) & (fused[1:] != fused[:-1])
    if np.any(conflict):
        at = int(np.flatnonzero(conflict)[0])
        cell = _keys.unpack(keys[at : at + 1])[0].tolist()
        raise EvaluationError(
            f"{where}: {int(np.count_nonzero(conflict))} voxels hold several points with "
            f"different labels (first: voxel {cell}, labels {int(fused[at])} and "
            f"{int(fused[at + 1])}) at voxel_size {size} m. The voxel size is probably "
            "wrong: give the one the map was built with (sidecar `voxel_size` or "
            "--voxel-size)."
        )


def load_annotated_map(
    ply_path: str | Path,
    voxel_size: float | None = None,
    label_set: str | None = None,
    *,
    sidecar: str | Path | None = None,
    taxonomy: Taxonomy | None = None,
) -> AnnotatedMap:
    """Read an annotated map: a PLY of voxel points with a ``label`` property.

    The voxel size and label set come from the arguments, else from the YAML sidecar (the
    ``sidecar`` argument, else ``<stem>.yaml``, else ``labels.yaml`` in the same folder
    unless its ``map_file`` names another file). Sidecar keys read: ``voxel_size``,
    ``label_set``, ``voxel_origin`` (default 0 0 0) and ``ignore_ids`` (source ids to
    ignore besides those the label map already ignores); other keys are allowed. The voxel
    size may also come from a PLY ``comment voxel_size <metres>`` header line.

    Args:
        ply_path: the map's PLY file.
        voxel_size: voxel edge in metres (overrides the sidecar).
        label_set: ``"fused"`` or a taxonomy label-map name such as ``"semantickitti"``
            (overrides the sidecar).
        sidecar: an explicit YAML sidecar.
        taxonomy: the fused class set (the bundled one when omitted).

    Raises:
        EvaluationError: missing file, no ``label`` property, unknown label set, no voxel
            size anywhere, malformed sidecar, conflicting voxels.
    """
    path = Path(ply_path)
    if not path.is_file():
        raise EvaluationError(
            f"annotated map {path} does not exist; give the PLY file of the ground-truth "
            "map (voxel points with an integer `label` property)."
        )
    tax = taxonomy or load_taxonomy()
    side_path = _find_sidecar(path, None if sidecar is None else Path(sidecar))
    side = _read_sidecar(side_path) if side_path else {}
    vertices, comments = _map_vertices(path)
    set_name = label_set if label_set is not None else side.get("label_set")
    if set_name is None:
        raise EvaluationError(
            f"annotated map {path}: the label set is not given; pass it (--label-set) or "
            f"add `label_set:` to a sidecar {path.with_suffix('.yaml').name}. "
            f"Known: {', '.join(_label_set_names(tax))}."
        )
    size, size_source = _voxel_size(voxel_size, side, comments, path, side_path)
    fused = _fused_map_labels(vertices["label"], set_name, side.get("ignore_ids", []), tax, path)
    xyz = np.stack([vertices[a] for a in "xyz"], axis=1)
    return build_annotated_map(
        xyz,
        fused,
        size,
        origin=side.get("voxel_origin", (0.0, 0.0, 0.0)),
        taxonomy=tax,
        label_set=set_name,
        path=path,
        sidecar=side_path,
        voxel_size_source=size_source,
    )


def _map_vertices(path: Path) -> tuple[dict[str, Array], tuple[str, ...]]:
    """The map's vertex arrays (x, y, z and label at least) and its header comments."""
    with ply_errors():
        vertices = read_ply(path)
        comments = read_ply_header(path).comments
    names = tuple(vertices)
    missing = [n for n in ("x", "y", "z", "label") if n not in names]
    if missing:
        raise EvaluationError(
            f"annotated map {path} has no {', '.join(repr(n) for n in missing)} vertex "
            f"property (it has: {', '.join(names) or 'none'}); the map needs x, y, z and an "
            "integer `label` per voxel."
        )
    return vertices, comments


def _fused_map_labels(labels: Array, set_name: str, ignore: Any, tax: Taxonomy, path: Path) -> U8:
    """The map's labels as fused ids, the sidecar's ``ignore_ids`` unlabeled."""
    raw = _integer_labels(labels, path)
    fused = _map_labels(raw, set_name, tax, path)
    if len(ignore):
        fused[np.isin(raw, np.asarray(ignore, dtype=np.int64))] = tax.unlabeled_id
    _check_labeled(raw, fused, set_name, tax, path)
    return fused


def _check_labeled(raw: I64, fused: U8, set_name: str, tax: Taxonomy, path: Path) -> None:
    """A map without a voxel, or without one voxel of a taxonomy class, scores nothing:
    every IoU would be '-'. Most often the label set is the wrong one."""
    if raw.size == 0:
        raise EvaluationError(
            f"annotated map {path} holds no voxels; give the PLY of a map with labelled voxels."
        )
    if np.any(fused != tax.unlabeled_id):
        return
    found = np.unique(raw)
    shown = ", ".join(str(int(v)) for v in found[:12]) + (", ..." if found.size > 12 else "")
    raise EvaluationError(
        f"annotated map {path}: none of its {raw.size} voxels has a label of the taxonomy "
        f"{tax.name!r} (labels {shown} read as label set {set_name!r}); give the map's "
        f"label set (--label-set or `label_set:` in its sidecar; known: "
        f"{', '.join(_label_set_names(tax))})."
    )


def _check_voxel_size(value: object, where: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not math.isfinite(value)
        or value <= 0
    ):
        raise EvaluationError(
            f"{where}: voxel_size must be a positive number of metres, got {value!r}."
        )
    return float(value)


def _find_sidecar(ply: Path, explicit: Path | None) -> Path | None:
    if explicit is not None:
        if not explicit.is_file():
            raise EvaluationError(f"sidecar {explicit} of annotated map {ply} does not exist.")
        return explicit
    for candidate in (ply.with_suffix(".yaml"), ply.with_suffix(".yml")):
        if candidate.is_file():
            return candidate
    shared = ply.with_name("labels.yaml")
    if shared.is_file():
        named = _read_yaml(shared).get("map_file")
        # A folder's labels.yaml may describe another map; use it only for this one.
        if named is None or str(named) == ply.name:
            return shared
    return None


_SIDECAR_WORDING = FileWording(
    unreadable="cannot read sidecar {path}: {err}.",
    malformed="sidecar {path} is not valid YAML {err}.",
    not_mapping="sidecar {path} must be a YAML mapping (voxel_size:, label_set:), got a {kind}.",
)


def _read_yaml(path: Path) -> dict[str, Any]:
    return read_yaml_mapping(path, EvaluationError, _SIDECAR_WORDING, empty_ok=True)


def _read_sidecar(path: Path) -> dict[str, Any]:
    """The sidecar's known keys, type-checked; unknown keys are descriptive and ignored."""
    data = _read_yaml(path)
    out: dict[str, Any] = {}
    if "voxel_size" in data:
        out["voxel_size"] = _check_voxel_size(data["voxel_size"], f"sidecar {path}")
    if "label_set" in data:
        if not isinstance(data["label_set"], str):
            raise EvaluationError(
                f"sidecar {path}: label_set must be a name such as 'semantickitti' or "
                f"'fused', got {data['label_set']!r}."
            )
        out["label_set"] = data["label_set"]
    if "voxel_origin" in data:
        origin = data["voxel_origin"]
        if (
            not isinstance(origin, list)
            or len(origin) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)
        ):
            raise EvaluationError(
                f"sidecar {path}: voxel_origin must be a list of 3 numbers, got {origin!r}."
            )
        out["voxel_origin"] = tuple(float(v) for v in origin)
    if "ignore_ids" in data:
        ids = data["ignore_ids"]
        if not isinstance(ids, list) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in ids
        ):
            raise EvaluationError(
                f"sidecar {path}: ignore_ids must be a list of integer label ids, got {ids!r}."
            )
        out["ignore_ids"] = ids
    return out


def _voxel_size(
    argument: float | None,
    side: dict[str, Any],
    comments: tuple[str, ...],
    ply: Path,
    side_path: Path | None,
) -> tuple[float, VoxelSizeSource]:
    if argument is not None:
        return _check_voxel_size(argument, f"annotated map {ply}"), "argument"
    if "voxel_size" in side:
        return float(side["voxel_size"]), "sidecar"
    for comment in comments:
        words = comment.split()
        if len(words) == 2 and words[0] == "voxel_size":
            try:
                return _check_voxel_size(float(words[1]), f"{ply} header"), "ply_comment"
            except ValueError:
                pass
    looked = f"sidecar {side_path} has no voxel_size" if side_path else "no sidecar found"
    raise EvaluationError(
        f"annotated map {ply}: the voxel size is not given ({looked}; looked for "
        f"{ply.with_suffix('.yaml').name} and labels.yaml beside it). Pass it (--voxel-size, "
        f"e.g. 0.25) or add `voxel_size: 0.25` to {ply.with_suffix('.yaml').name}."
    )


def _integer_labels(values: NDArray[Any], path: Path) -> I64:
    if values.dtype.kind in "iu":
        return values.astype(np.int64)
    # Some tools store labels as floats; accept them only when they hold whole numbers.
    if np.all(np.isfinite(values)) and np.all(values == np.round(values)):
        return values.astype(np.int64)
    raise EvaluationError(
        f"annotated map {path}: the `label` property must hold integer ids, got "
        f"non-integer {values.dtype} values."
    )


def _label_set_names(tax: Taxonomy) -> tuple[str, ...]:
    return (FUSED_LABEL_SET, *tax.label_map_names())


def _fused_ids(ids: NDArray[Any], tax: Taxonomy) -> U8:
    """Fused ids as they are; anything outside ``0..C-1`` becomes unlabeled."""
    as_int = np.asarray(ids).astype(np.int64)
    known = (as_int >= 0) & (as_int < tax.num_classes)
    return np.where(known, as_int, tax.unlabeled_id).astype(np.uint8)


def _map_labels(raw: I64, label_set: str, tax: Taxonomy, path: Path) -> U8:
    if label_set in (FUSED_LABEL_SET, tax.name):
        return _fused_ids(raw, tax)
    try:
        label_map = tax.label_map(label_set)
    except TaxonomyError as err:
        raise EvaluationError(
            f"annotated map {path}: unknown label set {label_set!r}; known: "
            f"{', '.join(_label_set_names(tax))}. SemanticKITTI raw ids are "
            "'semantickitti'; a map in fused ids is 'fused'."
        ) from err
    return np.array(label_map(raw), dtype=np.uint8)
