# Teledyne FLIR ADAS thermal dataset categories -> semfuse fused classes.
# Ids are the category_id of the v2 release (coco.json, 15 annotated classes); v1 (2018)
# used 1 person, 2 bicycle, 3 car, 18 dog, 91 other vehicle: 1..3 agree with v2 and its
# other two ids are listed as their own rows. aliases give the v1 and long spellings.
source: flir_adas
description: "FLIR ADAS thermal detection category_id (v2 ids, plus v1's 18 and 91)"
reference: "https://www.flir.com/oem/adas/adas-dataset-form/ (FLIR ADAS v1 ReadMe, v2 coco.json)"

labels:  # source id -> source class name, as the source dataset spells it
  1:  "person"
  2:  "bike"
  3:  "car"
  4:  "motor"
  6:  "bus"
  7:  "train"
  8:  "truck"
  10: "light"
  11: "hydrant"
  12: "sign"
  17: "dog"
  18: "dog (v1)"
  37: "skateboard"
  73: "stroller"
  77: "scooter"
  79: "other vehicle"
  91: "other vehicle (v1)"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  1:  person        # person -- v1 and v2
  2:  bicycle       # bike -- v1 'bicycle' (bicycles and motorcycles)
  3:  car           # car -- v1 and v2
  4:  bicycle       # motor -- motorcycles: two-wheeler
  6:  truck         # bus -- large vehicle
  7:  truck         # train -- large vehicle
  8:  truck         # truck
  10: traffic_sign  # light -- traffic lights
  11: other_object  # hydrant -- fire hydrants
  12: traffic_sign  # sign -- traffic signs
  17: other_object  # dog -- animal
  18: other_object  # dog (v1) -- v1 id of dog; animal
  37: other_object  # skateboard
  73: other_object  # stroller
  77: bicycle       # scooter -- two-wheeler
  79: truck         # other vehicle -- large vehicles
  91: truck         # other vehicle (v1) -- v1: large trucks, boats and trailers

aliases:  # other spellings of a source class -> source id
  "bicycle":       2
  "motorcycle":    4
  "traffic light": 10
  "fire hydrant":  11
  "traffic sign":  12
  "other_vehicle": 79
