# SemanticKITTI 19-class training ids (+ 0 unlabeled) -> semfuse fused classes.
# These are the output classes of models trained on SemanticKITTI (SalsaNext, RangeNet++):
# semantic-kitti.yaml `learning_map_inv` / `learning_ignore`, id 0 is ignored.
source: semantickitti_train
description: "SemanticKITTI training ids 0..19 (learning_map targets; 0 = ignored)"
reference: "https://github.com/PRBonn/semantic-kitti-api/blob/master/config/semantic-kitti.yaml"

labels:  # source id -> source class name, as the source dataset spells it
  0:  "unlabeled"
  1:  "car"
  2:  "bicycle"
  3:  "motorcycle"
  4:  "truck"
  5:  "other-vehicle"
  6:  "person"
  7:  "bicyclist"
  8:  "motorcyclist"
  9:  "road"
  10: "parking"
  11: "sidewalk"
  12: "other-ground"
  13: "building"
  14: "fence"
  15: "vegetation"
  16: "trunk"
  17: "terrain"
  18: "pole"
  19: "traffic-sign"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0:  unlabeled     # unlabeled -- also outlier, other-structure, other-object
  1:  car           # car -- incl. moving-car
  2:  bicycle       # bicycle
  3:  bicycle       # motorcycle -- two-wheeler
  4:  truck         # truck -- incl. moving-truck
  5:  truck         # other-vehicle -- bus, on-rails, other-vehicle and their moving classes
  6:  person        # person -- incl. moving-person
  7:  person        # bicyclist -- riders count as person
  8:  person        # motorcyclist -- riders count as person
  9:  road          # road -- incl. lane-marking
  10: road          # parking
  11: sidewalk      # sidewalk
  12: terrain       # other-ground
  13: building      # building
  14: barrier       # fence
  15: vegetation    # vegetation
  16: vegetation    # trunk
  17: terrain       # terrain
  18: pole          # pole
  19: traffic_sign  # traffic-sign
