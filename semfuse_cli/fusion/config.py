"""Validated configuration of the fusion stage (frozen dataclasses with defaults).

``FusionConfig.from_dict`` reads the ``fusion`` section of a YAML config (``cloud`` and
``image`` subsections). A bad value raises :class:`FusionConfigError` (a ``ConfigError``)
naming the key, e.g. ``fusion.cloud.w_img``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, ClassVar, Literal

from semfuse_cli import config_checks as checks
from semfuse_cli.fusion.errors import FusionConfigError

OcclusionMode = Literal["none", "zbuffer", "depth", "both"]
OCCLUSION_MODES: tuple[str, ...] = ("none", "zbuffer", "depth", "both")
SamplingMethod = Literal["exact", "fast"]
ClusterRule = Literal["nearest", "per_cluster"]
CLUSTER_RULES: tuple[str, ...] = ("nearest", "per_cluster")


def _bool(section: str, name: str, value: object) -> bool:
    return checks.check_bool(section, name, value, error=FusionConfigError)


def _int(section: str, name: str, value: object, minimum: int) -> int:
    return checks.check_int(section, name, value, minimum, error=FusionConfigError)


def _float(section: str, name: str, value: object, allow_inf: bool = False) -> float:
    return checks.check_float(section, name, value, 0.0, allow_inf, error=FusionConfigError)


def _choice(section: str, name: str, value: object, choices: tuple[str, ...]) -> str:
    return checks.check_choice(section, name, value, choices, error=FusionConfigError)


def _check_unit(section: str, name: str, value: object, *, open_low: bool = False) -> float:
    out = _float(section, name, value)
    if out > 1.0 or (open_low and out == 0.0):
        low = "(0" if open_low else "[0"
        raise FusionConfigError(f"{section}.{name} must lie in {low}, 1], got {value!r}.")
    return out


def _check_foreground(section: str, cfg: Any) -> None:
    """The clustering settings shared by the cloud and the image path."""
    _bool(section, "use_clustering", cfg.use_clustering)
    _check_unit(section, "quantile", cfg.quantile, open_low=True)
    _float(section, "cluster_gap_m", cfg.cluster_gap_m)
    _float(section, "cluster_gap_rel", cfg.cluster_gap_rel)
    _int(section, "cluster_min_points", cfg.cluster_min_points, 1)
    _choice(section, "cluster_rule", cfg.cluster_rule, CLUSTER_RULES)
    smoothing = _check_unit(section, "detection_label_smoothing", cfg.detection_label_smoothing)
    if smoothing >= 1.0:
        raise FusionConfigError(
            f"{section}.detection_label_smoothing must be below 1 (1 would erase the detected "
            f"class), got {smoothing}."
        )


@dataclass(frozen=True, slots=True)
class CloudFusionConfig:
    """Per-scan fusion of LiDAR scores with camera segmentation and detections (Eq. 2-3).

    Attributes:
        w_img: weight of the image scores inside the camera's field of view (Eq. 2). The
            paper does not give its value. 0.7 favours the camera, whose segmentation is the
            more reliable one in the paper's Table II (image overlay 54.2 vs. LiDAR 23.8
            mIoU); the LiDAR still decides where the image is unsure.
        use_detections: fuse RGB and thermal detection boxes (Eq. 3).
        use_clustering: fuse a box only into its foreground points (depth clustering and
            the distance quantile, Sec. III-C); ``false`` paints every point in the box
            (ablation).
        quantile: a depth cluster is foreground when it holds any of the box's nearest
            ``quantile`` fraction of points (see ``docs/fusion.md``).
        cluster_gap_m, cluster_gap_rel: consecutive depths (sorted) further apart than
            ``max(cluster_gap_m, cluster_gap_rel * depth)`` start a new cluster.
        cluster_min_points: boxes with fewer points are fused whole (no clustering).
        cluster_rule: ``nearest``: the clusters that hold the box's nearest ``quantile``
            of points are fused whole; ``per_cluster``: every cluster's own nearest
            ``quantile`` of points is fused (the paper's sentence read literally; the
            ``paper`` preset).
        detection_label_smoothing: ``c_det = (1 - e) one_hot(k) + e / C``; 0 is one-hot.
        occlusion: which points a camera cannot see despite projecting into its image:
            ``zbuffer`` (a depth buffer of the scan's own points), ``depth`` (the aligned
            RGB-D depth image, RGB camera only), ``both`` or ``none`` (the paper).
        lidar_spacing_deg: ``[horizontal, vertical]`` angle between the LiDAR's
            neighbouring returns; null (default): measured on each LiDAR's first scan
            (:func:`semfuse_cli.geometry.lidar_spacing.angular_spacing`).
        occlusion_cell: the scan's depth buffer has cells of this many LiDAR spacings
            (angles, not pixels: the test does not depend on the working resolution; see
            :func:`semfuse_cli.geometry.angular_buffer_visible`).
        occlusion_radius_cells: the buffer is min-filtered over ``(2 r + 1)^2`` cells.
        occlusion_grazing_deg: surfaces seen at more than this angle from grazing are not
            hidden by themselves: the relative depth tolerance is the window's vertical
            half-angle over ``tan`` of it (HDL-64: 13 %, OS0-128: 19 %).
        occlusion_tolerance_m: added to that tolerance (range noise).
        depth_radius_deg: the depth image is min-filtered over this angle around each
            point (in pixels of the working resolution), so background points right beside
            a foreground edge count as hidden.
        depth_tolerance_m, depth_tolerance_rel: a point is hidden when it lies more than
            ``depth * rel + m`` behind the depth image. Stereo depth noise grows with
            ``z^2`` (D455: ~4 % at 20 m) and the min-filter picks its low tail, so a
            tight ``rel`` hides visible points (docs/fusion.md measures 3 % against 8 %).
        deskew: per-point motion compensation (needs per-point times; Eq. 1 and beyond).
        min_depth_m, max_depth_m: points outside this depth range are not projected.
        rectified: project with ``P`` (rectified images) instead of ``K, D``.
        sampling: bilinear sampling of the score image, ``exact`` or ``fast`` (cv2.remap).
    """

    SECTION: ClassVar[str] = "fusion.cloud"
    w_img: float = 0.7
    use_detections: bool = True
    use_clustering: bool = True
    quantile: float = 0.25
    cluster_gap_m: float = 0.5
    cluster_gap_rel: float = 0.05
    cluster_min_points: int = 3
    cluster_rule: ClusterRule = "nearest"
    detection_label_smoothing: float = 0.0
    occlusion: OcclusionMode = "both"
    lidar_spacing_deg: tuple[float, float] | None = None
    occlusion_cell: float = 0.8
    occlusion_radius_cells: int = 1
    occlusion_grazing_deg: float = 3.0
    occlusion_tolerance_m: float = 0.1
    depth_radius_deg: float = 0.2
    depth_tolerance_m: float = 0.3
    depth_tolerance_rel: float = 0.08
    deskew: bool = True
    min_depth_m: float = 0.1
    max_depth_m: float = math.inf
    rectified: bool = False
    sampling: SamplingMethod = "exact"

    def __post_init__(self) -> None:
        s = self.SECTION
        _check_unit(s, "w_img", self.w_img)
        for name in ("use_detections", "deskew", "rectified"):
            _bool(s, name, getattr(self, name))
        _check_foreground(s, self)
        _choice(s, "occlusion", self.occlusion, OCCLUSION_MODES)
        _choice(s, "sampling", self.sampling, ("exact", "fast"))
        _int(s, "occlusion_radius_cells", self.occlusion_radius_cells, 0)
        for name in (
            "occlusion_tolerance_m",
            "depth_radius_deg",
            "depth_tolerance_m",
            "depth_tolerance_rel",
        ):
            _float(s, name, getattr(self, name))
        cell = _float(s, "occlusion_cell", self.occlusion_cell)
        grazing = _float(s, "occlusion_grazing_deg", self.occlusion_grazing_deg)
        if cell <= 0.0 or not 0.0 < grazing < 90.0:
            raise FusionConfigError(
                f"{s}.occlusion_cell must be > 0 and {s}.occlusion_grazing_deg in (0, 90), "
                f"got {cell} and {grazing}."
            )
        spacing = self.lidar_spacing_deg
        if spacing is not None:
            if not isinstance(spacing, list | tuple) or len(spacing) != 2:
                raise FusionConfigError(
                    f"{s}.lidar_spacing_deg must be [horizontal, vertical] degrees or null "
                    f"(measured), got {spacing!r}."
                )
            values = tuple(_float(s, "lidar_spacing_deg", v) for v in spacing)
            if min(values) <= 0:
                raise FusionConfigError(f"{s}.lidar_spacing_deg must be positive, got {spacing}.")
            object.__setattr__(self, "lidar_spacing_deg", values)
        lo = _float(s, "min_depth_m", self.min_depth_m)
        hi = _float(s, "max_depth_m", self.max_depth_m, allow_inf=True)
        if hi <= lo:
            raise FusionConfigError(
                f"{s}.max_depth_m ({hi}) must be larger than min_depth_m ({lo})."
            )

    @property
    def zbuffer(self) -> bool:
        """True when the scan's own depth buffer hides occluded points."""
        return self.occlusion in ("zbuffer", "both")

    @property
    def depth_check(self) -> bool:
        """True when the aligned depth image hides occluded points (RGB camera)."""
        return self.occlusion in ("depth", "both")


