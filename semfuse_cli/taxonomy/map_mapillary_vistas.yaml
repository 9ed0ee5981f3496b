# Mapillary Vistas v1.2 semantic classes -> semfuse fused classes.
# Ids 0..65 in the order of the dataset's config.json (v1.2, 66 classes, 65 = Unlabeled);
# names are its `readable` names, aliases its machine `name`s (e.g. human--rider--bicyclist).
source: mapillary_vistas
description: "Mapillary Vistas Dataset v1.2 semantic segmentation ids 0..65"
reference: "https://www.mapillary.com/dataset/vistas (config.json of the v1.2 release)"

labels:  # source id -> source class name, as the source dataset spells it
  0:  "Bird"
  1:  "Ground Animal"
  2:  "Curb"
  3:  "Fence"
  4:  "Guard Rail"
  5:  "Barrier"
  6:  "Wall"
  7:  "Bike Lane"
  8:  "Crosswalk - Plain"
  9:  "Curb Cut"
  10: "Parking"
  11: "Pedestrian Area"
  12: "Rail Track"
  13: "Road"
  14: "Service Lane"
  15: "Sidewalk"
  16: "Bridge"
  17: "Building"
  18: "Tunnel"
  19: "Person"
  20: "Bicyclist"
  21: "Motorcyclist"
  22: "Other Rider"
  23: "Lane Marking - Crosswalk"
  24: "Lane Marking - General"
  25: "Mountain"
  26: "Sand"
  27: "Sky"
  28: "Snow"
  29: "Terrain"
  30: "Vegetation"
  31: "Water"
  32: "Banner"
  33: "Bench"
  34: "Bike Rack"
  35: "Billboard"
  36: "Catch Basin"
  37: "CCTV Camera"
  38: "Fire Hydrant"
  39: "Junction Box"
  40: "Mailbox"
  41: "Manhole"
  42: "Phone Booth"
  43: "Pothole"
  44: "Street Light"
  45: "Pole"
  46: "Traffic Sign Frame"
  47: "Utility Pole"
  48: "Traffic Light"
  49: "Traffic Sign (Back)"
  50: "Traffic Sign (Front)"
  51: "Trash Can"
  52: "Bicycle"
  53: "Boat"
  54: "Bus"
  55: "Car"
  56: "Caravan"
  57: "Motorcycle"
  58: "On Rails"
  59: "Other Vehicle"
  60: "Trailer"
  61: "Truck"
  62: "Wheeled Slow"
  63: "Car Mount"
  64: "Ego Vehicle"
  65: "Unlabeled"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0:  other_object  # Bird -- animals are objects here
  1:  other_object  # Ground Animal -- animals are objects here
  2:  sidewalk      # Curb
  3:  barrier       # Fence
  4:  barrier       # Guard Rail
  5:  barrier       # Barrier
  6:  barrier       # Wall
  7:  road          # Bike Lane
  8:  road          # Crosswalk - Plain
  9:  sidewalk      # Curb Cut
  10: road          # Parking
  11: sidewalk      # Pedestrian Area
  12: road          # Rail Track -- as in the usual Vistas->Cityscapes map
  13: road          # Road
  14: road          # Service Lane
  15: sidewalk      # Sidewalk
  16: building      # Bridge
  17: building      # Building
  18: building      # Tunnel
  19: person        # Person
  20: person        # Bicyclist -- riders count as person
  21: person        # Motorcyclist -- riders count as person
  22: person        # Other Rider -- riders count as person
  23: road          # Lane Marking - Crosswalk
  24: road          # Lane Marking - General
  25: terrain       # Mountain
  26: terrain       # Sand
  27: sky           # Sky
  28: terrain       # Snow
  29: terrain       # Terrain
  30: vegetation    # Vegetation
  31: water         # Water
  32: other_object  # Banner
  33: other_object  # Bench
  34: other_object  # Bike Rack
  35: other_object  # Billboard
  36: road          # Catch Basin -- flush with the road surface
  37: other_object  # CCTV Camera
  38: other_object  # Fire Hydrant
  39: other_object  # Junction Box
  40: other_object  # Mailbox
  41: road          # Manhole -- flush with the road surface
  42: other_object  # Phone Booth
  43: road          # Pothole -- part of the road surface
  44: pole          # Street Light
  45: pole          # Pole
  46: pole          # Traffic Sign Frame -- the support, not the sign
  47: pole          # Utility Pole
  48: traffic_sign  # Traffic Light
  49: traffic_sign  # Traffic Sign (Back)
  50: traffic_sign  # Traffic Sign (Front)
  51: other_object  # Trash Can
  52: bicycle       # Bicycle
  53: truck         # Boat -- other large vehicle (as FLIR v1 'Other Vehicle')
  54: truck         # Bus -- large vehicle
  55: car           # Car
  56: truck         # Caravan -- large vehicle
  57: bicycle       # Motorcycle -- two-wheeler
  58: truck         # On Rails -- large vehicle
  59: truck         # Other Vehicle -- large vehicle
  60: truck         # Trailer -- large vehicle
  61: truck         # Truck
  62: other_object  # Wheeled Slow -- wheelchairs, carts, strollers
  63: unlabeled     # Car Mount -- void: the recording rig
  64: unlabeled     # Ego Vehicle -- void: the recording vehicle
  65: unlabeled     # Unlabeled -- void

