"""The adapted model as semfuse loads it: ``model.onnx`` and ``manifest.yaml``.

The network is exported with torch's ONNX exporter (opset 17, BatchNorm folded by its
constant folding, as the bundled model) and run once through onnxruntime against torch on
a random input: the export fails when they differ by more than ``1e-3`` of the logits'
scale. The manifest keeps the base model's input layout, decoder and label map, carries the
training runs' own channel statistics as mean/std, and keeps ``adapt_normalization: true``:
``process`` still adapts ``z`` and ``intensity`` to each log (paper Sec. III-B), which is how
the network was trained (see :mod:`.train`).

Example::

    diff = export_onnx(net, (1, 5, 64, 512), Path("out/model.onnx"))
    text = manifest_text(base.manifest, norm, reliability, name="my_lidar", note="...")
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
from torch import nn

from semfuse_cli.adaptation.errors import AdaptationError
from semfuse_cli.models.lidar_input import Normalization
from semfuse_cli.models.manifest import ModelManifest
from semfuse_cli.taxonomy import Taxonomy

ONNX_OPSET = 17
INPUT_NAME = "range_image"
OUTPUT_NAME = "logits"


def export_checked(
    net: nn.Module,
    example: torch.Tensor,
    path: Path,
    *,
    input_name: str,
    output_name: str,
    error: Callable[[str], Exception],
) -> float:
    """Export ``net``, traced on ``example``, to ``path`` (opset 17, TorchScript exporter) and
    return onnxruntime's max abs difference from torch on a seeded random input of the same
    shape. Every ONNX model semfuse or its scripts write goes through here.

    Raises:
        ``error(message)``: the difference exceeds ``1e-3`` of the outputs' scale (at least 1).
    """
    import onnxruntime as ort

    net.eval()
    with warnings.catch_warnings():
        # The TorchScript exporter (dynamo=False) warns that it is the legacy one; it is the
        # one that folds BatchNorm as the bundled models' exports did.
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            net,
            (example,),
            str(path),
            opset_version=ONNX_OPSET,
            input_names=[input_name],
            output_names=[output_name],
            dynamo=False,
        )
    x = torch.randn(tuple(example.shape), generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        want = net(x).numpy()
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = session.run(None, {input_name: x.numpy()})[0]
    diff = float(np.max(np.abs(got - want)))
    scale = max(float(np.max(np.abs(want))), 1.0)
    if not diff <= 1e-3 * scale:
        raise error(
            f"the exported {path.name} differs from the network by {diff:.3g} "
            f"(outputs up to {scale:.3g})"
        )
    return diff


def export_onnx(net: nn.Module, input_shape: Sequence[int], path: Path) -> float:
    """Export the adapted ``net`` to ``path`` and return onnxruntime's max abs difference
    from torch (:func:`export_checked`).

    Raises:
        AdaptationError: onnxruntime's logits differ from torch's.
    """
    return export_checked(
        net,
        torch.zeros(tuple(input_shape)),
        path,
        input_name=INPUT_NAME,
        output_name=OUTPUT_NAME,
        error=lambda m: AdaptationError(f"{m}; this is a bug in semfuse adapt, please report it."),
    )


def _numbers(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def manifest_text(
    base: ModelManifest,
    normalization: Normalization,
    reliability: Mapping[str, float] | None,
    taxonomy: Taxonomy,
    *,
    name: str,
    description: str,
    attribution: str,
) -> str:
    """The adapted model's manifest (module doc): the base's input, the training runs'
    statistics, ``adapt_normalization: true``, identity label map, ``reliability``."""
    spec = base.lidar_input
    label_map = ", ".join(f"{i}: {taxonomy.names[i]}" for i in range(taxonomy.num_classes))
    lines = [
        f"name: {name}",
        "role: lidar_segmentation",
        "model: model.onnx",
        f"description: {_quoted(description)}",
        "input:",
        f"  name: {INPUT_NAME}",
        f"  width: {spec.width}",
        f"  height: {spec.height}",
        "  layout: nchw",
        f"  channels: [{', '.join(normalization.channels)}]",
        "  dtype: float32",
        f"  mean: {_numbers(normalization.mean)}",
        f"  std: {_numbers(normalization.std)}",
        "  adapt_normalization: true",
        f"  adapt_channels: [{', '.join(spec.adapt_channels)}]",
    ]
    if spec.fov_up_deg is not None and spec.fov_down_deg is not None:
        lines += [f"  fov_up_deg: {spec.fov_up_deg:g}", f"  fov_down_deg: {spec.fov_down_deg:g}"]
    lines += [
        "decoder:",
        "  name: segmentation_logits",
        f"  params: {{output: {OUTPUT_NAME}}}",
        f"label_map: {{{label_map}}}",
    ]
    if reliability is not None:
        items = ", ".join(f"{k}: {v:.3f}" for k, v in reliability.items())
        lines.append(f"reliability: {{{items}}}")
    lines += [
        f"license: {base.license or 'BSD-3-Clause'}",
        f"attribution: {_quoted(attribution)}",
    ]
    return "\n".join(lines) + "\n"
