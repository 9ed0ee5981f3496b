"""Model manifests: the YAML file beside an ``.onnx`` that says how to run and read it.

See ``docs/models.md`` ("Manifest reference") for every key. :func:`load_manifest` validates
the whole file up front, so a bad manifest fails when it is loaded, with the file and the
dotted key in the message, not half-way through a log.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

from semfuse_cli.io.mapping_files import FileWording, read_yaml_mapping
from semfuse_cli.models._input_specs import (
    LIDAR_CHANNELS,
    SEMANTICKITTI_MEAN,
    SEMANTICKITTI_STD,
    ImageInputSpec,
    LidarInputSpec,
    image_input,
    lidar_input,
)
from semfuse_cli.models._validate import Section
from semfuse_cli.models.errors import ManifestError
from semfuse_cli.taxonomy import Taxonomy, TaxonomyError, load_taxonomy

__all__ = [
    "LIDAR_CHANNELS",
    "MANIFEST_SUFFIXES",
    "MODEL_SUFFIXES",
    "ROLES",
    "RUNTIMES",
    "SEMANTICKITTI_MEAN",
    "SEMANTICKITTI_STD",
    "DecoderSpec",
    "ImageInputSpec",
    "LabelMapSpec",
    "LidarInputSpec",
    "ModelManifest",
    "PostprocessSpec",
    "Role",
    "Runtime",
    "find_manifest",
    "load_manifest",
    "manifest_path_for",
]

Role = Literal["image_segmentation", "detection", "lidar_segmentation"]
Runtime = Literal["onnxruntime", "litert"]
RUNTIMES: tuple[Runtime, ...] = ("onnxruntime", "litert")

#: Model file suffixes and the runtime each one defaults to.
MODEL_SUFFIXES: Mapping[str, Runtime] = MappingProxyType(
    {".onnx": "onnxruntime", ".tflite": "litert"}
)
ROLES: tuple[Role, ...] = ("image_segmentation", "detection", "lidar_segmentation")

MANIFEST_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True, slots=True)
class DecoderSpec:
    """The output decoder: a built-in name or ``package.module:function``, and its params."""

    name: str
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class PostprocessSpec:
    """Detection thresholds. ``class_score_thresholds`` is keyed by fused class name and
    overrides ``score_threshold`` for that class."""

    score_threshold: float = 0.5
    class_score_thresholds: Mapping[str, float] = field(default_factory=dict)
    nms_iou_threshold: float = 0.45
    max_detections: int = 100
    class_agnostic_nms: bool = False


@dataclass(frozen=True, slots=True)
class LabelMapSpec:
    """How the model's class indices map to fused classes: a taxonomy label map by name
    (``source``) or an inline ``table`` (model index -> fused class name). ``num_classes`` is
    the model's class count when given; inline indices not in the table map to unlabeled."""

    source: str | None
    table: Mapping[int, str] | None
    num_classes: int | None


