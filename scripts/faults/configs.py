"""Bad configs for ``semfuse process --config`` and ``semfuse simulate --config``: YAML that
does not parse, duplicate and unknown keys, wrong types, values out of range, class names
the taxonomy lacks, models and topics that do not exist."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from faults import commands
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, OK, Case, Plan, step

_BAD_YAML: dict[str, bytes] = {
    "unclosed-bracket": b"models: [rgb_segmentation\n",
    "tab-indent": b"mapping:\n\tvoxel_size: 0.5\n",
    "mapping-in-scalar": b"mapping: voxel_size: 0.5\n",
    "random-bytes": bytes(range(256)) * 8,
    "not-utf8": b"mapping:\n  voxel_size: 0.5 # \xff\xfe\xfa\n",
    "top-level-list": b"- mapping\n- output\n",
    "top-level-scalar": b"just some text\n",
    "python-tag": b"mapping: !!python/object/apply:os.system ['echo hacked']\n",
    "billion-laughs": (
        b'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
        + b"".join(
            f"{x}: &{x} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n".encode()
            for p, x in zip("abcdefgh", "bcdefghi", strict=True)
        )
        + b"mapping: *i\n"
    ),
}

_DUPLICATES: dict[str, str] = {
    "duplicate-section": "mapping:\n  voxel_size: 0.5\nmapping:\n  voxel_size: 0.1\n",
    "duplicate-key": "mapping:\n  voxel_size: 0.5\n  voxel_size: 0.1\n",
    "duplicate-model": "models:\n  rgb_segmentation: bundled\n  rgb_segmentation: null\n",
}

_UNKNOWN: dict[str, str] = {
    "unknown-section": "mappping:\n  voxel_size: 0.5\n",
    "unknown-key": "mapping:\n  voxelsize: 0.5\n",
    "unknown-nested-key": "sync:\n  rgb:\n    tolerance: 5\n",
    "unknown-output-key": "output:\n  vidoes: false\n",
    "unknown-model-role": "models:\n  depth_segmentation: bundled\n",
}

_WRONG_TYPES: dict[str, str] = {
    "voxel-size-text": "mapping:\n  voxel_size: big\n",
    "voxel-size-list": "mapping:\n  voxel_size: [0.25]\n",
    "videos-text": "output:\n  videos: yes please\n",
    "tolerance-float": "sync:\n  rgb:\n    tolerance_ns: 1.5e7\n",
    "adaptation-scans-text": "models:\n  adaptation_scans: ten\n",
    "topic-number": "topics:\n  lidar: 5\n",
    "w-img-null": "fusion:\n  cloud:\n    w_img: null\n",
    "section-scalar": "mapping: 5\n",
    "extrinsics-mapping": "geometry:\n  tf:\n    extrinsics: {a: 1}\n",
    "threads-text": "models:\n  runtime:\n    intra_op_num_threads: many\n",
}

_OUT_OF_RANGE: dict[str, str] = {
    "voxel-size-zero": "mapping:\n  voxel_size: 0\n",
    "voxel-size-negative": "mapping:\n  voxel_size: -1\n",
    "voxel-size-nan": "mapping:\n  voxel_size: .nan\n",
    "voxel-size-inf": "mapping:\n  voxel_size: .inf\n",
    "w-img-above-one": "fusion:\n  cloud:\n    w_img: 2.0\n",
    "w-img-negative": "fusion:\n  cloud:\n    w_img: -0.5\n",
    "quantile-above-one": "fusion:\n  cloud:\n    quantile: 1.5\n",
    "video-crf-99": "output:\n  video_crf: 99\n",
    "video-preset-unknown": "output:\n  video_preset: warp9\n",
    "horizon-negative": "mapping:\n  horizon_scans: -1\n",
    "adaptation-negative": "models:\n  adaptation_scans: -1\n",
    "reorder-window-negative": "sync:\n  reorder_window_ns: -5\n",
    "min-probability-zero": "mapping:\n  min_probability: 0\n",
    "histogram-bins-zero": "sync:\n  histogram_bins: 0\n",
}

#: Values at an edge that are valid (documented) or that a run may survive.
_EDGES: dict[str, tuple[str, frozenset[int]]] = {
    "image-rate-zero": ("output:\n  image_rate_hz: 0\n", OK),
    "rgb-max-width-zero": ("resolution:\n  rgb_max_width: 0\n", OK),
    "sources-string": ("sources: fused\n", OK),
    "adaptation-billion": ("models:\n  adaptation_scans: 1000000000\n", EITHER),
    "threads-negative": ("models:\n  runtime:\n    intra_op_num_threads: -3\n", EITHER),
    "max-gap-zero": ("geometry:\n  trajectory:\n    max_gap_ns: 0\n", EITHER),
}

_CLASSES: dict[str, str] = {
    "alpha-unknown-class": "fusion:\n  image:\n    alpha: {dragon: 0.5}\n",
    "dynamic-class-id-99": "mapping:\n  dynamic_classes: [99]\n",
    "dynamic-class-name-unknown": "mapping:\n  dynamic_classes: [dragon]\n",
    "alpha-weight-nan": "fusion:\n  image:\n    alpha: {person: .nan}\n",
}

_MODELS_TOPICS: dict[str, str] = {
    "model-path-missing": "models:\n  rgb_segmentation: /nonexistent/manifest.yaml\n",
    "model-name-unknown": "models:\n  rgb_segmentation: fancy\n",
    "provider-unavailable": "models:\n  runtime:\n    providers: [tensorrt]\n",
    "topic-missing": "topics:\n  lidar: /no/such/topic\n",
    "topic-wrong-type": "topics:\n  lidar: /odom\n",
    "rgb-topic-is-cloud": "topics:\n  rgb: /ouster/points\n",
}

_SIM_CONFIGS: dict[str, str] = {
    "sim-unclosed-bracket": "lidar: [\n",
    "sim-unknown-key": "lidarr:\n  columns: 512\n",
    "sim-wrong-type": "lidar:\n  columns: many\n",
    "sim-duplicate-key": "lidar:\n  columns: 512\nlidar:\n  columns: 1024\n",
}


def _process_with(
    text: bytes | str, expect: frozenset[int] = ERROR
) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        config = folder / "my.yaml"
        config.write_bytes(text.encode() if isinstance(text, str) else text)
        log = copy_into(assets.flight("mcap"), folder)
        return Plan([commands.process(log, folder / "run", "--config", str(config), expect=expect)])

    return build


def _process_config_path(
    make: Callable[[Path], Path], expect: frozenset[int]
) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.flight("mcap"), folder)
        config = make(folder)
        return Plan([commands.process(log, folder / "run", "--config", str(config), expect=expect)])

    return build


def _simulate_with(text: str) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        config = folder / "sim.yaml"
        config.write_text(text)
        return Plan(
            [step("simulate", folder / "flight.mcap", "--duration", "0.2", "--config", config)]
        )

    return build


def _directory(folder: Path) -> Path:
    (folder / "conf.d").mkdir()
    return folder / "conf.d"


def cases() -> list[Case]:
    groups = (
        ("bad YAML", _BAD_YAML),
        ("duplicate keys", _DUPLICATES),
        ("unknown keys", _UNKNOWN),
        ("wrong types", _WRONG_TYPES),
        ("out of range", _OUT_OF_RANGE),
        ("unknown classes", _CLASSES),
        ("models and topics", _MODELS_TOPICS),
    )
    out = []
    for what, texts in groups:
        for name, text in texts.items():
            out.append(
                Case(name, "configs", f"process --config: {what}, {name}", _process_with(text))
            )
    for name, (text, expect) in _EDGES.items():
        what = f"process --config: edge value {name}"
        out.append(Case(name, "configs", what, _process_with(text, expect)))
    out.append(
        Case("empty-file", "configs", "an empty config: the defaults", _process_with(b"", OK))
    )
    out.append(
        Case(
            "only-comments",
            "configs",
            "a config of comments: the defaults",
            _process_with("# nothing\n", OK),
        )
    )
    out.append(
        Case(
            "config-missing",
            "configs",
            "--config names no file",
            _process_config_path(lambda f: f / "nope.yaml", ERROR),
        )
    )
    out.append(
        Case(
            "config-is-folder",
            "configs",
            "--config names a folder",
            _process_config_path(_directory, ERROR),
        )
    )
    for name, text in _SIM_CONFIGS.items():
        out.append(Case(name, "configs", f"simulate --config: {name}", _simulate_with(text)))
    return out
