# HIT-UAV high-altitude infrared (thermal) UAV dataset classes -> semfuse fused classes.
# Ids as in the dataset's YOLO labels: 0 Person, 1 Car, 2 Bicycle, 3 OtherVehicle, 4 DontCare.
source: hit_uav
description: "HIT-UAV thermal detection class ids 0..4"
reference: "https://github.com/suojiashun/HIT-UAV-Infrared-Thermal-Dataset"

labels:  # source id -> source class name, as the source dataset spells it
  0: "Person"
  1: "Car"
  2: "Bicycle"
  3: "OtherVehicle"
  4: "DontCare"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0: person     # Person
  1: car        # Car
  2: bicycle    # Bicycle
  3: truck      # OtherVehicle -- vans, trucks and other vehicles that are not cars
  4: unlabeled  # DontCare -- ambiguous regions, ignored
