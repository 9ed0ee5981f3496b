name: lidar_segmentation_sim_on_real
role: lidar_segmentation
model: ../../sim/lidar_segmentation/model.onnx
description: "The sim set's SalsaNext-lite range-image segmenter (trained on the simulator's
  car-mounted HDL-64; no real-data LiDAR network is bundled), with the reliability prior
  measured on real scans, so its guesses on real data stay uncertain; semfuse adapt trains
  a better one on your flights"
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
reliability: {default: 0.00, road: 0.33, sidewalk: 0.33, building: 0.41, barrier: 0.00, pole: 0.11, traffic_sign: 0.25, vegetation: 0.83, terrain: 0.62, person: 0.00, bicycle: 0.00, car: 0.05, truck: 0.00, other_object: 0.00}
license: BSD-3-Clause
attribution: "semfuse developers; the sim set's network (semfuse's simulator), reliability
  measured on SemanticKITTI (CC BY-NC-SA 4.0) and nuScenes (CC BY-NC-SA 4.0) scans by
  scripts/measure_lidar_reliability.py"
