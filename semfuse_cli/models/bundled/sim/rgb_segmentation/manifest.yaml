name: rgb_segmentation
role: image_segmentation
description: "DeepLabv3+-lite (MobileNet-style depthwise-separable encoder, ASPP-lite, stride-4
  skip decoder), trained on semfuse's simulator; 15 fused classes; logits at 1/4 resolution"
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
  name: segmentation_logits
  params: {output: logits}
label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: pole, 5: traffic_sign, 6: vegetation, 7: terrain, 8: sky, 9: person, 10: bicycle, 11: car, 12: truck, 13: water, 14: other_object}
license: BSD-3-Clause
attribution: "semfuse developers; trained on semfuse's own simulator by scripts/train_models.py"
