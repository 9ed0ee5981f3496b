"""What ``semfuse models list`` and ``semfuse models check`` print, as records.

Bundled models live in ``semfuse_cli/models/bundled/<set>/<role>/`` as the model file
(``model.onnx`` or ``model.tflite``), ``manifest.yaml`` and ``MODEL_CARD.md``, in two sets:
``real`` (trained on real sensor data, for a user's recordings) and ``sim`` (trained on
semfuse's simulator, for simulated flights). Configured models are the manifest or model
paths (or folders of them) the user's config names.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from semfuse_cli.errors import SemfuseError
from semfuse_cli.frames import Detections, ImageFrame, LidarScan
from semfuse_cli.models.labels import class_mapping
from semfuse_cli.models.manifest import ImageInputSpec, LidarInputSpec, ModelManifest, load_manifest
from semfuse_cli.models.model import LidarSegmentationModel, Model, load_model
from semfuse_cli.models.preprocess import prepare_image
from semfuse_cli.models.runtime import RuntimeConfig, TensorInfo
from semfuse_cli.models.sets import MODEL_SETS
from semfuse_cli.taxonomy import Taxonomy, load_taxonomy

#: Where bundled models are installed, one folder per model set.
BUNDLED_DIR = Path(__file__).resolve().parent / "bundled"


def bundled_manifest(role: str, model_set: str, bundled_dir: Path = BUNDLED_DIR) -> Path:
    """The manifest of the bundled ``role`` model of ``model_set`` (it may be missing)."""
    return bundled_dir / model_set / role / "manifest.yaml"


@dataclass(frozen=True, slots=True)
class ModelSummary:
    """One row of ``semfuse models list``.

    ``model_set`` is the bundled set (``real``, ``sim``), empty for configured models.
    ``classes`` are the fused class names the model can produce; ``own_classes`` the
    model's own class names, one per output class, and ``mapping`` each own class with the
    fused class it becomes (``unlabeled``: dropped). ``input_channels`` is the channel count
    (images) or the channel names (LiDAR). A model whose manifest does not
    load has ``problem`` set and empty fields.
    """

    name: str
    role: str
    source: Literal["bundled", "configured"]
    model_set: str
    manifest_path: Path
    onnx_path: Path | None
    input_width: int
    input_height: int
    input_channels: str
    classes: tuple[str, ...]
    decoder: str
    own_classes: tuple[str, ...] = ()
    mapping: tuple[tuple[str, str], ...] = ()
    license: str = ""
    attribution: str = ""
    problem: str | None = None


@dataclass(frozen=True, slots=True)
class LatencyStats:
    """Wall-clock latency of ``runs`` calls in milliseconds."""

    runs: int
    mean_ms: float
    median_ms: float
    min_ms: float
    max_ms: float

    @classmethod
    def of(cls, seconds: Iterable[float]) -> LatencyStats:
        ms = np.asarray(list(seconds), dtype=np.float64) * 1e3
        return cls(
            int(ms.size), float(ms.mean()), float(np.median(ms)), float(ms.min()), float(ms.max())
        )


@dataclass(frozen=True, slots=True)
class ModelCheckReport:
    """What ``semfuse models check`` found.

    Attributes:
        name, role: from the manifest.
        manifest_path, onnx_path: the files used.
        providers: the execution providers onnxruntime is using, in order.
        inputs: graph inputs as declared.
        outputs: graph outputs with the shapes and types of the dummy run.
        result: what ``predict`` returned on the dummy input, in words.
        inference: latency of the graph alone.
        end_to_end: latency of ``predict`` (pre-processing, graph, decoding, mapping).
    """

    name: str
    role: str
    manifest_path: Path
    onnx_path: Path
    providers: tuple[str, ...]
    inputs: tuple[TensorInfo, ...]
    outputs: tuple[TensorInfo, ...]
    result: str
    inference: LatencyStats
    end_to_end: LatencyStats

    def lines(self) -> list[str]:
        """The report as text lines, ready to print."""

        def tensors(items: tuple[TensorInfo, ...]) -> list[str]:
            return [f"  {t.name}: {list(t.shape)} {t.dtype}" for t in items]

        return [
            f"model: {self.name} ({self.role})",
            f"manifest: {self.manifest_path}",
            f"onnx: {self.onnx_path}",
            f"providers: {', '.join(self.providers)}",
            "inputs:",
            *tensors(self.inputs),
            "outputs:",
            *tensors(self.outputs),
            f"result: {self.result}",
            f"inference: {_latency(self.inference)}",
            f"end-to-end: {_latency(self.end_to_end)}",
        ]


def _latency(stats: LatencyStats) -> str:
    return f"{stats.median_ms:.2f} ms median, {stats.mean_ms:.2f} ms mean over {stats.runs} runs"


def bundled_alternatives(
    role: str, model_set: str, bundled_dir: Path = BUNDLED_DIR
) -> dict[str, Path]:
    """The set's bundled alternatives for ``role``, by name: the manifests of the folders
    ``bundled/<set>/<role>_<name>/``, by name."""
    prefix = f"{role}_"
    return {
        p.parent.name[len(prefix) :]: p
        for p in sorted((bundled_dir / model_set).glob(f"{prefix}*/manifest.yaml"))
        if p.is_file()
    }


def bundled_manifests(bundled_dir: Path = BUNDLED_DIR) -> list[Path]:
    """The ``manifest.yaml`` of every bundled model, by set and role, each role's default
    first, then its alternatives (none when the folder is absent)."""
    found = []
    for model_set in MODEL_SETS:
        for role in _ROLE_ORDER:
            found.append(bundled_manifest(role, model_set, bundled_dir))
            found.extend(bundled_alternatives(role, model_set, bundled_dir).values())
    return [p for p in found if p.is_file()]


_ROLE_ORDER = ("rgb_segmentation", "rgb_detection", "thermal_detection", "lidar_segmentation")


def manifests_in(path: Path) -> list[Path]:
    """The manifests a configured path stands for: the file itself (manifest or ``.onnx``),
    or for a folder its ``manifest.yaml``, ``*.manifest.yaml`` and ``*/manifest.yaml``."""
    if not path.is_dir():
        return [path]
    found = {
        *path.glob("manifest.yaml"),
        *path.glob("*.manifest.yaml"),
        *path.glob("*/manifest.yaml"),
    }
    return sorted(found)


def list_models(
    configured: Iterable[Path | str] = (),
    bundled_dir: Path = BUNDLED_DIR,
    taxonomy: Taxonomy | None = None,
) -> list[ModelSummary]:
    """Bundled models first, then configured ones; a broken manifest becomes a row with
    ``problem`` set rather than an exception, so one bad file does not hide the others."""
    taxonomy = taxonomy or load_taxonomy()
    rows = [
        _summary(p, "bundled", taxonomy, p.parent.parent.name)
        for p in bundled_manifests(bundled_dir)
    ]
    for entry in configured:
        rows.extend(_summary(p, "configured", taxonomy, "") for p in manifests_in(Path(entry)))
    return rows


def _summary(
    path: Path, source: Literal["bundled", "configured"], taxonomy: Taxonomy, model_set: str
) -> ModelSummary:
    try:
        manifest = load_manifest(path, taxonomy)
    except SemfuseError as err:
        return ModelSummary(
            name=path.parent.name if path.name == "manifest.yaml" else path.stem,
            role="?",
            source=source,
            model_set=model_set,
            manifest_path=path,
            onnx_path=None,
            input_width=0,
            input_height=0,
            input_channels="",
            classes=(),
            decoder="",
            problem=str(err),
        )
    mapping = class_mapping(manifest.labels, taxonomy)
    lut = mapping.lut_for(manifest.labels.num_classes or mapping.num_model_classes)
    own = own_class_names(manifest, taxonomy, int(lut.shape[0]))
    return ModelSummary(
        name=manifest.name,
        role=manifest.role,
        source=source,
        model_set=model_set,
        manifest_path=manifest.path,
        onnx_path=manifest.onnx_path,
        input_width=manifest.input.width,
        input_height=manifest.input.height,
        input_channels=_channels(manifest),
        classes=tuple(taxonomy.names[i] for i in mapping.fused_ids),
        decoder=manifest.decoder.name,
        own_classes=own,
        mapping=tuple(
            (name, taxonomy.name_of(int(fused))) for name, fused in zip(own, lut, strict=True)
        ),
        license=manifest.license,
        attribution=manifest.attribution,
    )


def own_class_names(manifest: ModelManifest, taxonomy: Taxonomy, count: int) -> tuple[str, ...]:
    """The model's own class names: the label map's source names, or where the manifest
    maps indices inline, the fused class each index was trained as (``class K`` for the
    indices it drops)."""
    if manifest.labels.source is not None:
        names = taxonomy.label_map(manifest.labels.source).names
        return tuple(names.get(k, f"class {k}") for k in range(count))
    table = manifest.labels.table or {}
    return tuple(
        table[k] if table.get(k, "unlabeled") != "unlabeled" else f"class {k}" for k in range(count)
    )


def _channels(manifest: ModelManifest) -> str:
    spec = manifest.input
    if isinstance(spec, LidarInputSpec):
        return ",".join(spec.channels)
    return "grey" if spec.channels == 1 else spec.color_order


def check_model(
    path: Path | str,
    runtime: RuntimeConfig | None = None,
    runs: int = 10,
    warmup: int = 2,
) -> ModelCheckReport:
    """Load a model (manifest or ``.onnx``), run a dummy input through it and time it.

    The dummy input is deterministic noise of the model's input size: an ``rgb8`` or
    ``mono8`` image, or an organized scan of ``height x width`` points on a sphere.

    Raises:
        ModelError: any problem loading or running the model (see :func:`load_model`).
    """
    model = load_model(path, runtime)
    frame = _dummy_input(model)
    tensor_outputs: dict[str, NDArray[Any]] = {}
    result: Any = None

    def end_to_end() -> None:
        nonlocal result
        result = _predict(model, frame)

    tensor = _input_tensor(model, frame)

    def inference() -> None:
        tensor_outputs.update(model.run(tensor))

    for _ in range(warmup):
        end_to_end()
    inference_times = _time(inference, runs)
    e2e_times = _time(end_to_end, runs)
    outputs = tuple(
        TensorInfo(
            name,
            tuple(int(d) for d in tensor_outputs[name].shape),
            f"tensor({tensor_outputs[name].dtype})",
        )
        for name in (o.name for o in model.session.outputs)
    )
    return ModelCheckReport(
        name=model.name,
        role=model.manifest.role,
        manifest_path=model.manifest.path,
        onnx_path=model.manifest.onnx_path,
        providers=model.session.providers,
        inputs=model.session.inputs,
        outputs=outputs,
        result=_describe(result),
        inference=LatencyStats.of(inference_times),
        end_to_end=LatencyStats.of(e2e_times),
    )


def _time(func: Any, runs: int) -> list[float]:
    times = []
    for _ in range(max(1, runs)):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return times


def _dummy_input(model: Model) -> ImageFrame | LidarScan:
    rng = np.random.default_rng(0)
    spec = model.manifest.input
    if isinstance(spec, ImageInputSpec):
        shape = (spec.height, spec.width, 3) if spec.channels == 3 else (spec.height, spec.width)
        pixels = rng.integers(0, 256, size=shape, dtype=np.uint8)
        encoding = "rgb8" if spec.channels == 3 else "mono8"
        return ImageFrame(0, "dummy", pixels, encoding, encoding)
    return dummy_scan(spec.height, spec.width, rng)


def dummy_scan(height: int, width: int, rng: np.random.Generator) -> LidarScan:
    """An organized ``height x width`` scan: ranges 2..30 m over +-45 degrees elevation."""
    elevation = np.linspace(np.pi / 4, -np.pi / 4, height)[:, None]
    azimuth = np.linspace(np.pi, -np.pi, width, endpoint=False)[None, :]
    rng_m = rng.uniform(2.0, 30.0, size=(height, width))
    xyz = (
        np.stack(
            [
                rng_m * np.cos(elevation) * np.cos(azimuth),
                rng_m * np.cos(elevation) * np.sin(azimuth),
                rng_m * np.sin(elevation) * np.ones_like(azimuth),
            ],
            axis=-1,
        )
        .reshape(-1, 3)
        .astype(np.float32)
    )
    n = height * width
    return LidarScan(
        stamp_ns=0,
        frame_id="dummy",
        xyz=xyz,
        intensity=rng.uniform(0, 1, n).astype(np.float32),
        valid=np.ones(n, dtype=bool),
        shape=(height, width),
    )


def _predict(model: Model, frame: ImageFrame | LidarScan) -> Any:
    if isinstance(model, LidarSegmentationModel):
        assert isinstance(frame, LidarScan)
        return model.predict(frame)
    assert isinstance(frame, ImageFrame)
    return model.predict(frame)


def _input_tensor(model: Model, frame: ImageFrame | LidarScan) -> NDArray[Any]:
    if isinstance(model, LidarSegmentationModel):
        assert isinstance(frame, LidarScan)
        return model.input_tensor(model.range_image(frame))
    assert isinstance(frame, ImageFrame)
    return prepare_image(frame, model.spec).tensor


def _describe(result: Any) -> str:
    if isinstance(result, Detections):
        return f"{len(result)} detections"
    array = np.asarray(result)
    return f"scores {list(array.shape)} {array.dtype}"