@dataclass(frozen=True, slots=True)
class ModelManifest:
    """A parsed, validated manifest.

    Attributes:
        path: the manifest file.
        name: model name (``name`` key, default the folder name for ``manifest.yaml``,
            otherwise the file stem).
        role: ``image_segmentation``, ``detection`` or ``lidar_segmentation``.
        onnx_path: the model file, ``.onnx`` or ``.tflite`` (``model`` key, or ``onnx``,
            relative to the manifest).
        runtime: ``onnxruntime`` or ``litert`` (``runtime`` key; default by the file's suffix).
        outputs: graph tensors to read instead of the graph's own outputs (``outputs`` key;
            LiteRT only), e.g. the logits before a segmentation model's ``ArgMax``.
        reliability: LiDAR models only: how often the model's prediction of each fused
            class is right on real data (``reliability`` key: class name -> [0, 1], and
            ``default`` for the classes not listed); None trusts every prediction. See
            :mod:`semfuse_cli.models.reliability` for how it is applied.
        license, attribution: the weights' licence (an SPDX id) and who trained them on
            what (``license`` and ``attribution`` keys; shown by ``semfuse models list``).
        description: free text.
        input: the input spec of the role.
        decoder: output decoder.
        labels: label map into the fused taxonomy.
        postprocess: detection thresholds (defaults for the other roles).
    """

    path: Path
    name: str
    role: Role
    onnx_path: Path
    description: str
    input: ImageInputSpec | LidarInputSpec
    decoder: DecoderSpec
    labels: LabelMapSpec
    postprocess: PostprocessSpec
    runtime: Runtime = "onnxruntime"
    outputs: tuple[str, ...] = ()
    reliability: Mapping[str, float] | None = None
    license: str = ""
    attribution: str = ""

    @property
    def image_input(self) -> ImageInputSpec:
        """The input spec of an image model; ManifestError for a LiDAR model."""
        if not isinstance(self.input, ImageInputSpec):
            raise ManifestError(self.path, "input", f"'{self.name}' is not an image model.")
        return self.input

    @property
    def lidar_input(self) -> LidarInputSpec:
        """The input spec of a LiDAR model; ManifestError for an image model."""
        if not isinstance(self.input, LidarInputSpec):
            raise ManifestError(self.path, "input", f"'{self.name}' is not a LiDAR model.")
        return self.input


_DEFAULT_DECODER: Mapping[Role, str] = {
    "image_segmentation": "segmentation_logits",
    "detection": "yolov8",
    "lidar_segmentation": "segmentation_logits",
}


def find_manifest(onnx_path: Path) -> Path:
    """The manifest of an ``.onnx`` file: ``<stem>.manifest.yaml``, ``<stem>.yaml`` or
    ``manifest.yaml`` in the same folder, the first that exists.

    Raises:
        ManifestError: none of them exists.
    """
    folder, stem = onnx_path.parent, onnx_path.stem
    candidates = [
        folder / f"{stem}.manifest.yaml",
        folder / f"{stem}.yaml",
        folder / "manifest.yaml",
    ]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    tried = ", ".join(c.name for c in candidates)
    raise ManifestError(
        onnx_path,
        "",
        f"has no manifest beside it (looked for {tried} in {folder}). Write one "
        "(see docs/models.md, 'Manifest reference') or pass the manifest path instead.",
    )


def manifest_path_for(path: Path | str) -> Path:
    """The manifest for a manifest or ``.onnx`` path."""
    path = Path(path)
    if path.suffix.lower() in MODEL_SUFFIXES:
        return find_manifest(path)
    if path.suffix.lower() in MANIFEST_SUFFIXES:
        if not path.is_file():
            raise ManifestError(path, "", "does not exist.")
        return path
    raise ManifestError(
        path, "", "is neither a model (.onnx, .tflite) nor a .yaml manifest; pass one of those."
    )


#: What the manifest reader says of a file it cannot use (ManifestError names the file).
_MANIFEST_WORDING = FileWording(
    unreadable="cannot read the manifest: {err}.",
    not_mapping="must be a YAML mapping of keys (role, input, ...), got {kind}.",
    malformed="is not valid YAML {err}.",
    missing="cannot read the manifest: No such file or directory.",
)


def _error_in(path: Path) -> Callable[[str], ManifestError]:
    return lambda message: ManifestError(path, "", message)