@dataclass(frozen=True, slots=True)
class ImageFusionConfig:
    """Per-frame fusion of the RGB segmentation with detections and time (Eq. 4-5).

    Attributes:
        temporal_smoothing: blend with the previous fused frame warped into this one (Eq. 4).
        alpha: per-class overrides of Eq. 4's ``alpha`` by class name (``{person: 0.9}``);
            the other classes take ``smoothing_alpha`` from the taxonomy (0.8 for dynamic
            classes, 0.3 for static ones).
        normalize: rescale the smoothed scores to sum to one per pixel (Eq. 4 with a
            per-class ``alpha`` does not preserve the sum; the label does not change).
        warp_tolerance_m, warp_tolerance_rel: a warped pixel is kept when its predicted
            depth in the previous frame matches the previous depth image within
            ``m + rel * depth``; otherwise it was hidden then (a disocclusion) or moved, and
            takes the current scores alone.
        warp_missing_depth: pixels without depth (sky, out of range) are warped as points
            at infinity (rotation only) where the previous frame had no depth either.
        max_gap_ns: frames further apart than this are not blended (the state resets).
        use_detections: fuse RGB and thermal detection boxes (Eq. 5).
        use_clustering, quantile, cluster_gap_m, cluster_gap_rel, cluster_min_points,
            cluster_rule: the depth foreground of each box, as in :class:`CloudFusionConfig`,
            on the aligned depth image.
        detection_label_smoothing: as in :class:`CloudFusionConfig`.
        cluster_samples: at most this many depth pixels per box go into the clustering.
        thermal_grid_stride: stride of the coarse RGB-to-thermal grid that finds the RGB
            region of each thermal box before the exact per-pixel mapping.
        min_depth_m: depths below this count as missing.
    """

    SECTION: ClassVar[str] = "fusion.image"
    temporal_smoothing: bool = True
    alpha: Mapping[str, float] = field(default_factory=dict)
    normalize: bool = True
    warp_tolerance_m: float = 0.2
    warp_tolerance_rel: float = 0.05
    warp_missing_depth: bool = True
    max_gap_ns: int = 500_000_000
    use_detections: bool = True
    use_clustering: bool = True
    quantile: float = 0.25
    cluster_gap_m: float = 0.5
    cluster_gap_rel: float = 0.05
    cluster_min_points: int = 20
    cluster_rule: ClusterRule = "nearest"
    detection_label_smoothing: float = 0.0
    cluster_samples: int = 4096
    thermal_grid_stride: int = 4
    min_depth_m: float = 0.1

    def __post_init__(self) -> None:
        s = self.SECTION
        for name in ("temporal_smoothing", "normalize", "warp_missing_depth", "use_detections"):
            _bool(s, name, getattr(self, name))
        if not isinstance(self.alpha, Mapping):
            raise FusionConfigError(
                f"{s}.alpha must map class names to weights, e.g. {{person: 0.9}}; "
                f"got {self.alpha!r}."
            )
        for name, value in self.alpha.items():
            if not isinstance(name, str):
                raise FusionConfigError(f"{s}.alpha keys must be class names, got {name!r}.")
            _check_unit(f"{s}.alpha", name, value, open_low=True)
        object.__setattr__(
            self, "alpha", MappingProxyType({k: float(v) for k, v in self.alpha.items()})
        )
        _float(s, "warp_tolerance_m", self.warp_tolerance_m)
        _float(s, "warp_tolerance_rel", self.warp_tolerance_rel)
        _int(s, "max_gap_ns", self.max_gap_ns, 1)
        _check_foreground(s, self)
        _int(s, "cluster_samples", self.cluster_samples, 16)
        _int(s, "thermal_grid_stride", self.thermal_grid_stride, 1)
        _float(s, "min_depth_m", self.min_depth_m)


@dataclass(frozen=True, slots=True)
class FusionConfig:
    """The ``fusion`` section: ``cloud`` and ``image``."""

    SECTION: ClassVar[str] = "fusion"
    cloud: CloudFusionConfig = field(default_factory=CloudFusionConfig)
    image: ImageFusionConfig = field(default_factory=ImageFusionConfig)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> FusionConfig:
        """Build from the YAML ``fusion`` mapping (missing keys take their defaults)."""
        parts = {"cloud": CloudFusionConfig, "image": ImageFusionConfig}
        return checks.build_sections(cls, data, "fusion", parts, error=FusionConfigError)

    def to_dict(self) -> dict[str, Any]:
        """A YAML/JSON-able mapping that ``from_dict`` reads back to an equal config."""
        out: dict[str, Any] = {}
        for name in ("cloud", "image"):
            section = getattr(self, name)
            values = {f.name: getattr(section, f.name) for f in fields(section)}
            if name == "image":
                values["alpha"] = dict(values["alpha"])
            elif values["lidar_spacing_deg"] is not None:
                values["lidar_spacing_deg"] = list(values["lidar_spacing_deg"])
            out[name] = values
        return out
