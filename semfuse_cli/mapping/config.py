"""Configuration of the semantic voxel map (paper Sec. III-D)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

from semfuse_cli.mapping.errors import MapConfigError

Eviction = Literal["drop", "fold"]
DynamicPolicy = Literal["keep", "short_only"]
PointFusion = Literal["product", "mean"]
DequeDtype = Literal["float16", "float32"]
Horizon = Literal["short", "long"]

#: Upper bound of ``horizon_scans``; the window costs about ``n * 35 B`` per voxel of a scan.
MAX_HORIZON_SCANS = 10_000
#: Settings of where the map is kept (memory or disk), not of what it holds: they are not
#: stored in map files and maps that differ only in them merge.
STORAGE_FIELDS = ("tile_size", "working_radius")


@dataclass(frozen=True, slots=True)
class MapConfig:
    """Settings of one :class:`~semfuse_cli.mapping.voxel_map.SemanticVoxelMap`.

    Attributes:
        voxel_size: edge length of the cubic voxels in metres; voxel index
            ``floor(xyz / voxel_size)``, grid origin at ``(0, 0, 0)``.
        horizon_scans: ``n``, the short horizon: each voxel's deque holds its per-scan
            observations from the last ``n`` scans of the run. ``0`` keeps no deque: every
            scan is fused straight into the infinite-horizon estimate (no short horizon).
        eviction: what happens to a scan once ``n`` newer scans arrived: ``"fold"`` fuses its
            observations into the infinite-horizon estimate (Eq. 9-12), ``"drop"`` discards
            them; a ``"drop"`` map keeps only the short horizon.
        dynamic_policy: ``"keep"`` treats every class alike (the paper's behaviour);
            ``"short_only"`` keeps a voxel's per-scan observation out of the infinite-horizon
            estimate when its most likely class is one of ``dynamic_classes``, so moving
            persons and vehicles appear in the short horizon but never burn into the
            long-term map.
        dynamic_classes: class ids treated as dynamic by ``"short_only"``.
        min_probability: scores are clamped to at least this before the logarithm (Eq. 7),
            so a zero score is strong but finite evidence against a class.
        point_fusion: how the points of one scan in one voxel are merged before the Bayes
            update: ``"product"`` multiplies their likelihoods (sums log-probabilities,
            each point an independent measurement, as the paper's Bayes rule assumes);
            ``"mean"`` takes their geometric mean, so each scan is one vote per voxel.
        deque_dtype: storage type of the per-scan log-probabilities in the deque;
            ``"float16"`` halves the window's memory, ``"float32"`` keeps them exact.
        tile_size: edge length in metres of the cubic tiles a map with a spill folder keeps
            in memory or on disk, rounded to a whole number of voxels (see
            :attr:`tile_voxels`).
        working_radius: tiles farther than this many metres from the latest scan's centre,
            and observed by none of the last ``n`` scans, are written to the spill folder and
            leave memory (read back when a scan reaches them again); ``0`` keeps every tile
            in memory. Only maps given a spill folder spill.
    """

    voxel_size: float = 0.25
    horizon_scans: int = 10
    eviction: Eviction = "fold"
    dynamic_policy: DynamicPolicy = "keep"
    dynamic_classes: tuple[int, ...] = (9, 10, 11, 12)
    min_probability: float = 1e-6
    point_fusion: PointFusion = "product"
    deque_dtype: DequeDtype = "float16"
    tile_size: float = 16.0
    working_radius: float = 150.0

    def __post_init__(self) -> None:
        if not (isinstance(self.voxel_size, int | float) and math.isfinite(self.voxel_size)):
            raise MapConfigError(
                f"mapping.voxel_size must be a finite number of metres, got {self.voxel_size!r}."
            )
        if self.voxel_size <= 0.0:
            raise MapConfigError(
                f"mapping.voxel_size must be > 0 m, got {self.voxel_size}; the paper uses 0.25 m."
            )
        if (
            not isinstance(self.horizon_scans, int)
            or isinstance(self.horizon_scans, bool)
            or not 0 <= self.horizon_scans <= MAX_HORIZON_SCANS
        ):
            raise MapConfigError(
                f"mapping.horizon_scans must be an integer in [0, {MAX_HORIZON_SCANS:_}], "
                f"got {self.horizon_scans!r}; use 0 to keep only the infinite horizon."
            )
        _check_choice("eviction", self.eviction, ("drop", "fold"))
        _check_choice("dynamic_policy", self.dynamic_policy, ("keep", "short_only"))
        _check_choice("point_fusion", self.point_fusion, ("product", "mean"))
        _check_choice("deque_dtype", self.deque_dtype, ("float16", "float32"))
        if self.horizon_scans == 0 and self.eviction == "drop":
            raise MapConfigError(
                "mapping.horizon_scans = 0 with eviction = 'drop' would discard every scan; "
                "set eviction: fold or horizon_scans >= 1."
            )
        self._check_storage()
        if not (0.0 < self.min_probability < 1.0):
            raise MapConfigError(
                f"mapping.min_probability must lie in (0, 1), got {self.min_probability!r}; "
                "the default is 1e-6."
            )
        if any(
            isinstance(c, bool) or not isinstance(c, int) or c < 0 for c in self.dynamic_classes
        ):
            raise MapConfigError(
                "mapping.dynamic_classes must be non-negative integer class ids, "
                f"got {self.dynamic_classes!r}."
            )

    def _check_storage(self) -> None:
        for key in STORAGE_FIELDS:
            value = getattr(self, key)
            if isinstance(value, bool) or not (
                isinstance(value, int | float) and math.isfinite(value) and value >= 0
            ):
                raise MapConfigError(
                    f"mapping.{key} must be a finite number of metres >= 0, got {value!r}."
                )
        if self.tile_size < self.voxel_size:
            raise MapConfigError(
                f"mapping.tile_size ({self.tile_size} m) must be at least one voxel "
                f"({self.voxel_size} m); the default is 32 m."
            )

    @property
    def tile_voxels(self) -> int:
        """Voxels along each edge of a tile: ``tile_size / voxel_size``, rounded."""
        return max(1, round(self.tile_size / self.voxel_size))

    def content_fields(self) -> dict[str, object]:
        """The settings that decide the map's content (all but :data:`STORAGE_FIELDS`), as
        stored in map files and compared by merges."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in STORAGE_FIELDS}

    def check_classes(self, num_classes: int, *, any_policy: bool = False) -> None:
        """Raise :class:`MapConfigError` when this config does not fit ``num_classes``;
        with ``any_policy`` also when ``dynamic_classes`` is unused (``keep``), as for a
        user's config, where a class id that is none is a typo."""
        if self.dynamic_policy != "short_only" and not any_policy:
            return
        bad = [c for c in self.dynamic_classes if c >= num_classes]
        if bad:
            raise MapConfigError(
                f"mapping.dynamic_classes {bad} are not class ids of a {num_classes}-class "
                f"taxonomy (valid: 0..{num_classes - 1}); fix the ids."
            )
        if len(set(self.dynamic_classes)) >= num_classes:
            raise MapConfigError(
                f"mapping.dynamic_classes {list(self.dynamic_classes)} name every class, so "
                "nothing could enter the long-term map; list only the moving classes."
            )

    @property
    def keeps_short(self) -> bool:
        """Whether the map keeps the window of the last ``n`` scans (the short horizon)."""
        return self.horizon_scans > 0

    @property
    def keeps_long(self) -> bool:
        """Whether the map keeps an infinite-horizon estimate."""
        return self.eviction == "fold"


def _check_choice(key: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise MapConfigError(
            f"mapping.{key} must be one of {', '.join(map(repr, allowed))}, got {value!r}."
        )
