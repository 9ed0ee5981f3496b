name: espnetv2_cityscapes
role: image_segmentation
description: "ESPNetv2 (s = 2.0) trained on Cityscapes by Mehta et al. (EdgeNets), fully
  convolutional, fp32 ONNX; 19 Cityscapes classes and void; the logits at 1/2 resolution,
  before the network's final resize"
model: model.onnx
input:
  name: image
  width: 432
  height: 240
  layout: nchw
  channels: 3
  color_order: rgb
  dtype: float32
  pixel_scale: 0.00392156862745098
  mean: [0.485, 0.456, 0.406]
  std: [0.229, 0.224, 0.225]
  resize: letterbox
  pad_value: 0
  interpolation: linear
decoder:
  name: segmentation_logits
  params: {output: logits, align_corners: true, temperature: 1.0}
# Cityscapes' trainIds as the `cityscapes` label map maps them; 19 is EdgeNets' void class.
label_map: {0: road, 1: sidewalk, 2: building, 3: barrier, 4: barrier, 5: pole, 6: traffic_sign, 7: traffic_sign, 8: vegetation, 9: terrain, 10: sky, 11: person, 12: person, 13: car, 14: truck, 15: truck, 16: truck, 17: bicycle, 18: bicycle, 19: unlabeled}
num_classes: 20
license: MIT
attribution: "Sachin Mehta et al.: ESPNetv2 (CVPR 2019), s = 2.0, trained on Cityscapes at
  1024 x 512; sacmehta/EdgeNets @ 2b232d3f, architecture written out in
  scripts/espnetv2/net.py and exported to ONNX by scripts/export_espnetv2.py"
