"""Measure the real set's third-party and re-used models and write their model cards.

For each model in ``semfuse_cli/models/bundled/real/`` other than the thermal detector
(``scripts/train_thermal_real.py`` writes that card), this measures what can be measured
here and writes ``MODEL_CARD.md`` beside the manifest:

* ``rgb_segmentation_deeplab`` (DeepLab MobileNet-EdgeTPU, Cityscapes; the ``deeplab``
  alternative of ``rgb_segmentation``): pixel agreement with the
  reference mask of ``../shared/models/cityscapes_segmentation.bmp``, in the model's 19
  classes and in the fused classes; latency.
* ``rgb_detection`` (YOLOX-nano, COCO): the boxes found on the same image; latency.
* ``lidar_segmentation`` (the sim network with a reliability prior): the prior's
  measurement (``scripts/measure_lidar_reliability.py``); latency.

Latency: ``semfuse models check`` on this machine, 2 onnxruntime/LiteRT threads, median of
``--runs`` runs after warm-up, of the graph alone and of ``predict`` end to end.

Example::

    python scripts/real_model_cards.py --runs 30
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Literal

import numpy as np

from semfuse_cli.frames import ImageFrame
from semfuse_cli.models import (
    BUNDLED_DIR,
    DetectionModel,
    LidarSegmentationModel,
    RuntimeConfig,
    SegmentationModel,
    check_model,
    load_model,
)
from semfuse_cli.models.catalog import bundled_alternatives
from semfuse_cli.taxonomy import load_taxonomy

sys.path.insert(0, str(Path(__file__).resolve().parent))
from espnetv2.evaluate import cityscapes_agreement, cityscapes_frame
from measure_lidar_reliability import counts
from training.timing import median_ms

REAL_SET = BUNDLED_DIR / "real"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "models"
RUNTIME = RuntimeConfig(intra_op_num_threads=2)
ROLES = ("rgb_segmentation", "rgb_detection", "lidar_segmentation")


def folder(role: str) -> Path:
    """The folder of each role's card: the DeepLab is the real set's ``deeplab``
    alternative, the others are the set's defaults."""
    if role == "rgb_segmentation":
        return bundled_alternatives(role, "real")["deeplab"].parent
    return REAL_SET / role


def load() -> str:
    """The machine's 1-minute load average, where other work shared it."""
    busy = os.getloadavg()[0]
    return f"; load average {busy:.0f} while measured" if busy > 2.5 else ""


def latency_rows(role: str, runs: int) -> str:
    report = check_model(folder(role) / "manifest.yaml", RUNTIME, runs=runs)
    return (
        "| what | median ms |\n|---|---:|\n"
        f"| graph alone | {report.inference.median_ms:.1f} |\n"
        f"| `predict` end to end (`semfuse models check`'s noise input at the model's size) "
        f"| {report.end_to_end.median_ms:.1f} |\n"
    )


def segmentation_card(runs: int) -> str:
    model = load_model(folder("rgb_segmentation") / "manifest.yaml", RUNTIME)
    assert isinstance(model, SegmentationModel)
    own_agree, fused_agree = (100.0 * v for v in cityscapes_agreement(model, SHARED))
    return f"""# Model card: `deeplab_edgetpu_cityscapes` (real set, RGB segmentation)

DeepLab v3 with a MobileNet-EdgeTPU (slim) backbone, trained on Cityscapes by Google and
quantized to uint8 for the EdgeTPU: the model family the paper ran (Sec. III-B). Bundled
unchanged from google-coral/test_data @ 104342d2 (`model.tflite`, Apache-2.0, `LICENSE`).

## How semfuse runs it

- Runtime: LiteRT (`runtime: litert`), XNNPACK on the CPU. The graph ends in an `ArgMax`;
  the manifest's `outputs` makes the logits before it (`logits/semantic/BiasAdd`, 33 x 33 x
  19, 1/16 of the input) the graph's output, and the operators after them are dropped.
- Input: 513 x 513 uint8 RGB, in tiles (`resize: tile`): the frame is scaled to height 513
  and overlapping 513 x 513 tiles cover its width (two for a 16:9 frame), their scores
  averaged where they overlap. A letterbox would shrink a 16:9 frame to 513 x 289; on the
  nuScenes sample's six cameras (`python scripts/measure_input_fit.py --role
  rgb_segmentation --segmenter deeplab`, real set, 424 px working width, detector in
  tiles) tiles paint 56.0 % of the camera-visible LiDAR points in pedestrian boxes person
  against 41.3 % for the letterbox, cars 81.0 against 88.6 %, and at most 1.0 % of the
  points outside every box person or car in either mode: tiles, for twice the inference.
- Output: the dequantized logits, soft-maxed (temperature 1), resampled from the graph's
  align-corners grid (TensorFlow's `align_corners=True`) onto semfuse's half-pixel grid and
  scaled to the working resolution: 1.5 points more agreement than a plain resize.
- Classes: Cityscapes' 19 trainIds (`cityscapes` label map): wall and fence become barrier,
  traffic lights and signs traffic_sign, rider person, bus and train truck, motorcycle
  bicycle; 13 fused classes in all (no water, other_object).

## Accuracy on the Cityscapes sample (513 x 513, `../shared/models`)

| classes | pixels agreeing with the reference mask |
|---|---:|
| the model's 19 | {own_agree:.1f} % |
| fused (both mapped) | {fused_agree:.1f} % |

## Latency (this 2-core machine, 2 threads, median of {runs}{load()})

{latency_rows("rgb_segmentation", runs)}
Reproduce: `python scripts/real_model_cards.py --runs {runs}`.
"""


