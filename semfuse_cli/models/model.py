"""Loaded models: one class per role, each with ``predict`` on a typed frame.

``load_model`` reads the manifest, opens the ONNX session, checks the manifest against the
graph (input name, size, channels, dtype) and returns the model of the manifest's role:

* :class:`SegmentationModel` ``.predict(ImageFrame) -> (H, W, C) float32`` fused
  probabilities at the image's own resolution;
* :class:`DetectionModel` ``.predict(ImageFrame) -> Detections`` in image pixels and fused ids;
* :class:`LidarSegmentationModel` ``.predict(LidarScan) -> (N, C) float32`` for every point.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from semfuse_cli._arrays import F32, I64, Array
from semfuse_cli.frames import Detections, ImageFrame, LidarScan
from semfuse_cli.geometry.range_image import RangeImage, build_range_image
from semfuse_cli.models import decoding
from semfuse_cli.models._results import ResultCheck
from semfuse_cli.models._segmentation_decoders import class_first_scores, segmentation_logits
from semfuse_cli.models.errors import DecoderError, ManifestError, ModelError
from semfuse_cli.models.labels import ClassMapping, class_mapping
from semfuse_cli.models.lidar_input import (
    ChannelStatistics,
    ChannelStatisticsAccumulator,
    Normalization,
    backproject_scores,
    range_image_tensor,
)
from semfuse_cli.models.manifest import ImageInputSpec, LidarInputSpec, ModelManifest, load_manifest
from semfuse_cli.models.nms import nms
from semfuse_cli.models.preprocess import prepare_image
from semfuse_cli.models.registry import describe_failure, is_user_decoder, resolve_decoder
from semfuse_cli.models.reliability import Reliability
from semfuse_cli.models.runtime import OnnxSession, RuntimeConfig, Session, TensorInfo
from semfuse_cli.models.tiling import TILE_THREADS, TileBoxes, TileMap, tiled_boxes, tiled_scores
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

_LAYOUT_AXES = {"nchw": (1, 2, 3), "nhwc": (3, 1, 2)}  # axis of channels, height, width


class _Model:
    """What every role shares: manifest, session, class mapping and decoder."""

    def __init__(
        self,
        manifest: ModelManifest,
        session: Session,
        mapping: ClassMapping,
        decoder: decoding.Decoder,
        taxonomy: Taxonomy,
    ) -> None:
        self.manifest = manifest
        self.session = session
        self.class_mapping = mapping
        self.decoder = decoder
        self.taxonomy = taxonomy
        self.check = ResultCheck(manifest.path, manifest.decoder.name, mapping)
        # The built-in decoders normalize by construction: their probabilities skip the
        # full pass over them (see _results).
        self.user_decoder = is_user_decoder(manifest.decoder.name)
        self.input_info: TensorInfo = session.input(manifest.input.name)
        post = manifest.postprocess
        thresholds = [post.score_threshold, *post.class_score_thresholds.values()]
        self.context = decoding.DecodeContext(
            role=manifest.role,
            input_width=manifest.input.width,
            input_height=manifest.input.height,
            num_classes=mapping.num_model_classes,
            params=manifest.decoder.params,
            score_threshold=min(thresholds) if manifest.role == "detection" else 0.0,
            nms_iou_threshold=post.nms_iou_threshold,
            max_detections=post.max_detections,
            class_agnostic_nms=post.class_agnostic_nms,
            manifest_path=manifest.path,
        )
        # How ``resize: tile`` runs its tiles: one after the other, or an executor's ``map``
        # (a run's tile threads, see pipeline.perception).
        self.tile_map: TileMap = map

    @property
    def name(self) -> str:
        return self.manifest.name

    def run(self, tensor: NDArray[Any]) -> dict[str, NDArray[Any]]:
        """Run the graph on one input tensor; every output by name."""
        return self.session.run({self.input_info.name: tensor})

    def decode(self, outputs: Mapping[str, NDArray[Any]]) -> decoding.Decoded:
        """Apply the manifest's decoder, checking that its result fits the role."""
        try:
            result = self.decoder(outputs, self.context)
        except ModelError:
            raise
        except (Exception, SystemExit) as err:  # a user decoder may raise (or exit) anything
            raise DecoderError(
                f"{self.manifest.path}: decoder '{self.manifest.decoder.name}' failed on outputs "
                f"{ {k: tuple(v.shape) for k, v in outputs.items()} }: {describe_failure(err)}"
            ) from err
        wanted: tuple[type, ...] = (
            (decoding.BoxDetections,)
            if self.manifest.role == "detection"
            else (decoding.ClassProbabilities, decoding.ClassLabels)
        )
        if not isinstance(result, wanted):
            raise DecoderError(
                f"{self.manifest.path}: decoder '{self.manifest.decoder.name}' returned "
                f"{type(result).__name__}; a {self.manifest.role} decoder must return "
                f"{' or '.join(t.__name__ for t in wanted)} (see docs/models.md, 'User decoders')."
            )
        return result

    def _dense_scores(self, decoded: decoding.Decoded) -> tuple[F32, bool]:
        """Fused ``(h, w, C)`` scores of a dense decoder result, and whether it was labels."""
        if isinstance(decoded, decoding.ClassProbabilities):
            probs = self._probabilities(decoded)
            with self._named():
                return self.class_mapping.map_probabilities(probs), False
        if isinstance(decoded, decoding.ClassLabels):
            labels = self.check.labels(decoded.labels, decoded.confidence)
            with self._named():
                return self.class_mapping.map_labels(labels, decoded.confidence), True
        raise DecoderError(
            f"{self.manifest.path}: expected dense scores, got {type(decoded).__name__}."
        )

    @contextlib.contextmanager
    def _named(self) -> Iterator[None]:
        """The class mapping's errors (too many classes, non-finite scores), naming the
        manifest."""
        try:
            yield
        except DecoderError as err:
            raise DecoderError(f"{self.manifest.path}: {err}") from err

    def _probabilities(self, decoded: decoding.ClassProbabilities) -> F32:
        """The ``(K, h, w)`` probabilities, checked in full for a user decoder (a NaN
        from a built-in one is caught in the class mapping)."""
        probs = decoded.probabilities
        if self.user_decoder:
            return self.check.probabilities(probs)
        if probs.ndim != 3:
            raise DecoderError(
                f"{self.manifest.path}: decoder returned probabilities of shape {probs.shape}; "
                "expected (K, h, w)."
            )
        return probs


