name: thermal_detection
role: detection
description: "SSD/MobileDet-style single-shot thermal (8-bit after the runtime's AGC) detector: depthwise-separable encoder,
  FPN-lite, one default box per cell at strides 8/16; person, vehicle, bicycle"
input:
  name: image
  width: 320
  height: 256
  layout: nchw
  channels: 1
  dtype: float32
  pixel_scale: 0.00392156862745098
  mean: [0.5]
  std: [0.25]
  resize: resize
  interpolation: linear
  agc: {method: plateau, tail_rejection: 0.005, plateau: 0.07, linear_percent: 0.2}
decoder:
  name: yolov8
  params: {output: detections, normalized: false}
label_map: detection3
license: BSD-3-Clause
attribution: "semfuse developers; trained on semfuse's own simulator by scripts/train_models.py"
postprocess:
  score_threshold: 0.35
  nms_iou_threshold: 0.5
  max_detections: 100
