"""Export EdgeNets' ESPNetv2 Cityscapes weights to ONNX and measure the exports.

``export`` loads ``../shared/models/espnetv2_s_2.0_city_1024x512.pth`` strictly into
:class:`espnetv2.net.ESPNetv2Seg`, exports it (opset 17, fixed input ``--size``, output the
20 logits at 1/2 resolution) to ``--out`` and prints the largest difference between
onnxruntime and torch on a random input.

``measure`` exports each of ``--sizes`` beside a copy of the bundled manifest with that
input size and, for each, prints:

* agreement: the share of the Cityscapes sample's pixels (``cityscapes_segmentation.bmp``,
  513 x 513, letterboxed into the input) whose argmax over the model's 20 classes equals
  the reference mask's trainId, and the same in the fused classes (the protocol of the
  DeepLab test in ``tests/models/test_models_litert.py``);
* latency: onnxruntime with 1 and 2 intra-op threads, median of ``--runs``, of the graph
  alone and of ``predict`` end to end on a 424 x 238 frame (a 16:9 camera at the 424 px
  working width, scaled up to the input), beside the bundled DeepLab's (two LiteRT tiles)
  measured in the same run, with the load average.

Example::

    python scripts/export_espnetv2.py export --size 432x240 \\
        --out semfuse_cli/models/bundled/real/rgb_segmentation/model.onnx
    python scripts/export_espnetv2.py measure --sizes 432x240,640x352,768x432,1024x576
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import BUNDLED_DIR, RuntimeConfig, SegmentationModel, load_model
from semfuse_cli.models.catalog import bundled_alternatives
from semfuse_cli.models.preprocess import prepare_image

sys.path.insert(0, str(Path(__file__).resolve().parent))
from espnetv2.evaluate import cityscapes_agreement
from espnetv2.net import ESPNetv2Seg, for_export
from training.common import export_onnx
from training.timing import median_ms

SHARED = Path(__file__).resolve().parents[2] / "shared" / "models"
WEIGHTS = SHARED / "espnetv2_s_2.0_city_1024x512.pth"
BUNDLED = BUNDLED_DIR / "real" / "rgb_segmentation"
DEEPLAB = bundled_alternatives("rgb_segmentation", "real")["deeplab"]
WORKING = (424, 238)  # a 16:9 camera at the pipeline's working width


def load_net(weights: Path = WEIGHTS) -> ESPNetv2Seg:
    """The network with EdgeNets' state dict, every tensor matched (``strict=True``)."""
    net = ESPNetv2Seg().eval()
    net.load_state_dict(torch.load(weights, map_location="cpu"), strict=True)
    return net


def export(net: ESPNetv2Seg, width: int, height: int, out: Path) -> float:
    """Export ``net`` for a ``width x height`` input; the onnxruntime-torch max abs diff."""
    example = torch.zeros(1, 3, height, width)
    return export_onnx(for_export(net), example, out, "image", "logits")


def variant(directory: Path, net: ESPNetv2Seg, width: int, height: int) -> tuple[Path, float]:
    """A manifest and ONNX in ``directory`` like the bundled ones at another input size."""
    diff = export(net, width, height, directory / "model.onnx")
    text = (BUNDLED / "manifest.yaml").read_text()
    text = re.sub(r"(?m)^  width: \d+$", f"  width: {width}", text)
    text = re.sub(r"(?m)^  height: \d+$", f"  height: {height}", text)
    (directory / "manifest.yaml").write_text(text)
    return directory / "manifest.yaml", diff


def latency(manifest: Path, threads: int, runs: int) -> tuple[float, float]:
    """Median ms of the graph alone and of ``predict`` on a working-size frame."""
    model = load_model(manifest, RuntimeConfig(intra_op_num_threads=threads))
    assert isinstance(model, SegmentationModel)
    rng = np.random.default_rng(0)
    pixels = rng.integers(0, 256, size=(WORKING[1], WORKING[0], 3), dtype=np.uint8)
    frame = ImageFrame(0, "camera", pixels, "rgb8", "rgb8")
    if model.spec.resize == "tile":  # the graph alone on one tile
        shape = tuple(int(d or 1) for d in model.session.inputs[0].shape)
        tensor = rng.integers(0, 256, size=shape, dtype=np.uint8)
    else:
        tensor = prepare_image(frame, model.spec).tensor
    graph = median_ms(lambda: model.run(tensor), runs, warmup=1)
    return graph, median_ms(lambda: model.predict(frame), runs, warmup=1)


def measure(sizes: list[tuple[int, int]], runs: int) -> None:
    net = load_net()
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    print("| input | onnx max abs diff | agree, 20 classes | agree, fused |", end="")
    print(" graph 1 thr | predict 1 thr | graph 2 thr | predict 2 thr |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for width, height in sizes:
            directory = Path(tmp) / f"{width}x{height}"
            directory.mkdir()
            manifest, diff = variant(directory, net, width, height)
            model = load_model(manifest, RuntimeConfig(intra_op_num_threads=2))
            assert isinstance(model, SegmentationModel)
            own, fused = (100.0 * v for v in cityscapes_agreement(model, SHARED))
            times = [t for n in (1, 2) for t in latency(manifest, n, runs)]
            cells = " | ".join(f"{t:.1f}" for t in times)
            print(f"| {width} x {height} | {diff:.1e} | {own:.1f} % | {fused:.1f} % | {cells} |")
            deeplab = [t for n in (1, 2) for t in latency(DEEPLAB, n, runs)]
            cells = " | ".join(f"{t:.1f}" for t in deeplab)
            print(f"| DeepLab (graph: 1 of its 2 tiles), same run | | | | {cells} |", flush=True)
            shutil.rmtree(directory)
    print(f"load average after: {os.getloadavg()[0]:.1f}")


def size(text: str) -> tuple[int, int]:
    width, height = (int(v) for v in text.lower().split("x"))
    if width % 16 or height % 16:
        raise argparse.ArgumentTypeError(
            f"{text}: width and height must be multiples of 16 (the decoder doubles each level)"
        )
    return width, height


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    one = sub.add_parser("export", help="export one input size")
    one.add_argument("--size", type=size, default=(432, 240))
    one.add_argument("--out", type=Path, default=BUNDLED / "model.onnx")
    many = sub.add_parser("measure", help="agreement and latency per input size")
    many.add_argument("--sizes", default="432x240,640x352,768x432,1024x576")
    many.add_argument("--runs", type=int, default=30)
    args = parser.parse_args()
    if args.command == "export":
        diff = export(load_net(), args.size[0], args.size[1], args.out)
        print(f"{args.out}: {args.out.stat().st_size} bytes; onnxruntime vs torch {diff:.2e}")
    else:
        measure([size(s) for s in args.sizes.split(",")], args.runs)


if __name__ == "__main__":
    main()
