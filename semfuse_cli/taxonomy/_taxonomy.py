"""The fused class set and the label maps into it, as typed records.

The records are built by :func:`semfuse_cli.taxonomy.load_taxonomy` from the YAML files of
this package; they can also be constructed directly (tests, tiny synthetic taxonomies), in
which case ``__post_init__`` checks the structural invariants other stages rely on.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from semfuse_cli._arrays import F32, I32, U8, Bool
from semfuse_cli.taxonomy.errors import TaxonomyError

Color = tuple[int, int, int]

# Labels are stored as uint8 images/arrays, so every fused id, the ignored one included,
# must fit in 0..255.
MAX_LABEL_ID = 255


def _suggest(name: str, candidates: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(candidates), n=3, cutoff=0.6)
    return f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""


@dataclass(frozen=True, slots=True)
class ClassInfo:
    """One scored class of the fused class set.

    Attributes:
        id: index of the class in every ``(..., C)`` score vector, ``0 <= id < C``.
        name: unique snake-case name (``road``, ``traffic_sign``, ...).
        color: ``(r, g, b)``, each 0..255, used for colour images and coloured clouds.
        dynamic: True for (potentially) moving objects (person, vehicles).
        smoothing_alpha: weight of the current frame in the temporal smoothing of the fused
            image (Eq. 4), in ``(0, 1]``; larger means less smoothing.
        detectable: True when the bundled detectors can report this class.
    """

    id: int
    name: str
    color: Color
    dynamic: bool
    smoothing_alpha: float
    detectable: bool = False


@dataclass(frozen=True, slots=True, eq=False)
class LabelMap:
    """A map from one source label set (a dataset or a model's outputs) to fused ids.

    Attributes:
        source: name of the label set, e.g. ``"semantickitti"`` (see
            :meth:`Taxonomy.label_map_names`).
        names: source id -> source class name, as the source dataset spells it.
        lut: ``(max_source_id + 1,) int32`` source id -> fused id; ids the source does not
            define and ignored classes hold ``unlabeled_id``. Read-only.
        unlabeled_id: the fused id of ignored classes (255).
        aliases: other spellings of source class names -> source id (machine names, the
            names of older dataset versions).
        description: one line on what the source ids are.
    """

    source: str
    names: Mapping[int, str]
    lut: I32
    unlabeled_id: int = MAX_LABEL_ID
    aliases: Mapping[str, int] = field(default_factory=dict)
    description: str = ""
    # lut as uint8 with one extra trailing entry holding unlabeled_id: clipping any input id
    # to [-1, len(lut)] then indexes that entry for everything outside the table.
    _table: U8 = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lut = np.asarray(self.lut)
        if lut.ndim != 1 or lut.size == 0 or lut.dtype.kind not in "iu":
            raise TaxonomyError(
                f"label map {self.source!r}: lut must be a non-empty 1-D integer array, got "
                f"shape {lut.shape} dtype {lut.dtype}."
            )
        if not 0 <= self.unlabeled_id <= MAX_LABEL_ID:
            raise TaxonomyError(
                f"label map {self.source!r}: unlabeled_id {self.unlabeled_id} is outside "
                f"0..{MAX_LABEL_ID}."
            )
        if lut.min() < 0 or lut.max() > MAX_LABEL_ID:
            raise TaxonomyError(
                f"label map {self.source!r}: lut values must be fused ids in "
                f"0..{MAX_LABEL_ID}, got {lut.min()}..{lut.max()}."
            )
        lut = lut.astype(np.int32)  # a copy, so the caller's array stays theirs
        lut.flags.writeable = False
        table = np.append(lut, self.unlabeled_id).astype(np.uint8)
        table.flags.writeable = False
        object.__setattr__(self, "lut", lut)
        object.__setattr__(self, "_table", table)
        object.__setattr__(self, "names", MappingProxyType(dict(self.names)))
        object.__setattr__(self, "aliases", MappingProxyType(dict(self.aliases)))

    def __call__(self, ids: npt.ArrayLike) -> U8:
        """Map source ids to fused ids, element-wise.

        Args:
            ids: integer array (any shape, any integer dtype) or an int of source ids.
                SemanticKITTI ``.label`` values must be masked to their semantic part
                (``value & 0xFFFF``) first.

        Returns:
            uint8 array of the same shape; ids outside the table (negative, too large or
            undefined by the source) give ``unlabeled_id``.
        """
        arr = np.asarray(ids)
        if arr.size == 0:
            return np.empty(arr.shape, dtype=np.uint8)
        if arr.dtype.kind not in "iu":
            raise TaxonomyError(
                f"label map {self.source!r}: source ids must be integers, got dtype "
                f"{arr.dtype}. Convert them with .astype(np.int64) (after rounding) first."
            )
        n = self.lut.shape[0]
        # Unsigned ids cannot be negative (and -1 is not representable in their dtype).
        idx = np.minimum(arr, n) if arr.dtype.kind == "u" else np.clip(arr, -1, n)
        return np.asarray(np.take(self._table, idx), dtype=np.uint8)

    @property
    def num_source_classes(self) -> int:
        """Number of classes the source label set defines (``len(names)``)."""
        return len(self.names)

    def id_by_name(self, name: str) -> int:
        """The source id of a source class, by its name or an alias.

        Exact matches win; otherwise the match ignores case. Raises :class:`TaxonomyError`
        listing the source's class names when nothing matches.
        """
        by_name = {n: i for i, n in self.names.items()}
        if name in by_name:
            return by_name[name]
        if name in self.aliases:
            return self.aliases[name]
        folded = {n.casefold(): i for n, i in (*by_name.items(), *self.aliases.items())}
        if name.casefold() in folded:
            return folded[name.casefold()]
        raise TaxonomyError(
            f"label map {self.source!r} has no class named {name!r}.{_suggest(name, by_name)} "
            f"Its classes are: {', '.join(repr(n) for n in by_name)}."
        )


@dataclass(frozen=True, slots=True, eq=False)
class Taxonomy:
    """The fused class set, its colours and smoothing weights, and the label maps into it.

    Attributes:
        classes: the ``C`` scored classes, ``classes[i].id == i``.
        unlabeled_id: fused id of ignored points/pixels (255); not a score column.
        unlabeled_name: name of the ignored class (``"unlabeled"``).
        unlabeled_color: colour of ignored points/pixels, black by default.
        label_maps: source name -> :class:`LabelMap`.
        name: name of the class set, from the taxonomy file.
        path: the taxonomy file it was loaded from, or None.
    """

    classes: tuple[ClassInfo, ...]
    unlabeled_id: int = MAX_LABEL_ID
    unlabeled_name: str = "unlabeled"
    unlabeled_color: Color = (0, 0, 0)
    label_maps: Mapping[str, LabelMap] = field(default_factory=dict)
    name: str = "semfuse"
    path: Path | None = None

    def __post_init__(self) -> None:
        ids = [c.id for c in self.classes]
        if not self.classes or ids != list(range(len(ids))):
            raise TaxonomyError(
                f"taxonomy {self.name!r}: class ids must be 0..C-1 in order, got {ids}."
            )
        if not len(ids) <= self.unlabeled_id <= MAX_LABEL_ID:
            raise TaxonomyError(
                f"taxonomy {self.name!r}: unlabeled_id {self.unlabeled_id} must lie in "
                f"{len(ids)}..{MAX_LABEL_ID} (above the scored class ids, within uint8)."
            )
        names = [c.name for c in self.classes] + [self.unlabeled_name]
        if len(set(names)) != len(names):
            raise TaxonomyError(f"taxonomy {self.name!r}: class names repeat: {names}.")
        object.__setattr__(self, "label_maps", MappingProxyType(dict(self.label_maps)))

    @property
    def num_classes(self) -> int:
        """``C``, the number of scored classes (the length of every score vector)."""
        return len(self.classes)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the scored classes, indexed by id."""
        return tuple(c.name for c in self.classes)

    @property
    def colors(self) -> U8:
        """``(C, 3) uint8`` RGB colour per scored class."""
        return np.array([c.color for c in self.classes], dtype=np.uint8)

    @property
    def dynamic_mask(self) -> Bool:
        """``(C,) bool``, True for the dynamic classes."""
        return np.array([c.dynamic for c in self.classes], dtype=np.bool_)

    @property
    def detectable_mask(self) -> Bool:
        """``(C,) bool``, True for the classes the bundled detectors report."""
        return np.array([c.detectable for c in self.classes], dtype=np.bool_)

    @property
    def smoothing_alpha(self) -> F32:
        """``(C,) float32`` per-class alpha of Eq. 4 (weight of the current frame)."""
        return np.array([c.smoothing_alpha for c in self.classes], dtype=np.float32)

    def color_lut(self) -> U8:
        """``(256, 3) uint8`` colour per uint8 label: scored classes, then the unlabeled
        colour for ``unlabeled_id`` and for every other id."""
        lut = np.empty((MAX_LABEL_ID + 1, 3), dtype=np.uint8)
        lut[:] = self.unlabeled_color
        lut[: self.num_classes] = self.colors
        return lut

    def colorize(self, labels: npt.ArrayLike) -> U8:
        """``(..., 3) uint8`` RGB image/cloud colours of an integer label array ``(...)``;
        labels outside 0..255 get the unlabeled colour."""
        arr = np.asarray(labels)
        if arr.size and arr.dtype.kind not in "iu":
            raise TaxonomyError(f"labels must be integers, got dtype {arr.dtype}.")
        if arr.dtype == np.uint8:
            idx = arr  # every uint8 value has a row in the lut
        else:
            inside = (arr >= 0) & (arr <= MAX_LABEL_ID)
            idx = np.where(inside, arr, self.unlabeled_id).astype(np.intp)
        # np.take is several times faster than fancy indexing for row gathers.
        return np.take(self.color_lut(), idx, axis=0)

    def id_of(self, name: str) -> int:
        """Fused id of a class name (``unlabeled`` gives ``unlabeled_id``)."""
        for c in self.classes:
            if c.name == name:
                return c.id
        if name == self.unlabeled_name:
            return self.unlabeled_id
        known = (*self.names, self.unlabeled_name)
        raise TaxonomyError(
            f"unknown fused class {name!r}.{_suggest(name, known)} "
            f"The classes of {self.name!r} are: {', '.join(known)}."
        )

    def name_of(self, class_id: int) -> str:
        """Name of a fused id (a scored class or ``unlabeled_id``)."""
        if 0 <= class_id < self.num_classes:
            return self.classes[class_id].name
        if class_id == self.unlabeled_id:
            return self.unlabeled_name
        raise TaxonomyError(
            f"unknown fused class id {class_id}; {self.name!r} has ids 0..{self.num_classes - 1}"
            f" and {self.unlabeled_id} ({self.unlabeled_name})."
        )

    def label_map(self, source: str) -> LabelMap:
        """The label map of one source label set, e.g. ``"mapillary_vistas"``."""
        try:
            return self.label_maps[source]
        except KeyError:
            available = ", ".join(self.label_map_names()) or "(none)"
            raise TaxonomyError(
                f"no label map {source!r}.{_suggest(source, self.label_maps)} Available: "
                f"{available}. A new label set needs a map_*.yaml file listed under "
                "`label_maps` in the taxonomy file (see docs/taxonomy.md)."
            ) from None

    def label_map_names(self) -> tuple[str, ...]:
        """Names of the available label maps, in the order of the taxonomy file."""
        return tuple(self.label_maps)