def load_manifest(path: Path | str, taxonomy: Taxonomy | None = None) -> ModelManifest:
    """Read and validate a manifest (or the manifest of an ``.onnx`` path).

    Every key is checked: unknown keys, wrong types and out-of-range values, a missing
    ``.onnx`` file, and label maps naming a fused class or taxonomy map that does not exist.
    Checks that need the graph (input size, dtype) happen in :func:`load_model`.

    Raises:
        ManifestError: naming the file and the key.
    """
    path = manifest_path_for(path)
    taxonomy = taxonomy or load_taxonomy()
    top = Section(path, "", read_yaml_mapping(path, _error_in(path), _MANIFEST_WORDING))
    role: Role = top.string("role", choices=ROLES)  # type: ignore[assignment]
    name = top.optional_string("name") or _default_name(path)
    onnx_path = _onnx_path(top, path)
    runtime, outputs = _runtime(top, onnx_path)
    description = top.optional_string("description") or ""
    spec: ImageInputSpec | LidarInputSpec
    if role == "lidar_segmentation":
        spec = lidar_input(top.section("input"))
    else:
        spec = image_input(top.section("input"))
    decoder = _decoder(top, role)
    labels = _labels(top, taxonomy)
    postprocess = (
        _postprocess(top.section("postprocess"), taxonomy)
        if role == "detection"
        else PostprocessSpec()
    )
    reliability = _reliability(top, role, taxonomy)
    license_id = top.optional_string("license") or ""
    attribution = top.optional_string("attribution") or ""
    top.finish()
    return ModelManifest(
        path=path,
        name=name,
        role=role,
        onnx_path=onnx_path,
        description=description,
        input=spec,
        decoder=decoder,
        labels=labels,
        postprocess=postprocess,
        runtime=runtime,
        outputs=outputs,
        reliability=reliability,
        license=license_id,
        attribution=attribution,
    )


def _default_name(path: Path) -> str:
    if path.stem == "manifest":
        return path.parent.name
    return path.name.removesuffix(path.suffix).removesuffix(".manifest")


def _onnx_path(top: Section, path: Path) -> Path:
    key = "onnx" if top.has("onnx") else "model"
    if top.has("onnx") and top.has("model"):
        raise top.fail("model", "and 'onnx' both name the model file; keep one of them.")
    given = top.optional_string(key)
    if given is None:
        stem = path.name.removesuffix(path.suffix).removesuffix(".manifest")
        stem = "model" if stem == "manifest" else stem
        given = next(
            (f"{stem}{s}" for s in MODEL_SUFFIXES if (path.parent / f"{stem}{s}").is_file()),
            f"{stem}.onnx",
        )
    model_path = (path.parent / given).resolve()
    if not model_path.is_file():
        found = sorted(p.name for s in MODEL_SUFFIXES for p in path.parent.glob(f"*{s}")) or [
            "none"
        ]
        raise top.fail(
            key,
            f"names {model_path}, which does not exist. Model files beside the manifest: "
            f"{', '.join(found)}. Set 'model:' to the model file (relative to the manifest).",
        )
    return model_path


def _runtime(top: Section, model_path: Path) -> tuple[Runtime, tuple[str, ...]]:
    default = MODEL_SUFFIXES.get(model_path.suffix.lower(), "onnxruntime")
    runtime: Runtime = top.string("runtime", default, RUNTIMES)  # type: ignore[assignment]
    outputs = top.strings("outputs", ())
    if outputs and runtime != "litert":
        raise top.fail(
            "outputs",
            "selects intermediate tensors, which only the litert runtime reads; for an ONNX "
            "model, export the tensor as a graph output instead.",
        )
    return runtime, outputs


def _decoder(top: Section, role: Role) -> DecoderSpec:
    raw = top.raw("decoder", _DEFAULT_DECODER[role])
    if isinstance(raw, str):
        return DecoderSpec(name=raw)
    sec = Section(top.path, "decoder", raw)
    name = sec.string("name")
    params = sec.raw("params", {})
    if not isinstance(params, Mapping) or not all(isinstance(k, str) for k in params):
        raise sec.fail("params", f"must be a mapping of parameter names to values, got {params!r}.")
    sec.finish()
    return DecoderSpec(name=name, params=MappingProxyType(dict(params)))