def frame_latency_ms(
    model: DetectionModel, resize: Literal["tile", "letterbox"], runs: int
) -> float:
    """Median ``predict`` time of ``model`` with ``input.resize: resize`` on a 424 x 238
    frame (a 16:9 camera at the 424 px working width)."""
    spec = dataclasses.replace(model.manifest.image_input, resize=resize)
    manifest = dataclasses.replace(model.manifest, input=spec)
    variant = DetectionModel(
        manifest, model.session, model.class_mapping, model.decoder, model.taxonomy
    )
    pixels = np.random.default_rng(0).integers(0, 256, size=(238, 424, 3), dtype=np.uint8)
    frame = ImageFrame(0, "camera", pixels, "rgb8", "rgb8")
    return median_ms(lambda: variant.predict(frame), runs, warmup=1)


def _cityscapes_boxes(model: DetectionModel) -> str:
    """The detector's boxes on the Cityscapes sample, as table rows."""
    frame, _ = cityscapes_frame(SHARED)
    dets = model.predict(frame)
    names = load_taxonomy().names
    return "\n".join(
        f"| {names[c]} | {s:.2f} | {', '.join(f'{v:.0f}' for v in b)} |"
        for b, c, s in zip(dets.boxes, dets.class_ids, dets.scores, strict=True)
    )


def detection_card(runs: int) -> str:
    model = load_model(REAL_SET / "rgb_detection" / "manifest.yaml", RUNTIME)
    assert isinstance(model, DetectionModel)
    found = _cityscapes_boxes(model)
    tiled = frame_latency_ms(model, "tile", runs)
    boxed = frame_latency_ms(model, "letterbox", runs)
    return f"""# Model card: `yolox_nano_coco` (real set, RGB detection)

YOLOX-nano (Megvii; Ge et al., "YOLOX: Exceeding YOLO Series in 2021"), 0.9 M parameters,
trained on COCO's 80 categories; the ONNX export of Bigisland1729/object-detection-models @
7f3f2fa3 (`model.onnx`, YOLOX is Apache-2.0, `LICENSE`). The paper's RGB detector was a
MobileDet on COCO; YOLOX-nano plays that part.

## How semfuse runs it

- Input: 416 x 416 BGR, 0-255 floats, in tiles (`resize: tile`): the frame is scaled to
  height 416 and overlapping 416 x 416 tiles cover its width (two for a 16:9 frame); each
  tile's boxes return to the frame and the NMS merges an object found in both tiles. A
  letterbox would shrink a 16:9 frame to 416 x 234, where a pedestrian at 13-17 m of the
  nuScenes sample is 25-35 px tall and scores 0.15-0.23; in tiles the same people score
  0.4-0.8.
- Decoder: the built-in `yolox` (grid and strides 8/16/32, score = objectness x class
  score, class-wise NMS at IoU 0.45), score threshold 0.3 (YOLOX's own demo default). The
  fusion weighs a box by its score (Eq. 3), so weaker boxes add little: at 0.2 the nuScenes
  figures below do not change.
- Classes (`coco_detection` label map): person, bicycle, car; motorcycle -> bicycle; bus
  and truck -> truck. The other 74 categories map to unlabeled and their detections are
  dropped. `semfuse models list --details` prints the whole mapping.

## On the nuScenes sample (`../shared/real/nuscenes_sample.mcap`, six cameras)

Real set, DeepLab segmenter, 424 px width: visible LiDAR points in pedestrian and car boxes
painted with the box's class, visible points outside every box painted person or car
(`python scripts/measure_input_fit.py --role rgb_detection --segmenter deeplab`):

| input | pedestrian | car | outside: person | outside: car |
|---|---:|---:|---:|---:|
| tiles (bundled) | 56.0 % | 81.0 % | 0.4 % | 0.6 % |
| letterbox | 42.2 % | 79.7 % | 0.4 % | 0.6 % |

Every pedestrian point a box's foreground reaches is painted person (40 of 40); the rest
are people the detector does not find at any scale tried (under umbrellas, in a dark
doorway, heads above barriers at 35-65 m) or points the occlusion test hides
(`python scripts/diagnose_nuscenes_painting.py RUN`).

## On the Cityscapes sample (`../shared/models/cityscapes_segmentation.bmp`)

| class | score | box x0, y0, x1, y1 (px) |
|---|---:|---|
{found}

No COCO data is here to measure AP; upstream reports 25.8 COCO mAP for YOLOX-nano at 416.

## Latency (this 2-core machine, 2 threads, median of {runs}{load()})

{latency_rows("rgb_detection", runs)}| `predict`, 424 x 238 frame in tiles (2 runs) | {tiled:.1f} |
| `predict`, 424 x 238 frame letterboxed | {boxed:.1f} |

Reproduce: `python scripts/real_model_cards.py --only rgb_detection --runs {runs}`.
"""


