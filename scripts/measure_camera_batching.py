"""Does batching a rig's cameras through one inference call help? A measurement.

The bundled models are exported with a batch of 1. For each image model of a set, this
script makes a copy whose batch dimension is symbolic (only where the graph runs with
it: outputs equal to the batch-1 run's), then times one call on two images against two
calls on one image each, alternating, on one thread (as a run's paths call them).

Example::

    python scripts/measure_camera_batching.py --models sim --repeats 50
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

from semfuse_cli.models.catalog import bundled_manifest
from semfuse_cli.models.manifest import load_manifest

ROLES = ("rgb_segmentation", "rgb_detection", "thermal_detection")


def _dynamic_copy(model: Path, out: Path) -> Path:
    graph = onnx.load(str(model))
    for tensor in (*graph.graph.input, *graph.graph.output):
        tensor.type.tensor_type.shape.dim[0].dim_param = "N"
    del graph.graph.value_info[:]
    onnx.save(graph, str(out))
    return out


def measure(role: str, model_set: str, repeats: int, folder: Path) -> str:
    """One line: the role, the two timings (median ms) and their ratio."""
    manifest = load_manifest(bundled_manifest(role, model_set))
    path = manifest.onnx_path
    if path.suffix != ".onnx":
        return f"{role}: {path.name} is not ONNX; not measured"
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    try:
        session = ort.InferenceSession(
            str(_dynamic_copy(path, folder / f"{role}.onnx")),
            options,
            providers=["CPUExecutionProvider"],
        )
        spec = session.get_inputs()[0]
        shape = [1, *spec.shape[1:]]
        one = np.random.default_rng(0).random(shape).astype(np.float32)
        if "uint8" in spec.type:
            one = (one * 255).astype(np.uint8)
        two = np.concatenate([one, one[..., ::-1].copy()])
        first = session.run(None, {spec.name: one})[0]
        if not np.allclose(session.run(None, {spec.name: two})[0][:1], first, atol=1e-4):
            return f"{role}: the graph does not run with a batch of 2"
    except Exception as err:  # the graph hard-codes its batch
        return f"{role}: no batch of 2 ({type(err).__name__})"
    singles, pairs = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        session.run(None, {spec.name: one})
        session.run(None, {spec.name: one})
        t1 = time.perf_counter()
        session.run(None, {spec.name: two})
        t2 = time.perf_counter()
        singles.append(t1 - t0)
        pairs.append(t2 - t1)
    a, b = statistics.median(singles) * 1e3, statistics.median(pairs) * 1e3
    return f"{role}: 2 x batch 1 {a:.2f} ms, batch 2 {b:.2f} ms, ratio {b / a:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default="sim", help="the bundled set (sim or real)")
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for role in ROLES:
            print(measure(role, args.models, args.repeats, Path(tmp)), flush=True)


if __name__ == "__main__":
    main()