def _labels(top: Section, taxonomy: Taxonomy) -> LabelMapSpec:
    raw = top.raw("label_map")
    num_classes = top.optional_integer("num_classes", minimum=1)
    if raw is None:
        raise top.fail(
            "label_map",
            "is required: the name of a taxonomy label map "
            f"({', '.join(taxonomy.label_map_names())}) or an inline table "
            "{model_index: fused_class_name}.",
        )
    if isinstance(raw, str):
        try:
            label_map = taxonomy.label_map(raw)
        except TaxonomyError as err:
            raise top.fail("label_map", str(err)) from err
        if num_classes is not None and num_classes > label_map.lut.shape[0]:
            raise top.fail(
                "num_classes",
                f"is {num_classes}, but label map '{raw}' covers only "
                f"{label_map.lut.shape[0]} source ids.",
            )
        return LabelMapSpec(source=raw, table=None, num_classes=num_classes)
    if not isinstance(raw, Mapping) or not raw:
        raise top.fail("label_map", f"must be a map name or a non-empty mapping, got {raw!r}.")
    known = (*taxonomy.names, taxonomy.unlabeled_name)
    table: dict[int, str] = {}
    for index, target in raw.items():
        key = f"label_map.{index}"
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise ManifestError(top.path, key, "model class indices must be integers >= 0.")
        if not isinstance(target, str) or target not in known:
            raise ManifestError(
                top.path,
                key,
                f"maps to {target!r}, which is not a fused class; the fused classes are "
                f"{', '.join(known)}.",
            )
        table[index] = target
    if num_classes is not None and num_classes <= max(table):
        raise top.fail("num_classes", f"is {num_classes}, but label_map uses index {max(table)}.")
    missing = sorted(set(range(num_classes or max(table) + 1)) - set(table))
    if missing:
        shown = ", ".join(str(i) for i in missing[:8]) + (", ..." if len(missing) > 8 else "")
        raise top.fail(
            "label_map",
            f"has no entry for model class(es) {shown}; map every class the model outputs "
            "(to unlabeled to drop one), so that none is dropped by accident.",
        )
    return LabelMapSpec(source=None, table=MappingProxyType(table), num_classes=num_classes)


def _reliability(top: Section, role: Role, taxonomy: Taxonomy) -> Mapping[str, float] | None:
    raw = top.raw("reliability")
    if raw is None:
        return None
    if role != "lidar_segmentation":
        raise top.fail("reliability", "is for LiDAR segmentation models only.")
    if not isinstance(raw, Mapping) or not raw:
        raise top.fail("reliability", "must map fused class names (and 'default') to [0, 1].")
    out: dict[str, float] = {}
    for name, value in raw.items():
        key = f"reliability.{name}"
        if name != "default" and name not in taxonomy.names:
            raise ManifestError(
                top.path,
                key,
                f"is not a fused class; the fused classes are {', '.join(taxonomy.names)} "
                "(and 'default' for every class not listed).",
            )
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
            raise ManifestError(top.path, key, f"must be a number in [0, 1], got {value!r}.")
        out[str(name)] = float(value)
    return MappingProxyType(out)


def _postprocess(sec: Section, taxonomy: Taxonomy) -> PostprocessSpec:
    per_class_raw = sec.raw("class_score_thresholds", {})
    if not isinstance(per_class_raw, Mapping):
        raise sec.fail("class_score_thresholds", "must map fused class names to thresholds.")
    per_class: dict[str, float] = {}
    for cls, value in per_class_raw.items():
        key = f"class_score_thresholds.{cls}"
        if cls not in taxonomy.names:
            raise ManifestError(
                sec.path,
                sec.key(key),
                f"is not a fused class; the fused classes are {', '.join(taxonomy.names)}.",
            )
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
            raise ManifestError(
                sec.path, sec.key(key), f"must be a number in [0, 1], got {value!r}."
            )
        per_class[str(cls)] = float(value)
    spec = PostprocessSpec(
        score_threshold=sec.number("score_threshold", 0.5, lo=0.0, hi=1.0),
        class_score_thresholds=MappingProxyType(per_class),
        nms_iou_threshold=sec.number("nms_iou_threshold", 0.45, lo=0.0, hi=1.0),
        max_detections=sec.integer("max_detections", 100, minimum=1),
        class_agnostic_nms=sec.boolean("class_agnostic_nms", False),
    )
    sec.finish()
    return spec