class SegmentationModel(_Model):
    """Image segmentation: ``predict(image) -> (H, W, C) float32`` fused probabilities."""

    @property
    def spec(self) -> ImageInputSpec:
        return self.manifest.image_input

    def predict(self, image: ImageFrame) -> F32:
        """Fused class probabilities at the image's resolution (resize/letterbox undone, or
        the tiles of ``resize: tile`` merged)."""
        if self.spec.resize == "tile":
            return tiled_scores(image, self.spec, self._predict_whole, self.tile_map)
        return self._predict_whole(image)

    def _predict_whole(self, image: ImageFrame) -> F32:
        prepared = prepare_image(image, self.spec)
        scores, from_labels = self._dense_scores(self.decode(self.run(prepared.tensor)))
        return prepared.geometry.scores_to_image(scores, nearest=from_labels)


class DetectionModel(_Model):
    """Object detection: ``predict(image) -> Detections`` in image pixels and fused ids."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        post = self.manifest.postprocess
        thresholds = np.full(self.taxonomy.num_classes, post.score_threshold, dtype=np.float32)
        for name, value in post.class_score_thresholds.items():
            thresholds[self.taxonomy.id_of(name)] = value
        self._thresholds = thresholds

    @property
    def spec(self) -> ImageInputSpec:
        return self.manifest.image_input

    def predict(self, image: ImageFrame) -> Detections:
        """Detections above the score thresholds, best first, at most ``max_detections``
        (resize/letterbox undone, or the tiles of ``resize: tile`` merged)."""
        if self.spec.resize == "tile":
            # One object in two tiles' overlap is found twice: the NMS merges the two.
            raw = tiled_boxes(image, self.spec, self._tile_boxes, self.tile_map)
            boxes, fused, scores = self._kept(*raw, suppress=True)
        else:
            prepared = prepare_image(image, self.spec)
            boxes, fused, scores = self._kept(
                *self._raw_boxes(prepared.tensor), suppress=self.user_decoder
            )
            boxes = prepared.geometry.boxes_to_image(boxes)
        nonempty = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        boxes, fused, scores = boxes[nonempty], fused[nonempty], scores[nonempty]
        order = np.argsort(-scores, kind="stable")[: self.manifest.postprocess.max_detections]
        return Detections(
            stamp_ns=image.stamp_ns,
            frame_id=image.frame_id,
            boxes=boxes[order].astype(np.float32),
            class_ids=fused[order].astype(np.int32),
            scores=np.clip(scores[order], 0.0, 1.0).astype(np.float32),
        )

    def _raw_boxes(self, tensor: NDArray[Any]) -> TileBoxes:
        """The decoder's checked boxes (input pixels), model class ids and scores."""
        decoded = self.decode(self.run(tensor))
        assert isinstance(decoded, decoding.BoxDetections)
        return self.check.detections(decoded)

    def _tile_boxes(self, tile: ImageFrame) -> TileBoxes:
        return self._raw_boxes(prepare_image(tile, self.spec).tensor)

    def _kept(
        self,
        boxes: F32,
        class_ids: I64,
        scores: F32,
        *,
        suppress: bool,
    ) -> tuple[F32, I64, F32]:
        """The boxes of mapped classes above their thresholds, with ``suppress`` after the
        manifest's NMS too; class ids fused."""
        fused = self.class_mapping.map_class_ids(class_ids)
        keep = fused != self.class_mapping.unlabeled_id
        keep[keep] = scores[keep] >= self._thresholds[fused[keep]]
        boxes, fused, scores = boxes[keep], fused[keep], scores[keep]
        if suppress:
            # A user decoder may return raw candidates: the manifest's NMS applies to them
            # as to the built-ins' (a no-op on candidates that were suppressed already).
            kept = nms(boxes, scores, fused, settings=self.manifest.postprocess)
            boxes, fused, scores = boxes[kept], fused[kept], scores[kept]
        return boxes, fused, scores


