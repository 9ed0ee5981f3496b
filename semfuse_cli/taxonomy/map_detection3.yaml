# The 3-class detection label set of the paper's RGB (COCO) and thermal (FLIR ADAS)
# detectors and of semfuse's bundled detectors: person, vehicle, bicycle.
source: detection3
description: "semfuse bundled detectors: 0 person, 1 vehicle, 2 bicycle"
reference: "Bultmann et al., ECMR 2021, Sec. III-B"

labels:  # source id -> source class name, as the source dataset spells it
  0: "person"
  1: "vehicle"
  2: "bicycle"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0: person   # person
  1: car      # vehicle -- vehicle detections count as car
  2: bicycle  # bicycle