def lidar_card(runs: int) -> str:
    taxonomy = load_taxonomy()
    model = load_model(REAL_SET / "lidar_segmentation" / "manifest.yaml", RUNTIME)
    assert isinstance(model, LidarSegmentationModel) and model.reliability is not None
    sim = load_model(BUNDLED_DIR / "sim" / "lidar_segmentation" / "manifest.yaml")
    assert isinstance(sim, LidarSegmentationModel)
    predicted, correct, used = counts(sim, taxonomy)
    rows = "\n".join(
        f"| {name} | {predicted[c]} | {100 * correct[c] / predicted[c]:.1f} % | "
        f"{model.reliability.values[c]:.2f} |"
        if predicted[c]
        else f"| {name} | 0 | - | {model.reliability.values[c]:.2f} |"
        for c, name in enumerate(taxonomy.names)
    )
    return f"""# Model card: `lidar_segmentation_sim_on_real` (real set, LiDAR segmentation)

No LiDAR network trained on real data could be bundled (`../shared/models/README.md`). The
real set runs the sim set's range-image network (trained on semfuse's simulated HDL-64,
`../../sim/lidar_segmentation/MODEL_CARD.md`) with a **reliability prior**: per fused class,
how often its prediction of that class is right on real scans. A prediction of class `c` is
read as right with probability `r_c`, otherwise uninformative
(`semfuse_cli/models/reliability.py`): `q_k = r_k p_k + (1 - sum_c r_c p_c) / C`.

So on real data its guesses do not become confident labels: a point no camera sees keeps a
high entropy, and classes the network cannot tell apart on real scans (person, car) are not
asserted by the LiDAR alone. `semfuse adapt` trains a network on your own flights and
writes its own prior.

## The prior, measured

Truth: {"; ".join(used)}. `r_c` is the precision shrunk by a pseudo-count of 200 points
(`r_c = correct_c / (predicted_c + 200)`); classes never predicted get 0.

| class | points predicted | precision | r_c |
|---|---:|---:|---:|
{rows}

Reproduce: `python scripts/measure_lidar_reliability.py --model
semfuse_cli/models/bundled/sim/lidar_segmentation/manifest.yaml --write
semfuse_cli/models/bundled/real/lidar_segmentation/manifest.yaml`.

## Latency (this 2-core machine, 2 threads, median of {runs}{load()})

{latency_rows("lidar_segmentation", runs)}
Reproduce: `python scripts/real_model_cards.py --runs {runs}`.
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--only", choices=ROLES, default=None, help="write this card alone")
    args = parser.parse_args()
    for role, card in (
        ("rgb_segmentation", segmentation_card),
        ("rgb_detection", detection_card),
        ("lidar_segmentation", lidar_card),
    ):
        if args.only not in (None, role):
            continue
        path = folder(role) / "MODEL_CARD.md"
        path.write_text(card(args.runs))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
