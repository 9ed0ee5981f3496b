"""The configuration of ``semfuse process``: one validated object per stage, from YAML.

Every section is optional; a missing key takes its default. ``ProcessConfig.to_dict()`` is
what a run writes to ``config.yaml`` and what ``semfuse process --dump-config`` prints, and
``from_dict`` reads it back to an equal config, so a run can be repeated exactly::

    cfg = load_process_config("my.yaml")          # or ProcessConfig() for the defaults
    cfg.models.rgb_segmentation                   # "bundled", a manifest path, or None
    cfg.output.image_rate_hz                      # 10.0
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import yaml

from semfuse_cli.config_checks import (
    build_section,
    check_bool,
    check_int_range,
    check_mapping,
    check_members,
)
from semfuse_cli.errors import ConfigError
from semfuse_cli.fusion.config import FusionConfig
from semfuse_cli.geometry.config import GeometryConfig
from semfuse_cli.io.strict_yaml import describe_yaml_error, load_yaml
from semfuse_cli.mapping.config import MapConfig
from semfuse_cli.models.runtime import RuntimeConfig
from semfuse_cli.models.sets import DEFAULT_MODEL_SET, MODEL_SETS
from semfuse_cli.pipeline.resolution import ResolutionConfig
from semfuse_cli.pipeline.topics import NONE, TopicConfig, parse_topic_flags
from semfuse_cli.sync.config import SyncConfig

#: The label sources a run can keep per point (``evaluate`` compares them, Table II).
SOURCES: tuple[str, ...] = ("lidar_raw", "lidar", "image", "fused")
#: LiDAR point fields the labeled clouds can keep (``output.cloud_fields``).
CLOUD_FIELDS: tuple[str, ...] = ("time", "ring", "intensity")
#: Model roles of a run, in the order they are listed.
MODEL_ROLES: tuple[str, ...] = (
    "rgb_segmentation",
    "rgb_detection",
    "thermal_detection",
    "lidar_segmentation",
)
BUNDLED = "bundled"
X264_PRESETS = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
)


@dataclass(frozen=True, slots=True)
class ModelsConfig:
    """The ``models`` section.

    Attributes:
        set: the bundled model set that ``bundled`` stands for: ``real`` (trained on real
            sensor data; the default, for a user's recordings) or ``sim`` (trained on
            semfuse's simulator, for simulated flights).
        rgb_segmentation, rgb_detection, thermal_detection, lidar_segmentation: ``bundled``
            (the set's model), a path to a manifest or model file (``.onnx``, ``.tflite``),
            or ``null`` to run without that model.
        runtime: onnxruntime settings shared by every model (providers, threads). One
            thread per model by default: the pipeline runs its stages on threads of their
            own, and onnxruntime's spinning worker threads on top of them cost a third more
            CPU for a slower run on 2 cores (measured on a 3 s full-rate flight).
        adaptation_scans: how many scans, spread evenly over the processed window, give the
            log's own z and intensity statistics (the paper's adapted normalization); 0
            turns the adaptation off (``lidar`` then equals ``lidar_raw``).
        image_rate_hz: at most this many frames per second of each camera through the
            image models (null: every frame the paths take); a scan whose frame is not
            taken is fused with that camera's last taken frame
            (:mod:`semfuse_cli.pipeline.frame_gate`).
        hold_frames: with ``image_rate_hz``, fuse such a scan with the camera's last taken
            frame while it is at most two budget periods old (false: without that camera).
    """

    SECTION: ClassVar[str] = "models"
    set: str = DEFAULT_MODEL_SET
    rgb_segmentation: str | None = BUNDLED
    rgb_detection: str | None = BUNDLED
    thermal_detection: str | None = BUNDLED
    lidar_segmentation: str | None = BUNDLED
    runtime: RuntimeConfig = field(default_factory=lambda: RuntimeConfig(intra_op_num_threads=1))
    adaptation_scans: int = 20
    image_rate_hz: float | None = None
    hold_frames: bool = True

    def __post_init__(self) -> None:
        rate = self.image_rate_hz
        if rate is not None and (
            isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 < rate <= 1000
        ):
            raise ConfigError(
                f"models.image_rate_hz must be a number of frames per second in (0, 1000], "
                f"or null for every frame; got {rate!r}."
            )
        check_bool("models", "hold_frames", self.hold_frames)
        if self.set not in MODEL_SETS:
            raise ConfigError(
                f"models.set is {self.set!r}; use one of {', '.join(MODEL_SETS)} "
                "(real: trained on real sensors, sim: on semfuse's simulator)."
            )
        for role in MODEL_ROLES:
            value = getattr(self, role)
            if value is not None and not (isinstance(value, str) and value):
                raise ConfigError(
                    f"models.{role} must be 'bundled', a path to a model manifest or .onnx "
                    f"file, or null to run without it; got {value!r}."
                )
        if not isinstance(self.runtime, RuntimeConfig):
            raise ConfigError("models.runtime must be a mapping of onnxruntime settings.")
        check_int_range("models.adaptation_scans", self.adaptation_scans, 0)

    def with_set(self, model_set: str) -> ModelsConfig:
        """A copy whose ``bundled`` models come from ``model_set`` (validated)."""
        return dataclasses.replace(self, set=model_set)

    def path(self, role: str) -> str | None:
        """The configured model of ``role`` (``bundled``, a path, or None)."""
        value: str | None = getattr(self, role)
        return value


@dataclass(frozen=True, slots=True)
class OutputConfig:
    """The ``output`` section: which products a run writes.

    Attributes:
        clouds: one labeled PLY per scan in ``clouds/``.
        cloud_scores: the full per-class fused scores as ``score_<class>`` properties.
        keep_clouds_cached: leave the written clouds in the OS page cache. Off (default),
            each PLY's pages are released a few files after it is written (written back
            first: nothing is lost), so a long run's gigabytes of clouds do not fill the
            page cache; ``evaluate`` then reads them from disk.
        videos: the MP4 videos in ``videos/`` (fused mask, RGB segmentation, RGB and
            thermal detections).
        map: the semantic voxel map in ``map/`` (PLY and npz, both horizons).
        image_follows_scans: the image path (fused masks and videos) takes the RGB frame
            nearest to each LiDAR scan, the one the cloud path fuses too, so the image
            models run once per scan: the LiDAR rate, as the paper's system (9-10 Hz,
            Table III). Off, or in a log without LiDAR, ``image_rate_hz`` decides.
        image_rate_hz: otherwise the image path takes RGB frames at most this often; ``0``
            takes every frame.
        video_crf: H.264 quality (x264 CRF, 0 lossless .. 51; 23 default).
        video_preset: x264 speed preset; ``ultrafast`` keeps encoding cheap (larger files),
            ``medium`` gives smaller files for a few times the CPU.
        overlay_opacity: how strongly class colours cover the image in the overlays.
        cloud_fields: LiDAR point fields the labeled clouds keep, from :data:`CLOUD_FIELDS`:
            ``time`` (int ns after the scan stamp), ``ring`` (ushort beam index),
            ``intensity`` (float); a field the LiDAR does not publish is left out.
        mcap: write ``semantic.mcap`` (Foxglove) while the run goes (``--mcap``).
        mcap_map_interval_s: seconds of log time between two maps in ``semantic.mcap``
            (the final map is always written); 0 writes the final map only.
        mcap_scores: the per-class scores in ``semantic.mcap``'s clouds too.
    """

    SECTION: ClassVar[str] = "output"
    clouds: bool = True
    cloud_scores: bool = True
    keep_clouds_cached: bool = False
    videos: bool = True
    map: bool = True
    image_follows_scans: bool = True
    image_rate_hz: float = 10.0
    video_crf: int = 23
    video_preset: str = "ultrafast"
    overlay_opacity: float = 0.5
    cloud_fields: tuple[str, ...] = ()
    mcap: bool = False
    mcap_map_interval_s: float = 5.0
    mcap_scores: bool = False

    def __post_init__(self) -> None:
        flags = ("clouds", "cloud_scores", "keep_clouds_cached", "videos", "map")
        for name in (*flags, "image_follows_scans", "mcap", "mcap_scores"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"output.{name} must be true or false.")
        rate = self.image_rate_hz
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not rate >= 0:
            raise ConfigError(
                f"output.image_rate_hz must be a number >= 0 (0: every frame), got {rate!r}."
            )
        check_int_range("output.video_crf", self.video_crf, 0, 51)
        if self.video_preset not in X264_PRESETS:
            raise ConfigError(
                f"output.video_preset must be one of {', '.join(X264_PRESETS)}, "
                f"got {self.video_preset!r}."
            )
        op = self.overlay_opacity
        if isinstance(op, bool) or not isinstance(op, int | float) or not 0.0 <= op <= 1.0:
            raise ConfigError(f"output.overlay_opacity must lie in [0, 1], got {op!r}.")
        every = self.mcap_map_interval_s
        if isinstance(every, bool) or not isinstance(every, int | float) or not every >= 0:
            raise ConfigError(
                f"output.mcap_map_interval_s must be a number >= 0 (0: the final map only), "
                f"got {every!r}."
            )
        object.__setattr__(self, "cloud_fields", _cloud_fields(self.cloud_fields))


@dataclass(frozen=True, slots=True)
class ProcessConfig:
    """Everything ``semfuse process`` can be told, one section per stage.

    Attributes:
        topics: which topic feeds which sensor (null: chosen automatically).
        sources: the per-point label sources to keep (see :data:`SOURCES`); ``fused`` is
            always kept.
        models: the four models and the runtime.
        geometry: trajectory interpolation and TF (extrinsic overrides).
        sync: tolerances, clock offsets and missing-frame policies.
        fusion: cloud (Eq. 2-3) and image (Eq. 4-5) fusion.
        mapping: the voxel map (paper Eq. 6-13).
        output: which products to write.
        resolution: the working size of the camera frames (see ``pipeline/resolution.py``).
    """

    topics: TopicConfig = field(default_factory=TopicConfig)
    sources: tuple[str, ...] = SOURCES
    models: ModelsConfig = field(default_factory=ModelsConfig)
    geometry: GeometryConfig = field(default_factory=GeometryConfig)
    sync: SyncConfig = field(default_factory=SyncConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    mapping: MapConfig = field(default_factory=MapConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    resolution: ResolutionConfig = field(default_factory=ResolutionConfig)

    def __post_init__(self) -> None:
        object.__setattr__(self, "sources", parse_sources(self.sources))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> ProcessConfig:
        """Build from a parsed YAML mapping; unknown keys are errors that name the key."""
        if data is None:
            return cls()
        if not isinstance(data, Mapping):
            raise ConfigError(
                f"the config must be a mapping of sections, got {type(data).__name__}."
            )
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ConfigError(
                f"{unknown[0]} is not a known config section; the sections are: "
                f"{', '.join(allowed)} (`semfuse process --dump-config` prints them all)."
            )
        kwargs: dict[str, Any] = {
            "topics": build_section(TopicConfig, data.get("topics"), "topics"),
            "models": _models(data.get("models")),
            "geometry": _geometry(data.get("geometry")),
            "sync": SyncConfig.from_dict(data.get("sync")),
            "fusion": FusionConfig.from_dict(data.get("fusion")),
            "mapping": _mapping(data.get("mapping")),
            "output": build_section(OutputConfig, data.get("output"), "output"),
            "resolution": build_section(ResolutionConfig, data.get("resolution"), "resolution"),
        }
        if "sources" in data:
            kwargs["sources"] = data["sources"]
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        """A YAML-able mapping that :meth:`from_dict` reads back to an equal config."""
        models = _plain(self.models)
        models["runtime"] = _plain(self.models.runtime)
        models["runtime"]["provider_options"] = {
            k: dict(v) for k, v in self.models.runtime.provider_options.items()
        }
        mapping = _plain(self.mapping)
        mapping["dynamic_classes"] = list(self.mapping.dynamic_classes)
        return {
            "topics": _plain(self.topics),
            "sources": list(self.sources),
            "models": models,
            "geometry": {k: v for k, v in self.geometry.to_dict().items() if k in _GEOMETRY},
            "sync": self.sync.to_dict(),
            "fusion": self.fusion.to_dict(),
            "mapping": mapping,
            "output": _plain(self.output),
            "resolution": _plain(self.resolution),
        }

    def with_overrides(self, **changes: Any) -> ProcessConfig:
        """A copy with top-level fields replaced (``sources=...``)."""
        return dataclasses.replace(self, **changes)


def parse_sources(value: object) -> tuple[str, ...]:
    """Validate a sources list (YAML list or comma-separated string); ``fused`` is added."""
    if isinstance(value, str):
        items = [s.strip() for s in value.split(",") if s.strip()]
    elif isinstance(value, list | tuple):
        items = [str(s).strip() for s in value]
    else:
        raise ConfigError(
            f"sources must be a list of {', '.join(SOURCES)}, got {type(value).__name__}."
        )
    check_members("sources", items, SOURCES, "a label source")
    wanted = set(items) | {"fused"}
    return tuple(s for s in SOURCES if s in wanted)


def _cloud_fields(value: object) -> tuple[str, ...]:
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise ConfigError(
            f"output.cloud_fields must be a list of {', '.join(CLOUD_FIELDS)}, got {value!r}."
        )
    check_members("output.cloud_fields", value, CLOUD_FIELDS, "a LiDAR field the clouds can keep")
    return tuple(dict.fromkeys(value))


def load_process_config(path: str | Path | None) -> ProcessConfig:
    """Read a YAML config file (None: the defaults)."""
    if path is None:
        return ProcessConfig()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"cannot read the config file {p}: {err.strerror or err}.") from err
    try:
        data = load_yaml(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"{p} is not valid YAML {describe_yaml_error(err)}.") from err
    try:
        return ProcessConfig.from_dict(data)
    except ConfigError as err:
        raise ConfigError(f"{p}: {err}") from err


def apply_settings(config: ProcessConfig, items: Iterable[str]) -> ProcessConfig:
    """``config`` with ``--set KEY=VALUE`` overrides: ``KEY`` is a dotted config key
    (``fusion.cloud.w_img``), ``VALUE`` is YAML (``0.5``, ``none``, ``[cuda, cpu]``,
    ``{person: 0.9}``).

    Raises:
        ConfigError: no ``=``, an unknown key (the error lists the section's keys), a
            value that is not YAML or not valid for the key.
    """
    items = list(items)
    if not items:
        return config
    data = config.to_dict()
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(
                f"--set takes KEY=VALUE (e.g. --set fusion.cloud.w_img=0.5), got {item!r}."
            )
        try:
            value = load_yaml(text) if text.strip() else None
        except yaml.YAMLError as err:
            raise ConfigError(
                f"--set {key}: the value is not valid YAML {describe_yaml_error(err)}."
            ) from err
        _set_key(data, key, value)
    try:
        return ProcessConfig.from_dict(data)
    except ConfigError as err:
        raise ConfigError(f"--set: {err}") from err


def apply_topic_flags(
    config: ProcessConfig, topics: Iterable[str], off: Iterable[str] = ()
) -> ProcessConfig:
    """``config`` with ``--topic ROLE=TOPIC`` and ``--no-ROLE`` applied (they win over the
    config file and ``--set``).

    Raises:
        ConfigError: a malformed ``--topic``, or one that names a role a ``--no-`` flag
            turns off.
    """
    named = parse_topic_flags(topics)
    changes: dict[str, Any] = dict(named)
    for role in off:
        if named.get(role, NONE) != NONE:
            raise ConfigError(
                f"--topic {role}={named[role]} and --no-{role} contradict each other; "
                "give one of them."
            )
        changes[role] = NONE
    if not changes:
        return config
    return config.with_overrides(topics=dataclasses.replace(config.topics, **changes))


def _set_key(data: dict[str, Any], key: str, value: Any) -> None:
    node: Any = data
    parts = key.split(".")
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth]) or "the config"
        if not isinstance(node, dict) or part not in node:
            known = ", ".join(sorted(node)) if isinstance(node, dict) else "no keys"
            raise ConfigError(
                f"--set {key}: {part!r} is not a key of {where} (it has: {known}; "
                "`semfuse process --dump-config` prints them all)."
            )
        if depth == len(parts) - 1:
            node[part] = value
        else:
            node = node[part]


def dump_config(config: ProcessConfig) -> str:
    """The config as YAML text (what ``config.yaml`` holds)."""
    text: str = yaml.safe_dump(config.to_dict(), sort_keys=False, default_flow_style=None)
    return text


def _models(data: Any) -> ModelsConfig:
    if data is None:
        return ModelsConfig()
    values = dict(check_mapping(data, "models"))
    runtime = values.pop("runtime", None)
    built = build_section(ModelsConfig, values, "models")
    if runtime is not None:
        given = check_mapping(runtime, "models.runtime")
        rt = {"intra_op_num_threads": ModelsConfig().runtime.intra_op_num_threads, **given}
        if "providers" in rt:
            rt["providers"] = tuple(rt["providers"])
        built = dataclasses.replace(
            built, runtime=build_section(RuntimeConfig, rt, "models.runtime")
        )
    return built


#: The geometry sections `process` uses; projection comes from ``fusion.cloud`` and the
#: range-image layout from the LiDAR model's manifest.
_GEOMETRY = ("trajectory", "tf")


def _geometry(data: Any) -> GeometryConfig:
    if data is not None:
        extra = sorted(set(check_mapping(data, "geometry")) - set(_GEOMETRY))
        if extra and extra[0] in ("projection", "range_image"):
            where = "fusion.cloud" if extra[0] == "projection" else "the LiDAR model's manifest"
            raise ConfigError(
                f"geometry.{extra[0]} is not used by `semfuse process`; set these in {where}."
            )
    return GeometryConfig.from_dict(data)


def _mapping(data: Any) -> MapConfig:
    values = dict(check_mapping(data, "mapping")) if data is not None else {}
    if "dynamic_classes" in values:
        values["dynamic_classes"] = tuple(values["dynamic_classes"])
    return build_section(MapConfig, values, "mapping")


def _plain(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out
