name: yolox_nano_coco
role: detection
description: "YOLOX-nano (Megvii), trained on COCO's 80 categories; the real set keeps person,
  bicycle, motorcycle, car, bus and truck (coco_detection label map); raw grid output,
  decoded here"
input:
  name: images
  width: 416
  height: 416
  layout: nchw
  channels: 3
  color_order: bgr
  dtype: float32
  pixel_scale: 1.0
  mean: [0.0, 0.0, 0.0]
  std: [1.0, 1.0, 1.0]
  resize: tile
  pad_value: 114
  interpolation: linear
decoder:
  name: yolox
  params: {output: output, strides: [8, 16, 32]}
label_map: coco_detection
num_classes: 80
postprocess:
  score_threshold: 0.3
  nms_iou_threshold: 0.45
  max_detections: 100
license: Apache-2.0
attribution: "Megvii: YOLOX-nano (Ge et al., YOLOX: Exceeding YOLO Series in 2021), trained on
  COCO; ONNX export from Bigisland1729/object-detection-models @ 7f3f2fa3"
