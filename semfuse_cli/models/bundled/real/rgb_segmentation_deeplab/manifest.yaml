name: deeplab_edgetpu_cityscapes
role: image_segmentation
description: "DeepLab v3 with a MobileNet-EdgeTPU (slim) backbone, trained on Cityscapes by
  Google (uint8-quantized TFLite, the family the paper ran on its EdgeTPU); 19 Cityscapes
  classes; the logits before the graph's ArgMax, at 1/16 resolution"
model: model.tflite
runtime: litert
outputs: ["logits/semantic/BiasAdd;logits/semantic/Conv2D;logits/semantic/biases1"]
input:
  width: 513
  height: 513
  layout: nhwc
  channels: 3
  color_order: rgb
  dtype: uint8
  resize: tile
  pad_value: 0
  interpolation: linear
decoder:
  name: segmentation_logits
  params: {layout: nhwc, align_corners: true, temperature: 1.0}
label_map: cityscapes
num_classes: 19
license: Apache-2.0
attribution: "Google: DeepLab v3 with a MobileNet-EdgeTPU (slim) backbone, trained on Cityscapes,
  uint8-quantized; google-coral/test_data @ 104342d2"