class LidarSegmentationModel(_Model):
    """Range-image LiDAR segmentation: ``predict(scan) -> (N, C) float32``."""

    def __init__(
        self, *args: Any, normalization: Normalization | None = None, **kwargs: Any
    ) -> None:
        super().__init__(*args, **kwargs)
        spec = self.spec
        self.normalization = normalization or Normalization(spec.channels, spec.mean, spec.std)
        prior = self.manifest.reliability
        self.reliability = None if prior is None else Reliability.of(prior, self.taxonomy)

    @property
    def spec(self) -> LidarInputSpec:
        return self.manifest.lidar_input

    def range_image(self, scan: LidarScan) -> RangeImage:
        """The scan as this model's ``height x width`` range image."""
        spec = self.spec
        return build_range_image(scan, spec.height, spec.width, spec.fov_up_deg, spec.fov_down_deg)

    def predict(self, scan: LidarScan) -> F32:
        """Fused class probabilities of every scan point, dropped ones included."""
        image = self.range_image(scan)
        return backproject_scores(self.predict_range_image(image), image)

    def predict_range_image(self, image: RangeImage) -> F32:
        """Fused ``(h, w, C)`` probabilities per range-image pixel."""
        scores, _ = self._dense_scores(self.decode(self.run(self.input_tensor(image))))
        self._check_size(scores.shape[0], scores.shape[1], image)
        return scores if self.reliability is None else self.reliability.pixels(scores)

    def predict_range_image_planes(self, image: RangeImage) -> F32:
        """The same probabilities as ``(C, h * w)`` class planes, pixels row by row (no
        transpose from the network's class-major output; for an argmax over classes)."""
        return self._planes(self.decode(self.run(self.input_tensor(image))), image)

    def _planes(self, decoded: decoding.Decoded, image: RangeImage) -> F32:
        if isinstance(decoded, decoding.ClassProbabilities) and decoded.probabilities.ndim == 3:
            probs = self._probabilities(decoded)
            _, h, w = probs.shape
            self._check_size(h, w, image)
            with self._named():
                planes = self.class_mapping.fused_planes(probs)
        else:
            scores, _ = self._dense_scores(decoded)
            self._check_size(scores.shape[0], scores.shape[1], image)
            planes = np.ascontiguousarray(scores.reshape(-1, scores.shape[2]).T)
        return planes if self.reliability is None else self.reliability.planes(planes)

    def predict_range_image_ranking(self, image: RangeImage) -> F32:
        """``(C, h * w)`` class planes whose argmax per pixel is the fused label.

        With the built-in soft-max decoder and a model whose classes are the fused ones
        (the bundled model) and no reliability prior, these are the logits themselves: the
        soft-max keeps their order, so the labels need neither it nor the renormalization.
        Otherwise, the probabilities of :meth:`predict_range_image_planes`.
        """
        outputs = self.run(self.input_tensor(image))
        if self.decoder is segmentation_logits and self.reliability is None:
            logits = class_first_scores(outputs, self.context)
            k, h, w = logits.shape
            if self.class_mapping.is_identity(k):
                self._check_size(h, w, image)
                return np.ascontiguousarray(logits).reshape(k, h * w)
        return self._planes(self.decode(outputs), image)

    def _check_size(self, h: int, w: int, image: RangeImage) -> None:
        if (h, w) != (image.height, image.width):
            raise DecoderError(
                f"{self.manifest.path}: the model's scores are {h} x {w}, but the range "
                f"image is {image.height} x {image.width}; LiDAR models must output one "
                "score vector per input pixel."
            )

    def input_tensor(self, image: RangeImage) -> Array:
        """The normalized network input of a range image, with its batch axis."""
        tensor = range_image_tensor(image, self.normalization)
        if self.spec.layout == "nhwc":
            tensor = np.moveaxis(tensor, 0, -1)
        return np.ascontiguousarray(tensor[None], dtype=np.dtype(self.spec.dtype))

    def statistics(self, scans: Iterable[LidarScan]) -> ChannelStatistics:
        """Channel statistics of ``scans`` as this model sees them (its range images)."""
        acc = ChannelStatisticsAccumulator(self.spec.channels)
        for scan in scans:
            acc.add(self.range_image(scan))
        return acc.result()

    def with_normalization(self, normalization: Normalization) -> LidarSegmentationModel:
        """The same model (sharing the session) with another normalization."""
        return LidarSegmentationModel(
            self.manifest,
            self.session,
            self.class_mapping,
            self.decoder,
            self.taxonomy,
            normalization=normalization,
        )

    def adapted(self, stats: ChannelStatistics) -> LidarSegmentationModel:
        """The paper's adaptation: the manifest's ``adapt_channels`` (z and intensity by
        default) normalized with ``stats`` of the log being processed, the rest unchanged."""
        return self.with_normalization(self.normalization.adapted(stats, self.spec.adapt_channels))


