"""Benchmark the models package: end-to-end and graph-only latency, and the hot paths.

Prints one line per figure (``name: value unit``) and exits 0.

* Models named on the command line (manifests or ``.onnx`` files) and the bundled ones are
  timed with ``check_model`` (dummy inputs of the model's own size, ``--threads``).
* The bundled models of both sets (``real_<role>``, ``sim_<role>``) are also timed with the
  default ``RuntimeConfig`` and with 2 threads on inputs of the paper's sensors (RGB
  848 x 480, thermal 640 x 512 mono16, OS0-128 128 x 1024), printed beside the paper's
  Table I (EdgeTPU / iGPU) figures.
* With no model given or bundled, random-weight ONNX graphs with
  the shapes of the paper's models are built in a temporary folder (needs the ``onnx``
  package) and timed on inputs of the paper's sensors:
  RGB segmentation 849 x 481 -> 66 Mapillary classes at stride 4, RGB detection 848 x 480
  (YOLOv8 head, 80 COCO classes), thermal detection 640 x 512 from 16-bit raw frames, LiDAR
  segmentation 64 x 512 x 5 -> 20 SemanticKITTI classes from a 128 x 1024 OS0-128 scan.
* The pre/post-processing steps are timed on their own (AGC, range images, back-projection,
  score warping, NMS).

Usage: ``python scripts/bench/bench_models.py [MODEL ...] [--threads N] [--runs N]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from timing import best_ms

from semfuse_cli.frames import ImageFrame, LidarScan
from semfuse_cli.models import (
    AgcParams,
    RuntimeConfig,
    agc_to_uint8,
    backproject_scores,
    build_range_image,
    check_model,
    list_models,
    load_model,
)
from semfuse_cli.models.manifest import ImageInputSpec, PostprocessSpec
from semfuse_cli.models.model import LidarSegmentationModel, Model
from semfuse_cli.models.nms import nms
from semfuse_cli.models.preprocess import ImageGeometry, prepare_image
from semfuse_cli.models.tiling import TileLayout

sys.path.append(str(Path(__file__).resolve().parents[1]))  # scripts/: training.timing
from training.timing import median_ms

# --- random-weight graphs with the paper's shapes ------------------------------------------


class _Graph:
    """A small ONNX graph under construction (random conv weights, fixed seed)."""

    def __init__(self, onnx: Any, rng: np.random.Generator) -> None:
        self.onnx = onnx
        self.rng = rng
        self.nodes: list[Any] = []
        self.inits: list[Any] = []

    def const(self, name: str, value: NDArray[Any]) -> str:
        self.inits.append(self.onnx.numpy_helper.from_array(value, name))
        return name

    def node(self, op: str, inputs: list[str], output: str, **attrs: Any) -> str:
        self.nodes.append(self.onnx.helper.make_node(op, inputs, [output], **attrs))
        return output

    def conv(self, src: str, out: str, channels: tuple[int, int], k: int, s: int = 1) -> str:
        cin, cout = channels
        w = self.rng.standard_normal((cout, cin, k, k)) / np.sqrt(cin * k * k)
        pad = k // 2 if k > s else 0
        return self.node(
            "Conv",
            [
                src,
                self.const(f"{out}_w", w.astype(np.float32)),
                self.const(f"{out}_b", np.zeros(cout, np.float32)),
            ],
            out,
            kernel_shape=[k, k],
            strides=[s, s],
            pads=[pad] * 4,
        )

    def save(self, path: Path, inp: tuple[str, list[int]], out: tuple[str, list[int]]) -> Path:
        helper, tp = self.onnx.helper, self.onnx.TensorProto
        graph = helper.make_graph(
            self.nodes,
            path.stem,
            [helper.make_tensor_value_info(inp[0], tp.FLOAT, inp[1])],
            [helper.make_tensor_value_info(out[0], tp.FLOAT, out[1])],
            initializer=self.inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        model.ir_version = 8
        self.onnx.save(model, str(path))
        return path


def _segmentation_graph(g: _Graph, folder: Path) -> Path:
    """DeepLab-shaped: 849 x 481 RGB in, 66 Mapillary-class logits at output stride 4."""
    x = g.node("Relu", [g.conv("image", "c1", (3, 16), 3, 2)], "c1r")
    x = g.node("Relu", [g.conv(x, "c2", (16, 32), 3, 2)], "c2r")
    g.conv(x, "logits", (32, 66), 1)
    (folder / "rgb_segmentation.yaml").write_text(
        "role: image_segmentation\n"
        "input: {width: 849, height: 481, mean: [0.485, 0.456, 0.406], "
        "std: [0.229, 0.224, 0.225]}\n"
        "label_map: mapillary_vistas\n"
    )
    return g.save(
        folder / "rgb_segmentation.onnx", ("image", [1, 3, 481, 849]), ("logits", [1, 66, 121, 213])
    )


def _yolo_graph(g: _Graph, path: Path, size: tuple[int, int], channels: int, classes: int) -> Path:
    """YOLOv8-shaped head at stride 8: (1, 4 + K, W/8 * H/8), sigmoid scores."""
    width, height = size
    attrs, cells = 4 + classes, (width // 8) * (height // 8)
    x = g.node("Relu", [g.conv("images", "c1", (channels, 16), 8, 8)], "c1r")
    x = g.node(
        "Reshape",
        [g.conv(x, "head", (16, attrs), 1), g.const("shape", np.array([1, attrs, cells]))],
        "flat",
    )
    # boxes: sigmoid * (W, H, 64, 64); classes: sigmoid(x - 5), mostly far below threshold
    scale = np.ones((1, attrs, 1), np.float32)
    scale[0, :4, 0] = (width, height, 64, 64)
    shift = np.zeros((1, attrs, 1), np.float32)
    shift[0, 4:, 0] = -5.0
    x = g.node("Sigmoid", [g.node("Add", [x, g.const("shift", shift)], "shifted")], "sig")
    g.node("Mul", [x, g.const("scale", scale)], "output0")
    label_map = "coco_contiguous" if classes == 80 else "detection3"
    path.with_suffix(".yaml").write_text(
        f"role: detection\ninput: {{width: {width}, height: {height}, channels: {channels}, "
        f"resize: letterbox, pad_value: 114}}\ndecoder: yolov8\nlabel_map: {label_map}\n"
        "postprocess: {score_threshold: 0.25}\n"
    )
    return g.save(path, ("images", [1, channels, height, width]), ("output0", [1, attrs, cells]))


def _lidar_graph(g: _Graph, folder: Path) -> Path:
    """SalsaNext-shaped: 5 x 64 x 512 in, 20 SemanticKITTI-class logits per pixel."""
    x = g.node("Relu", [g.conv("range_image", "c1", (5, 32), 3)], "c1r")
    g.conv(x, "logits", (32, 20), 1)
    (folder / "lidar_segmentation.yaml").write_text(
        "role: lidar_segmentation\ninput: {width: 512, height: 64}\n"
        "label_map: semantickitti_train\n"
    )
    return g.save(
        folder / "lidar_segmentation.onnx",
        ("range_image", [1, 5, 64, 512]),
        ("logits", [1, 20, 64, 512]),
    )


def _synthetic_models(onnx: Any, folder: Path) -> dict[str, Path]:
    rng = np.random.default_rng(1)
    return {
        "synthetic_rgb_segmentation_849x481": _segmentation_graph(_Graph(onnx, rng), folder),
        "synthetic_rgb_detection_848x480": _yolo_graph(
            _Graph(onnx, rng), folder / "rgb_det.onnx", (848, 480), 3, 80
        ),
        "synthetic_thermal_detection_640x512": _yolo_graph(
            _Graph(onnx, rng), folder / "thermal_det.onnx", (640, 512), 1, 3
        ),
        "synthetic_lidar_segmentation_64x512": _lidar_graph(_Graph(onnx, rng), folder),
    }


# --- sensor-like inputs ------------------------------------------------------------------------


def os0_scan(rng: np.random.Generator, height: int = 128, width: int = 1024) -> LidarScan:
    """An organized OS0-128-like scan: +-45 degrees, ranges 1..60 m, 10 % dropouts."""
    elevation = np.radians(np.linspace(45, -45, height))[:, None]
    azimuth = np.radians(np.linspace(180, -180, width, endpoint=False))[None, :]
    r = rng.uniform(1.0, 60.0, (height, width))
    xyz = np.stack(
        [
            r * np.cos(elevation) * np.cos(azimuth),
            r * np.cos(elevation) * np.sin(azimuth),
            r * np.sin(elevation) + 0 * azimuth,
        ],
        axis=-1,
    ).reshape(-1, 3)
    valid = rng.random(height * width) > 0.1
    return LidarScan(
        stamp_ns=0,
        frame_id="os_lidar",
        xyz=np.where(valid[:, None], xyz, 0).astype(np.float32),
        intensity=rng.uniform(0, 3000, height * width).astype(np.float32),
        valid=valid,
        shape=(height, width),
    )


def _frame_for(
    model: Model, rng: np.random.Generator, rgb_size: tuple[int, int] = (1280, 720)
) -> ImageFrame | LidarScan:
    if isinstance(model, LidarSegmentationModel):
        return os0_scan(rng)
    if model.spec.channels == 1:
        raw = rng.normal(21000, 400, (512, 640)).astype(np.uint16)
        return ImageFrame(0, "thermal", raw, "mono16", "mono16")
    return ImageFrame(
        0,
        "camera",
        rng.integers(0, 256, (rgb_size[1], rgb_size[0], 3), dtype=np.uint8),
        "rgb8",
        "rgb8",
    )


def _bench_model(
    path: Path,
    label: str,
    config: RuntimeConfig,
    runs: int,
    rng: np.random.Generator,
    *,
    rgb_size: tuple[int, int] = (1280, 720),
) -> None:
    model = load_model(path, config)
    frame = _frame_for(model, rng, rgb_size)
    if isinstance(model, LidarSegmentationModel):
        assert isinstance(frame, LidarScan)
        scan = frame
        tensor = model.input_tensor(model.range_image(scan))
        e2e = median_ms(lambda: model.predict(scan), runs, warmup=1)
    else:
        assert isinstance(frame, ImageFrame)
        image = frame
        whole = image
        if model.spec.resize == "tile":  # the graph alone runs on one tile
            pixels = np.asarray(image.pixels)
            _, whole = next(TileLayout.of(pixels, model.spec).tiles(image, model.spec.width))
        tensor = prepare_image(whole, model.spec).tensor
        e2e = median_ms(lambda: model.predict(image), runs, warmup=1)
    graph = median_ms(lambda: model.run(tensor), runs, warmup=1)
    print(f"{label}_inference: {graph:.2f} ms")
    print(f"{label}_end_to_end: {e2e:.2f} ms")


# --- hot paths on their own --------------------------------------------------------------------


def _bench_steps(rng: np.random.Generator, repeats: int) -> None:
    def report(name: str, fn: Callable[[], object]) -> None:
        print(f"{name}: {best_ms(fn, repeats, warm_up=True):.2f} ms")

    raw = rng.normal(21000, 400, (512, 640)).astype(np.uint16)
    report("agc_plateau_640x512", lambda: agc_to_uint8(raw))
    report("agc_linear_640x512", lambda: agc_to_uint8(raw, AgcParams(method="linear")))

    scan = os0_scan(rng)
    report("range_image_organized_128x1024_to_64x512", lambda: build_range_image(scan, 64, 512))
    image = build_range_image(scan, 64, 512)
    scores = rng.dirichlet(np.ones(15), size=(64, 512)).astype(np.float32)
    report("backproject_131k_points", lambda: backproject_scores(scores, image))
    unorganized = LidarScan(0, "velodyne", scan.xyz, scan.intensity, scan.valid)
    report(
        "range_image_unorganized_131k_points",
        lambda: build_range_image(unorganized, 64, 2048, 45.0, -45.0),
    )

    spec = ImageInputSpec(name=None, width=849, height=481, resize="letterbox")
    geometry = ImageGeometry.fit(1280, 720, spec)
    low = rng.dirichlet(np.ones(15), size=(121, 213)).astype(np.float32)
    report("scores_to_image_213x121_to_1280x720_c15", lambda: geometry.scores_to_image(low))
    pixels = rng.integers(0, 256, (720, 1280, 3), dtype=np.uint8)
    frame = ImageFrame(0, "camera", pixels, "rgb8", "rgb8")
    report("prepare_image_1280x720_to_849x481", lambda: prepare_image(frame, spec))
    for count in (300, 2000):
        print(f"nms_{count}_boxes_3_classes: {_nms_ms(rng, count, repeats):.2f} ms")


def _nms_ms(rng: np.random.Generator, count: int, repeats: int) -> float:
    centres = rng.uniform(0, 800, (count, 2)).astype(np.float32)
    sizes = rng.uniform(10, 80, (count, 2)).astype(np.float32)
    boxes = np.concatenate([centres, centres + sizes], axis=1)
    scores = rng.random(count).astype(np.float32)
    classes = rng.integers(0, 3, count).astype(np.int64)
    return best_ms(
        lambda: nms(boxes, scores, classes, settings=PostprocessSpec()),  # IoU 0.45, 100 boxes
        repeats,
        warm_up=True,
    )


#: The paper's Table I (Bultmann et al. 2021): model, input, device, inference time.
PAPER_TABLE_I = {
    "rgb_segmentation": "DeepLabv3+ MobileNetV3 849x481, EdgeTPU 40.5 ms, iGPU 50.0 ms",
    "rgb_detection": "MobileDet 848x480, EdgeTPU 17.5 ms, iGPU 24.0 ms",
    "thermal_detection": "MobileDet 640x512, EdgeTPU 12.0 ms, iGPU 18.0 ms",
    "lidar_segmentation": "SalsaNext 64x512, iGPU 32.0 ms (no EdgeTPU)",
}


def _bench_bundled(runs: int, rng: np.random.Generator) -> None:
    """The bundled models of both sets on sensor-sized inputs, with the default
    RuntimeConfig and with 2 threads."""
    for row in list_models():
        if row.source != "bundled" or row.problem is not None:
            continue
        role = Path(row.manifest_path).parent.name  # bundled/<set>/<role>/manifest.yaml
        for label, config in (
            (f"{row.model_set}_{role}", RuntimeConfig()),
            (f"{row.model_set}_{role}_2_threads", RuntimeConfig(intra_op_num_threads=2)),
        ):
            _bench_model(Path(row.manifest_path), label, config, runs, rng, rgb_size=(848, 480))
        paper = PAPER_TABLE_I.get(role)
        if paper:
            print(f"{row.model_set}_{role}_paper_table_i: {paper}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", type=Path, help="manifests or .onnx files to time")
    parser.add_argument("--threads", type=int, default=2, help="onnxruntime intra-op threads")
    parser.add_argument("--runs", type=int, default=10, help="timed runs per figure")
    args = parser.parse_args()
    config = RuntimeConfig(intra_op_num_threads=args.threads)
    rng = np.random.default_rng(0)

    found = [Path(m.manifest_path) for m in list_models() if m.problem is None]
    for path in [*args.models, *found]:
        report = check_model(path, config, runs=args.runs)
        print(f"{report.name}_inference: {report.inference.median_ms:.2f} ms")
        print(f"{report.name}_end_to_end: {report.end_to_end.median_ms:.2f} ms")
    if found:
        _bench_bundled(args.runs, rng)

    if not args.models and not found:
        try:
            import onnx
        except ImportError:
            print(
                "note: no models given or bundled, and `onnx` is not installed to build "
                "synthetic ones; timing the processing steps only",
                file=sys.stderr,
            )
        else:
            with tempfile.TemporaryDirectory(prefix="semfuse_bench_models_") as tmp:
                for label, path in _synthetic_models(onnx, Path(tmp)).items():
                    _bench_model(path, label, config, args.runs, rng)

    _bench_steps(rng, args.runs)


if __name__ == "__main__":
    main()
