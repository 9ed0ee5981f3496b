name: lidar_segmentation
role: lidar_segmentation
description: "SalsaNext-lite range-image segmenter (residual dilated context blocks, two
  down/up stages with skips), trained on the simulator's car-mounted HDL-64 (ground-vehicle
  domain); mean/std below are the car training data's; adapt z and intensity on a UAV"
input:
  name: range_image
  width: 512
  height: 64
  layout: nchw
  channels: [range, x, y, z, intensity]
  dtype: float32
  mean: [10.9018, 0.0696342, 0.0946624, -1.27072, 352.861]
  std: [10.366, 11.1051, 10.0429, 0.701713, 1446.8]
  adapt_normalization: true
  adapt_channels: [z, intensity]
decoder:
  name: segmentation_logits
  params: {output: logits}
label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: pole, 5: traffic_sign, 6: vegetation, 7: terrain, 8: sky, 9: person, 10: bicycle, 11: car, 12: truck, 13: water, 14: other_object}
license: BSD-3-Clause
attribution: "semfuse developers; trained on semfuse's own simulator by scripts/train_models.py"
