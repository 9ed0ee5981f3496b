"""The run's perception models (paper Sec. III-B) and their per-frame outputs.

:func:`load_perception` resolves the four configured models (``bundled``, a path, or none)
and loads the ones the log's sensors can feed. :class:`Perception` runs them once per frame:
an RGB frame that the cloud path and the image path both use is segmented once (a small
cache keyed by the frame's topic role and stamp).

Example::

    perception = load_perception(cfg.models, taxonomy, available={"rgb", "thermal", "lidar"})
    perception.adapt(statistics_of_this_log)        # the paper's adapted normalization
    scores = perception.rgb_scores(frame)           # (H, W, C) float32, or None
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from collections.abc import Callable, Collection, Iterable, Mapping
from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import AbstractContextManager, ExitStack, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from semfuse_cli._arrays import F32, U8, Index
from semfuse_cli.frames import Detections, ImageFrame, LidarScan
from semfuse_cli.fusion._scores import plane_labels
from semfuse_cli.models import load_model
from semfuse_cli.models.catalog import bundled_alternatives, bundled_manifest
from semfuse_cli.models.lidar_input import ChannelStatistics, backprojection
from semfuse_cli.models.model import DetectionModel, LidarSegmentationModel, SegmentationModel
from semfuse_cli.models.tiling import TILE_THREADS
from semfuse_cli.pipeline.config import BUNDLED, ModelsConfig
from semfuse_cli.pipeline.errors import PipelineError
from semfuse_cli.pipeline.timing import StageTimer, helper_map
from semfuse_cli.taxonomy import Taxonomy

T = TypeVar("T")

#: Which sensor each model role needs.
ROLE_SENSOR = {
    "rgb_segmentation": "rgb",
    "rgb_detection": "rgb",
    "thermal_detection": "thermal",
    "lidar_segmentation": "lidar",
}
_ROLE_KIND = {
    "rgb_segmentation": SegmentationModel,
    "rgb_detection": DetectionModel,
    "thermal_detection": DetectionModel,
    "lidar_segmentation": LidarSegmentationModel,
}


def model_location(role: str, value: str, model_set: str) -> Path:
    """The manifest of a configured model: the bundled one of ``model_set`` for
    ``bundled``, the path, or else the set's bundled alternative of that name
    (``deeplab`` for the real set's ``rgb_segmentation_deeplab``)."""
    if value == BUNDLED:
        path = bundled_manifest(role, model_set)
        if not path.is_file():
            raise PipelineError(
                f"the bundled {role} model of the {model_set} set is not installed ({path} "
                f"is missing); reinstall semfuse, or set models.{role} to your own model's "
                "manifest (or null to run without it)."
            )
        return path
    path = Path(value).expanduser()
    if not path.exists():
        alternatives = bundled_alternatives(role, model_set)
        if "/" not in value and value in alternatives:
            return alternatives[value]
        raise PipelineError(
            f"models.{role}: {path} does not exist; give a model manifest (.yaml) or its "
            ".onnx file, 'bundled', the name of a bundled alternative (semfuse models "
            "list), or null."
        )
    return path


def _replaced_roles(config: ModelsConfig, loaded: Mapping[str, Any]) -> list[str]:
    """One line saying which roles run the user's models and which still run the bundled
    set, when the config replaces some roles but not all."""
    own = [r for r in loaded if config.path(r) != BUNDLED]
    bundled = [r for r in loaded if config.path(r) == BUNDLED]
    if not own or not bundled:
        return []
    return [
        f"models: {', '.join(f'{r} = {config.path(r)}' for r in own)}; "
        f"{', '.join(bundled)} still run the bundled {config.set} set "
        f"(set models.<role> to replace them, or null to turn one off)"
    ]


class _Entry:
    __slots__ = ("done", "error", "value")

    def __init__(self) -> None:
        self.done = threading.Event()
        self.value: Any = None
        self.error: BaseException | None = None


@dataclass(slots=True)
class _Cache:
    """The last few frames' model outputs, keyed by (what, camera frame, stamp); thread-safe.

    The cloud path and the image path run on their own threads and often need the same
    frame's segmentation: the first to ask computes it, the other waits for that result.
    """

    size: int = 6
    items: OrderedDict[tuple[str, str, int], _Entry] = field(default_factory=OrderedDict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def get(self, key: tuple[str, str, int], compute: Callable[[], T]) -> T:
        with self.lock:
            entry = self.items.get(key)
            owner = entry is None
            if entry is None:
                entry = self.items[key] = _Entry()
                kind = [k for k in self.items if k[:2] == key[:2]]
                if len(kind) > self.size:  # per model and camera: a few frames each
                    del self.items[kind[0]]
            else:
                self.items.move_to_end(key)
        if owner:
            try:
                entry.value = compute()
            except BaseException as err:
                entry.error = err
                raise
            finally:
                entry.done.set()
        else:
            entry.done.wait()
            if entry.error is not None:
                raise entry.error
        value: T = entry.value
        return value


@dataclass(slots=True)
class Perception:
    """The loaded models (None where not configured or not fed) and their outputs.

    Attributes:
        rgb_seg, rgb_det, thermal_det: image models.
        lidar_raw: the LiDAR model with its training normalization.
        lidar: the same model with the normalization adapted to this log (after
            :meth:`adapt`; until then the raw one).
        adaptation: the log's channel statistics used for ``lidar``, or None.
        names: the manifest path of each loaded role (for the run report).
        camera_timers: per camera frame id, a timer of that camera's model calls (set by a
            run with several cameras).
        pool: threads that run a scan's image models beside the LiDAR model
            (:meth:`prefetch`), or None: each runs when first asked for.
    """

    rgb_seg: SegmentationModel | None = None
    rgb_det: DetectionModel | None = None
    thermal_det: DetectionModel | None = None
    lidar_raw: LidarSegmentationModel | None = None
    lidar: LidarSegmentationModel | None = None
    adaptation: ChannelStatistics | None = None
    names: dict[str, str] = field(default_factory=dict)
    timer: StageTimer = field(default_factory=StageTimer)
    camera_timers: dict[str, StageTimer] = field(default_factory=dict)  # by camera frame
    pool: Executor | None = None
    _cache: _Cache = field(default_factory=_Cache)

    def run_in_parallel(self, threads: ExitStack) -> None:
        """Give the image models threads, closed with ``threads``: two for :meth:`prefetch`,
        :data:`~semfuse_cli.models.tiling.TILE_THREADS` that run a tiled model's tiles side
        by side (none without an image model)."""
        if self.rgb_seg is None and self.rgb_det is None and self.thermal_det is None:
            return
        self.pool = threads.enter_context(ThreadPoolExecutor(2, thread_name_prefix="models"))
        tiles = threads.enter_context(ThreadPoolExecutor(TILE_THREADS, thread_name_prefix="tiles"))
        for model in (self.rgb_seg, self.rgb_det, self.thermal_det):
            if model is not None:
                model.tile_map = functools.partial(helper_map, tiles)

    def prefetch(self, rgb: Iterable[ImageFrame], thermal: Iterable[ImageFrame]) -> None:
        """Start the image models of these frames on :attr:`pool`; the calls for them that
        follow take the results from the cache (or wait for them there). Their models then
        run side by side with the LiDAR model and each other, not one after the other on
        the cloud path's thread; an error is raised by the call that asks for the result."""
        if self.pool is None:
            return
        for frame in rgb:
            self.pool.submit(self.rgb_scores, frame)
            self.pool.submit(self.rgb_detections, frame)
        for frame in thermal:
            self.pool.submit(self.thermal_detections, frame)

    def adapt(self, stats: ChannelStatistics) -> None:
        """Normalize the LiDAR model's ``adapt_channels`` with the statistics of this log
        (paper Sec. IV-B; pass 1 collects them)."""
        if self.lidar_raw is not None:
            self.adaptation = stats
            self.lidar = self.lidar_raw.adapted(stats)

    def rgb_scores(self, frame: ImageFrame) -> F32 | None:
        """``(H, W, C)`` RGB segmentation of ``frame`` (cached), or None without a model."""
        model = self.rgb_seg
        if model is None:
            return None
        return self._cache.get(
            ("rgb_seg", frame.frame_id, frame.stamp_ns), lambda: self._seg(model, frame)
        )

    def rgb_detections(self, frame: ImageFrame) -> Detections | None:
        """RGB detections of ``frame`` (cached), or None without a model."""
        model = self.rgb_det
        if model is None:
            return None
        return self._cache.get(
            ("rgb_det", frame.frame_id, frame.stamp_ns),
            lambda: self._det(model, frame, "rgb_detection"),
        )

    def thermal_detections(self, frame: ImageFrame) -> Detections | None:
        """Thermal detections of ``frame`` (cached), or None without a model."""
        model = self.thermal_det
        if model is None:
            return None
        return self._cache.get(
            ("thermal_det", frame.frame_id, frame.stamp_ns),
            lambda: self._det(model, frame, "thermal_detection"),
        )

    def lidar_scores(
        self, scan: LidarScan, raw: bool = False, index: Index | None = None
    ) -> tuple[F32 | None, U8 | None]:
        """``(M, C)`` LiDAR segmentation of the points ``index`` (default: every point) with
        the adapted normalization, and with ``raw`` the ``(M,)`` labels with the training
        one (None without a model or adaptation).

        Both share one range image and one back-projection; only the network runs twice.
        The raw source keeps labels only, so its argmax is taken over the range image's
        pixels before the back-projection (the same labels as the argmax per point).
        """
        model, plain = self.lidar, self.lidar_raw
        if model is None or plain is None:
            return None, None
        with self.timer.stage("lidar_range_image"):
            image = model.range_image(scan)
            back = backprojection(image)
            if index is not None:
                back = back.subset(index)
        with self.timer.stage("lidar_segmentation"):
            scores = back.apply(model.predict_range_image(image))
        if not raw or model is plain:
            return scores, None
        with self.timer.stage("lidar_segmentation_raw"):
            planes = plain.predict_range_image_ranking(image)
            labels = plane_labels(planes).reshape(image.height, image.width)
            return scores, back.apply_labels(labels)

    def _seg(self, model: SegmentationModel, frame: ImageFrame) -> F32:
        with self.timer.stage("rgb_segmentation"), self._per_camera("rgb_segmentation", frame):
            return model.predict(frame)

    def _det(self, model: DetectionModel, frame: ImageFrame, name: str) -> Detections:
        with self.timer.stage(name), self._per_camera(name, frame):
            return model.predict(frame)

    def _per_camera(self, stage: str, frame: ImageFrame) -> AbstractContextManager[None]:
        """The stage timed per camera frame too (run.json's ``cameras``), where the run has
        several cameras."""
        timer = self.camera_timers.get(frame.frame_id)
        return timer.stage(stage) if timer is not None else nullcontext()


def load_perception(
    config: ModelsConfig,
    taxonomy: Taxonomy,
    available: Collection[str],
    timer: StageTimer | None = None,
) -> tuple[Perception, list[str]]:
    """Load the configured models whose sensor the log has.

    Args:
        config: the ``models`` section.
        taxonomy: the fused class set.
        available: the sensors the log has (``rgb``, ``thermal``, ``lidar``).
        timer: where the models' latencies go.

    Returns:
        The models, and one line per role that does not run (and why).

    Raises:
        PipelineError: a configured model is missing or has another role.
        ModelError: a model cannot be loaded (see :func:`semfuse_cli.models.load_model`).
    """
    loaded: dict[str, Any] = {}
    notes: list[str] = []
    names: dict[str, str] = {}
    for role, kind in _ROLE_KIND.items():
        value = config.path(role)
        sensor = ROLE_SENSOR[role]
        if value is None:
            notes.append(f"{role}: off in the config (models.{role}: null)")
            continue
        if sensor not in available:
            notes.append(f"{role}: not run, the log has no {sensor} topic")
            continue
        path = model_location(role, value, config.set)
        model = load_model(path, config.runtime, taxonomy)
        if not isinstance(model, kind):
            raise PipelineError(
                f"models.{role}: {path} is a {model.manifest.role} model; this slot needs "
                f"a {kind.__name__.replace('Model', '').lower()} model."
            )
        loaded[role] = model
        names[role] = str(model.manifest.path)
    notes.extend(_replaced_roles(config, loaded))
    lidar = loaded.get("lidar_segmentation")
    perception = Perception(
        rgb_seg=loaded.get("rgb_segmentation"),
        rgb_det=loaded.get("rgb_detection"),
        thermal_det=loaded.get("thermal_detection"),
        lidar_raw=lidar,
        lidar=lidar,
        names=names,
        timer=timer or StageTimer(),
    )
    return perception, notes
