"""Bad models: manifests naming files and tensors that do not exist, broken ONNX files, and
user decoders (``decoder: package.module:function``) that fail to import, raise, exit or
return the wrong thing. Each is a copy of a bundled model, changed, named in a config."""

from __future__ import annotations

import re
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from faults import commands, mutate
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, Case, Plan

ManifestEdit = Callable[[dict[str, Any], Path], object]


def _set(path: str, value: object) -> ManifestEdit:
    """Set the dotted key ``path`` of the manifest."""

    def edit(manifest: dict[str, Any], folder: Path) -> None:
        *parents, last = path.split(".")
        node = manifest
        for key in parents:
            node = node.setdefault(key, {})
        node[last] = value

    return edit


def _onnx(fn: Callable[[Path], object]) -> ManifestEdit:
    return lambda manifest, folder: fn(folder / "model.onnx")


def _manifest_edits() -> dict[str, tuple[str, ManifestEdit, frozenset[int]]]:
    """name -> (role, edit, right exits)."""
    seg, lidar, det = "rgb_segmentation", "lidar_segmentation", "rgb_detection"
    return {
        "onnx-missing": (seg, _set("onnx", "missing.onnx"), ERROR),
        "onnx-deleted": (seg, _onnx(lambda p: p.unlink()), ERROR),
        "onnx-random-bytes": (seg, _onnx(lambda p: p.write_bytes(bytes(range(256)) * 64)), ERROR),
        "onnx-truncated": (seg, _onnx(lambda p: mutate.truncate_fraction(p, 0.5)), ERROR),
        "onnx-empty": (seg, _onnx(lambda p: p.write_bytes(b"")), ERROR),
        "output-tensor-missing": (seg, _set("decoder.params.output", "no_such_output"), ERROR),
        "input-tensor-missing": (seg, _set("input.name", "no_such_input"), ERROR),
        "role-mismatch": (seg, _set("role", "detection"), ERROR),
        "label-map-unknown-class": (seg, _set("label_map", {0: "dragon"}), ERROR),
        "input-100000-square": (seg, _set("input.width", 100000), ERROR),
        "decoder-unknown-builtin": (seg, _set("decoder.name", "no_such_decoder"), ERROR),
        "lidar-input-width-zero": (lidar, _set("input.width", 0), ERROR),
        "lidar-label-map-short": (lidar, _set("label_map", {0: "road", 1: "building"}), EITHER),
        "detection-label-map-unknown": (det, _set("label_map", "no_such_map"), ERROR),
        "detection-decoder-for-segmentation": (
            det,
            _set("decoder.name", "segmentation_logits"),
            ERROR,
        ),
    }


_SEG_HEAD = """\
import numpy as np
from semfuse_cli.models import BoxDetections, ClassLabels, ClassProbabilities
from semfuse_cli.models.registry import BUILTIN_DECODERS

_base = BUILTIN_DECODERS["{base}"]

def decode(outputs, context):
    out = _base(outputs, context)
"""

#: name -> (role, the decoder function's body after ``out = builtin(...)``).
_DECODER_BODIES: dict[str, tuple[str, str]] = {
    "raises": ("rgb_segmentation", 'raise ZeroDivisionError("user bug")'),
    "system-exit-7": ("rgb_segmentation", "raise SystemExit(7)"),
    "system-exit-text": ("rgb_segmentation", "import sys; sys.exit('decoder gave up')"),
    "returns-none": ("rgb_segmentation", "return None"),
    "wrong-class-count": (
        "rgb_segmentation",
        "return ClassProbabilities(out.probabilities[:-1].copy())",
    ),
    "wrong-rank": ("rgb_segmentation", "return ClassProbabilities(out.probabilities[0].copy())"),
    "nan-scores": (
        "rgb_segmentation",
        "return ClassProbabilities(np.full_like(out.probabilities, np.nan))",
    ),
    "negative-scores": ("rgb_segmentation", "return ClassProbabilities(out.probabilities - 1.0)"),
    "unnormalized": ("rgb_segmentation", "return ClassProbabilities(out.probabilities * 5.0)"),
    "labels-out-of-range": (
        "rgb_segmentation",
        "return ClassLabels(np.full(out.probabilities.shape[1:], 99, np.int64))",
    ),
    "lidar-wrong-grid": (
        "lidar_segmentation",
        "return ClassProbabilities(np.ascontiguousarray(out.probabilities[:, ::2, ::2]))",
    ),
    "lidar-nan-scores": (
        "lidar_segmentation",
        "return ClassProbabilities(np.full_like(out.probabilities, np.nan))",
    ),
    "lidar-raises": ("lidar_segmentation", 'raise RuntimeError("user bug in the LiDAR head")'),
    "detection-nan-boxes": (
        "rgb_detection",
        "return BoxDetections(np.full((3, 4), np.nan, np.float32), np.zeros(3, np.int64), "
        "np.full(3, 0.9, np.float32))",
    ),
    "detection-scores-above-one": (
        "rgb_detection",
        "return BoxDetections(np.array([[1, 1, 20, 20]], np.float32), np.zeros(1, np.int64), "
        "np.full(1, 5.0, np.float32))",
    ),
    "detection-class-out-of-range": (
        "rgb_detection",
        "return BoxDetections(np.array([[1, 1, 20, 20]], np.float32), np.full(1, 500, np.int64), "
        "np.full(1, 0.9, np.float32))",
    ),
    "detection-system-exit": ("rgb_detection", "raise SystemExit(7)"),
}

