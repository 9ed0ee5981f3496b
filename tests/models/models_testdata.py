"""Test data for the models tests: tiny ONNX graphs (built with the ``onnx`` helper API),
manifests and synthetic LiDAR scans.

Kept small and deterministic: a graph either returns fixed tensors (whatever the input) or
applies a 1x1 convolution with given weights, so every expected value is hand-computable.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import onnx
from numpy.typing import NDArray
from onnx import TensorProto, helper, numpy_helper

from semfuse_cli.frames import LidarScan

OPSET = 17
_ELEM = {
    np.dtype(np.float32): TensorProto.FLOAT,
    np.dtype(np.float16): TensorProto.FLOAT16,
    np.dtype(np.uint8): TensorProto.UINT8,
    np.dtype(np.int64): TensorProto.INT64,
}


def _save(graph: onnx.GraphProto, path: Path) -> Path:
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(path))
    return path


def constant_graph(
    path: Path,
    outputs: Mapping[str, NDArray[np.generic]],
    input_shape: tuple[int | str, ...] = (1, 3, 32, 32),
    input_name: str = "images",
    input_dtype: type[np.generic] = np.float32,
) -> Path:
    """A graph whose outputs are the given arrays; the input only feeds a zero term
    (``0 * mean(input)``) so that it is a real, used input."""
    nodes = [
        helper.make_node("Cast", [input_name], ["_in_float"], to=TensorProto.FLOAT),
        helper.make_node("ReduceMean", ["_in_float"], ["_in_mean"], keepdims=0),
        helper.make_node("Mul", ["_in_mean", "_zero"], ["_in_zero"]),
    ]
    inits = [numpy_helper.from_array(np.array(0.0, dtype=np.float32), "_zero")]
    outs = []
    for name, given in outputs.items():
        value = np.asarray(given)
        inits.append(numpy_helper.from_array(value, f"_{name}_const"))
        nodes.append(
            helper.make_node("Cast", ["_in_zero"], [f"_{name}_zero"], to=_ELEM[value.dtype])
        )
        nodes.append(helper.make_node("Add", [f"_{name}_const", f"_{name}_zero"], [name]))
        outs.append(helper.make_tensor_value_info(name, _ELEM[value.dtype], list(value.shape)))
    graph = helper.make_graph(
        nodes,
        "constant",
        [
            helper.make_tensor_value_info(
                input_name, _ELEM[np.dtype(input_dtype)], list(input_shape)
            )
        ],
        outs,
        initializer=inits,
    )
    return _save(graph, path)


def conv1x1_graph(
    path: Path,
    weights: NDArray[np.float32],
    bias: NDArray[np.float32],
    height: int,
    width: int,
    *,
    input_name: str = "input",
    pool: int = 1,
    output_name: str = "logits",
    dynamic_size: bool = False,
) -> Path:
    """``(1, in, H, W)`` -> 1x1 convolution ``weights (out, in)`` + ``bias`` -> optional
    ``pool x pool`` average pooling -> ``(1, out, H / pool, W / pool)``."""
    out_ch, in_ch = weights.shape
    nodes = [helper.make_node("Conv", [input_name, "w", "b"], ["conv"], kernel_shape=[1, 1])]
    last = "conv"
    if pool > 1:
        nodes.append(
            helper.make_node(
                "AveragePool", ["conv"], ["pooled"], kernel_shape=[pool, pool], strides=[pool, pool]
            )
        )
        last = "pooled"
    nodes.append(helper.make_node("Identity", [last], [output_name]))
    size: list[int | str] = ["H", "W"] if dynamic_size else [height, width]
    out_size: list[int | str] = ["h", "w"] if dynamic_size else [height // pool, width // pool]
    graph = helper.make_graph(
        nodes,
        "conv1x1",
        [helper.make_tensor_value_info(input_name, TensorProto.FLOAT, [1, in_ch, *size])],
        [helper.make_tensor_value_info(output_name, TensorProto.FLOAT, [1, out_ch, *out_size])],
        initializer=[
            numpy_helper.from_array(weights.reshape(out_ch, in_ch, 1, 1).astype(np.float32), "w"),
            numpy_helper.from_array(bias.astype(np.float32), "b"),
        ],
    )
    return _save(graph, path)


def write_manifest(path: Path, text: str) -> Path:
    """Write a manifest file (dedented YAML)."""
    import textwrap

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def organized_scan(ranges: np.ndarray, valid: np.ndarray | None = None) -> LidarScan:
    """Points on rays: row r at elevation +20 - 5 r degrees, column c at azimuth
    180 - 360 c / W degrees, at the given ``(H, W)`` ranges."""
    h, w = ranges.shape
    elevation = np.radians(20.0 - 5.0 * np.arange(h))[:, None]
    azimuth = np.radians(180.0 - 360.0 * np.arange(w) / w)[None, :]
    xyz = np.stack(
        [
            ranges * np.cos(elevation) * np.cos(azimuth),
            ranges * np.cos(elevation) * np.sin(azimuth),
            ranges * np.sin(elevation) * np.ones_like(azimuth),
        ],
        axis=-1,
    ).reshape(-1, 3)
    ok = np.ones(h * w, bool) if valid is None else valid.reshape(-1)
    return LidarScan(
        stamp_ns=0,
        frame_id="lidar",
        xyz=np.where(ok[:, None], xyz, 0.0).astype(np.float32),
        intensity=np.arange(h * w, dtype=np.float32),
        valid=ok,
        shape=(h, w),
    )


def pixel_id_scores(h: int, w: int) -> np.ndarray:
    """``(h, w, h * w)`` one-hot scores naming each pixel, so back-projection can be read."""
    return np.eye(h * w, dtype=np.float32).reshape(h, w, h * w)