Model = SegmentationModel | DetectionModel | LidarSegmentationModel


def load_model(
    path: Path | str,
    runtime: RuntimeConfig | None = None,
    taxonomy: Taxonomy | None = None,
) -> Model:
    """Load a model from its manifest or its ``.onnx`` file (manifest found beside it).

    Raises:
        ManifestError: the manifest is invalid or does not fit the graph (the message
            names the file and the key).
        DecoderError: the decoder cannot be found or does not fit the role.
        ProviderError, InferenceError: onnxruntime cannot provide or load the model.
    """
    taxonomy = taxonomy or load_taxonomy()
    manifest = load_manifest(path, taxonomy)
    decoder = resolve_decoder(manifest.decoder.name, manifest.role, manifest.path)
    session = open_session(manifest, runtime)
    check_against_graph(manifest, session)
    mapping = class_mapping(manifest.labels, taxonomy)
    cls: type[_Model] = {
        "image_segmentation": SegmentationModel,
        "detection": DetectionModel,
        "lidar_segmentation": LidarSegmentationModel,
    }[manifest.role]
    model = cls(manifest, session, mapping, decoder, taxonomy)
    assert isinstance(model, SegmentationModel | DetectionModel | LidarSegmentationModel)
    return model


def open_session(manifest: ModelManifest, runtime: RuntimeConfig | None = None) -> Session:
    """The session of the manifest's runtime: onnxruntime, or LiteRT for ``.tflite`` files.

    Raises:
        LiteRtMissingError: a LiteRT model without LiteRT installed.
        ProviderError, InferenceError: the runtime cannot provide or load the model.
    """
    if manifest.runtime == "litert":
        from semfuse_cli.models._litert import LiteRtSession

        # A tiled model runs its tiles side by side (see models.tiling).
        tiled = manifest.role != "lidar_segmentation" and manifest.image_input.resize == "tile"
        copies = TILE_THREADS if tiled else 1
        return LiteRtSession(manifest.onnx_path, runtime, manifest.outputs, copies)
    return OnnxSession(manifest.onnx_path, runtime)


def check_against_graph(manifest: ModelManifest, session: Session) -> None:
    """Compare the manifest's input with the graph's: name, rank, size, channels, dtype.

    Dynamic graph dimensions accept any manifest value.

    Raises:
        ManifestError: naming the manifest key that disagrees with the graph.
    """
    spec = manifest.input
    names = [i.name for i in session.inputs]
    if spec.name is None and len(names) != 1:
        raise ManifestError(
            manifest.path,
            "input.name",
            f"is needed: {manifest.onnx_path.name} has {len(names)} inputs ({', '.join(names)}).",
        )
    if spec.name is not None and spec.name not in names:
        raise ManifestError(
            manifest.path,
            "input.name",
            f"is '{spec.name}', but {manifest.onnx_path.name} has inputs {', '.join(names)}.",
        )
    info = session.input(spec.name)
    if len(info.shape) != 4:
        raise ManifestError(
            manifest.path,
            "input",
            f"describes a 4-D {spec.layout} tensor, but graph input '{info.name}' has shape "
            f"{info.shape}.",
        )
    channels = spec.channels if isinstance(spec, ImageInputSpec) else len(spec.channels)
    axes = _LAYOUT_AXES[spec.layout]
    for key, axis, value in (
        ("channels", axes[0], channels),
        ("height", axes[1], spec.height),
        ("width", axes[2], spec.width),
    ):
        dim = info.shape[axis]
        if dim is not None and dim != value:
            raise ManifestError(
                manifest.path,
                f"input.{key}",
                f"is {value}, but graph input '{info.name}' has shape {info.shape} "
                f"({spec.layout}, so {key} = {dim}). Fix the manifest or the layout.",
            )
    graph_dtype = info.numpy_dtype
    if graph_dtype != np.dtype(spec.dtype):
        raise ManifestError(
            manifest.path,
            "input.dtype",
            f"is {spec.dtype}, but graph input '{info.name}' is {info.dtype}.",
        )
