# Cityscapes semantic segmentation training ids (the 19 evaluated classes, trainId 0..18)
# -> semfuse fused classes. Segmentation networks trained on Cityscapes output one logit per
# trainId in this order (DeepLab's cityscapes models among them).
source: cityscapes
description: "Cityscapes trainIds 0..18 (the 19 evaluated classes)"
reference: "https://github.com/mcordts/cityscapesScripts/blob/master/cityscapesscripts/helpers/labels.py"

labels:  # source id -> source class name, as the source dataset spells it
  0: "road"
  1: "sidewalk"
  2: "building"
  3: "wall"
  4: "fence"
  5: "pole"
  6: "traffic light"
  7: "traffic sign"
  8: "vegetation"
  9: "terrain"
  10: "sky"
  11: "person"
  12: "rider"
  13: "car"
  14: "truck"
  15: "bus"
  16: "train"
  17: "motorcycle"
  18: "bicycle"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0: road
  1: sidewalk
  2: building
  3: barrier        # wall
  4: barrier        # fence
  5: pole
  6: traffic_sign   # traffic light
  7: traffic_sign
  8: vegetation
  9: terrain
  10: sky
  11: person
  12: person        # rider -- the person on a two-wheeler
  13: car
  14: truck
  15: truck         # bus -- large vehicle
  16: truck         # train -- large vehicle
  17: bicycle       # motorcycle -- two-wheeler
  18: bicycle
