name: hituav_thermal_yolox
role: detection
description: "YOLOX-nano thermal detector fine-tuned on HIT-UAV (real UAV thermal, 8-bit):
  person, car (incl. other vehicles), bicycle; 16-bit raw frames go through the AGC first"
input:
  name: image
  width: 640
  height: 512
  layout: nchw
  channels: 1
  dtype: float32
  pixel_scale: 1.0
  mean: [0.0]
  std: [1.0]
  resize: resize
  interpolation: linear
  agc: {method: plateau, tail_rejection: 0.005, plateau: 0.07, linear_percent: 0.2}
decoder:
  name: yolox
  params: {output: output, strides: [8, 16, 32], decoded: false}
label_map: detection3
license: Apache-2.0
attribution: "semfuse developers: YOLOX-nano (Megvii, COCO weights) fine-tuned on HIT-UAV
  (Suo et al., Scientific Data 10, 227, 2023; CC BY 4.0) by scripts/train_thermal_real.py"
postprocess:
  score_threshold: 0.3
  nms_iou_threshold: 0.5
  max_detections: 300
