name: rgb_detection
role: detection
description: "SSD/MobileDet-style single-shot RGB detector: depthwise-separable encoder,
  FPN-lite, one default box per cell at strides 8/16; person, vehicle, bicycle"
input:
  name: image
  width: 320
  height: 192
  layout: nchw
  channels: 3
  color_order: rgb
  dtype: float32
  pixel_scale: 0.00392156862745098
  mean: [0.5, 0.5, 0.5]
  std: [0.25, 0.25, 0.25]
  resize: resize
  interpolation: linear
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