#: name -> the whole module (the decoder is ``decode``).
_MODULES: dict[str, str] = {
    "import-raises": 'raise RuntimeError("cannot initialise the accelerator")\n',
    "import-syntax-error": "def decode(outputs, context)\n    return None\n",
    "import-system-exit": "raise SystemExit(7)\n",
    "import-missing-dependency": "import tensorflow_that_is_not_installed\n",
    "no-such-function": "def other(outputs, context):\n    return None\n",
    "not-callable": "decode = 3\n",
}


def _package(folder: Path, name: str, source: str) -> str:
    """Write the user's decoder package ``<name>/heads.py``; returns its decoder entry."""
    package = folder / "site" / name
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "heads.py").write_text(source)
    return f"{name}.heads:decode"


def _package_name(case: str) -> str:
    # Unique per case: an in-process run imports each user package once.
    return "acme_" + re.sub(r"\W", "_", case)


def _with_model(
    role: str,
    edit: ManifestEdit | None,
    decoder: Callable[[Path], str] | None,
    expect: frozenset[int],
) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        manifest_path = assets.model(role, folder / "models")
        manifest = yaml.safe_load(manifest_path.read_text())
        if edit is not None:
            edit(manifest, manifest_path.parent)
        if decoder is not None:
            manifest["decoder"]["name"] = decoder(folder)
        manifest_path.write_text(yaml.safe_dump(manifest, sort_keys=False))
        config = folder / "my.yaml"
        config.write_text(yaml.safe_dump({"models": {role: str(manifest_path)}}))
        log = copy_into(assets.flight("mcap"), folder)
        step = commands.process(log, folder / "run", "--config", str(config), expect=expect)
        return Plan([step], python_path=(folder / "site",))

    return build


def _decoder_body(case: str, role: str, body: str) -> Callable[[Path], str]:
    base = "yolov8" if role == "rgb_detection" else "segmentation_logits"
    source = _SEG_HEAD.format(base=base) + textwrap.indent(body, "    ") + "\n"
    return lambda folder: _package(folder, _package_name(case), source)


def cases() -> list[Case]:
    out = []
    for name, (role, edit, expect) in _manifest_edits().items():
        build = _with_model(role, edit, None, expect)
        out.append(Case(f"manifest-{name}", "models", f"{role} manifest: {name}", build))
    for name, (role, body) in _DECODER_BODIES.items():
        case = f"decoder-{name}"
        build = _with_model(role, None, _decoder_body(case, role, body), ERROR)
        out.append(Case(case, "models", f"{role} user decoder: {name}", build))
    for name, source in _MODULES.items():
        case = f"decoder-{name}"

        def entry(folder: Path, case: str = case, source: str = source) -> str:
            return _package(folder, _package_name(case), source)

        build = _with_model("rgb_segmentation", None, entry, ERROR)
        out.append(Case(case, "models", f"user decoder module: {name}", build))
    unresolved = _with_model("rgb_segmentation", None, lambda f: "acme_nowhere.heads:decode", ERROR)
    out.append(
        Case(
            "decoder-module-not-found", "models", "a decoder path that does not resolve", unresolved
        )
    )
    malformed = _with_model("rgb_segmentation", None, lambda f: "acme.heads:", ERROR)
    out.append(
        Case("decoder-entry-malformed", "models", "a decoder entry without a function", malformed)
    )
    folder_as_model = _with_model("rgb_segmentation", _set("onnx", "."), None, ERROR)
    out.append(
        Case(
            "manifest-onnx-is-folder",
            "models",
            "the manifest's onnx names a folder",
            folder_as_model,
        )
    )
    return out