aliases:  # other spellings of a source class -> source id
  "animal--bird":                         0
  "animal--ground-animal":                1
  "construction--barrier--curb":          2
  "construction--barrier--fence":         3
  "construction--barrier--guard-rail":    4
  "construction--barrier--other-barrier": 5
  "construction--barrier--wall":          6
  "construction--flat--bike-lane":        7
  "construction--flat--crosswalk-plain":  8
  "construction--flat--curb-cut":         9
  "construction--flat--parking":          10
  "construction--flat--pedestrian-area":  11
  "construction--flat--rail-track":       12
  "construction--flat--road":             13
  "construction--flat--service-lane":     14
  "construction--flat--sidewalk":         15
  "construction--structure--bridge":      16
  "construction--structure--building":    17
  "construction--structure--tunnel":      18
  "human--person":                        19
  "human--rider--bicyclist":              20
  "human--rider--motorcyclist":           21
  "human--rider--other-rider":            22
  "marking--crosswalk-zebra":             23
  "marking--general":                     24
  "nature--mountain":                     25
  "nature--sand":                         26
  "nature--sky":                          27
  "nature--snow":                         28
  "nature--terrain":                      29
  "nature--vegetation":                   30
  "nature--water":                        31
  "object--banner":                       32
  "object--bench":                        33
  "object--bike-rack":                    34
  "object--billboard":                    35
  "object--catch-basin":                  36
  "object--cctv-camera":                  37
  "object--fire-hydrant":                 38
  "object--junction-box":                 39
  "object--mailbox":                      40
  "object--manhole":                      41
  "object--phone-booth":                  42
  "object--pothole":                      43
  "object--street-light":                 44
  "object--support--pole":                45
  "object--support--traffic-sign-frame":  46
  "object--support--utility-pole":        47
  "object--traffic-light":                48
  "object--traffic-sign--back":           49
  "object--traffic-sign--front":          50
  "object--trash-can":                    51
  "object--vehicle--bicycle":             52
  "object--vehicle--boat":                53
  "object--vehicle--bus":                 54
  "object--vehicle--car":                 55
  "object--vehicle--caravan":             56
  "object--vehicle--motorcycle":          57
  "object--vehicle--on-rails":            58
  "object--vehicle--other-vehicle":       59
  "object--vehicle--trailer":             60
  "object--vehicle--truck":               61
  "object--vehicle--wheeled-slow":        62
  "void--car-mount":                      63
  "void--ego-vehicle":                    64
  "void--unlabeled":                      65
