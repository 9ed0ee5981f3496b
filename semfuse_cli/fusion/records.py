"""What goes into and comes out of the fusers (frozen dataclasses, shapes and dtypes noted).

Scores are ``float32`` probability vectors over the taxonomy's ``C`` classes: ``(N, C)`` per
point, ``(H, W, C)`` per pixel; labels are their ``argmax`` as ``uint8``. Arrays belong to
the record and must not be mutated.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntFlag

from semfuse_cli._arrays import F32, F64, U8, Bool, Index
from semfuse_cli.frames import Detections
from semfuse_cli.fusion._scores import image_entropy
from semfuse_cli.fusion.overlay import overlay_labels
from semfuse_cli.geometry import CameraModel
from semfuse_cli.taxonomy import Taxonomy


class Modality(IntFlag):
    """Bits of the per-point / per-pixel ``modalities`` mask: which inputs contributed."""

    LIDAR = 1
    RGB_SEG = 2
    RGB_DET = 4
    THERMAL_DET = 8
    TEMPORAL = 16  # image path: the warped previous fused frame (Eq. 4)


@dataclass(frozen=True, slots=True, eq=False)
class CameraObservation:
    """What one camera contributes to the fusion of one scan or frame.

    Attributes:
        stamp_ns: the image's capture time on the common clock (the projection target).
        scores: ``(H, W, C) float32`` segmentation probabilities at the camera's size, or None
            (the thermal camera only detects).
        detections: boxes in this camera's pixels, or None.
        depth: ``(H, W) float32`` aligned depth in metres (NaN or 0 where missing), or None;
            used by the cloud's ``depth`` occlusion test.
        camera: the camera model in effect at ``stamp_ns``, where the calibration changes
            during the log; None: the fuser's own model of that camera.
    """

    stamp_ns: int
    scores: F32 | None = None
    detections: Detections | None = None
    depth: F32 | None = None
    camera: CameraModel | None = None


@dataclass(frozen=True, slots=True, eq=False)
class ImageObservation:
    """One RGB frame's inputs to :class:`~semfuse_cli.fusion.image.ImageFuser`.

    Attributes:
        stamp_ns: the RGB capture time.
        scores: ``(H, W, C) float32`` RGB segmentation probabilities.
        depth: ``(H, W) float32`` depth aligned to the RGB image (metres, NaN/0 missing), or
            None (then neither smoothing nor thermal detections can be used).
        t_world_camera: ``(4, 4) float64`` pose of the RGB optical frame, or None (no
            smoothing).
        rgb_detections: boxes in RGB pixels, or None.
        thermal_detections: boxes in thermal pixels, or None.
        t_thermal_rgb: ``(4, 4) float64`` from the RGB optical frame at ``stamp_ns`` to the
            thermal optical frame at the thermal capture time (Eq. 1 between cameras), or
            None (thermal boxes are then skipped).
    """

    stamp_ns: int
    scores: F32
    depth: F32 | None = None
    t_world_camera: F64 | None = None
    rgb_detections: Detections | None = None
    thermal_detections: Detections | None = None
    t_thermal_rgb: F64 | None = None


@dataclass(frozen=True, slots=True, eq=False)
class CameraHits:
    """The points of a cloud one camera saw (indices into the cloud, ascending).

    Attributes:
        kind: ``rgb`` or ``thermal``.
        in_image: the points that project into the camera's image (geometric FoV).
        visible: those of them that passed the occlusion test.
    """

    kind: str
    in_image: Index
    visible: Index


@dataclass(frozen=True, slots=True, eq=False)
class FusedCloud:
    """One semantically labeled scan (paper Sec. III-C, Eq. 2-3).

    Attributes:
        scores: ``(N, C) float32`` fused class probabilities of every point.
        labels: ``(N,) uint8`` argmax class; the taxonomy's ``unlabeled_id`` for invalid
            returns.
        colors: ``(N, 3) uint8`` RGB colour of the label.
        in_fov: ``(N,) bool`` the point projects into a segmenting camera's image (before
            the occlusion test; the paper's "camera FoV").
        modalities: ``(N,) uint8`` :class:`Modality` bits (LIDAR, RGB_SEG, RGB_DET,
            THERMAL_DET) of the inputs that changed the point's scores.
        entropy: ``(N,) float32`` Shannon entropy of ``scores`` divided by ``log C``, in
            ``[0, 1]`` (0: certain, 1: uniform).
        stamp_ns: the scan stamp.
        frame_id: the scan's frame (the points are the scan's ``xyz``).
        cameras: per camera name, the points it saw (:class:`CameraHits`).
    """

    scores: F32
    labels: U8
    colors: U8
    in_fov: Bool
    modalities: U8
    entropy: F32
    stamp_ns: int = 0
    frame_id: str = ""
    cameras: Mapping[str, CameraHits] = field(default_factory=dict)

    @property
    def num_points(self) -> int:
        return int(self.scores.shape[0])


@dataclass(frozen=True, slots=True, eq=False)
class FusedImage:
    """One fused RGB segmentation (paper Sec. III-C, Eq. 4-5).

    Attributes:
        scores: ``(H, W, C) float32`` fused, smoothed class probabilities (contiguous
            from :class:`~semfuse_cli.fusion.image.ImageFuser`).
        labels: ``(H, W) uint8`` argmax class.
        modalities: ``(H, W) uint8`` :class:`Modality` bits (RGB_SEG, RGB_DET, THERMAL_DET,
            TEMPORAL).
        stamp_ns: the RGB stamp.
        input_labels: ``(H, W) uint8`` argmax of the input segmentation scores alone (before
            smoothing and detections), when the fuser was asked for them
            (``ImageFuser.fuse(..., input_labels=True)``; taken in the same pass over the
            pixels), else None.
        entropy: ``(H, W) float32`` normalized entropy of ``scores`` in ``[0, 1]`` (a
            property): computed on first access and kept (a pass over every score), so a run
            that never reads it (``semfuse process`` does not) does not pay for it.
    """

    scores: F32
    labels: U8
    modalities: U8
    stamp_ns: int = 0
    input_labels: U8 | None = None
    _entropy: F32 | None = field(default=None, repr=False)

    @property
    def entropy(self) -> F32:
        """``(H, W) float32`` normalized entropy of ``scores`` (computed once, on demand)."""
        value = self._entropy
        if value is None:
            # A frozen record's cache: the value depends only on the (immutable) scores.
            value = image_entropy(self.scores)
            object.__setattr__(self, "_entropy", value)
        return value

    @property
    def height(self) -> int:
        return int(self.labels.shape[0])

    @property
    def width(self) -> int:
        return int(self.labels.shape[1])

    def colors(self, taxonomy: Taxonomy) -> U8:
        """``(H, W, 3) uint8`` class colours of the labels."""
        return taxonomy.colorize(self.labels)

    def overlay(self, rgb: U8, taxonomy: Taxonomy, opacity: float = 0.5) -> U8:
        """``(H, W, 3) uint8``: the class colours blended over the RGB image.

        ``rgb`` is ``(H, W, 3) uint8`` (``ImageFrame.pixels`` of an ``rgb8`` frame) or a
        ``(H, W) uint8`` grey image.
        """
        return overlay_labels(rgb, self.labels, taxonomy, opacity)
