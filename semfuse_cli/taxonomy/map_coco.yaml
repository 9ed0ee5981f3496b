# COCO 2017 detection categories (official category_id 1..90, 80 used) -> fused classes.
# Unused ids 12, 26, 29, 30, 45, 66, 68, 69, 71, 83 are not listed and map to unlabeled.
# Every COCO category is a discrete physical object, so the ones without a fused class of
# their own (animals, accessories, household items) become other_object rather than
# unlabeled: a detection of them is still evidence that the pixels are not road or sky.
source: coco
description: "COCO detection category_id (1..90 with gaps, 80 categories)"
reference: "https://cocodataset.org/#explore (instances_*.json categories)"

labels:  # source id -> source class name, as the source dataset spells it
  1:  "person"
  2:  "bicycle"
  3:  "car"
  4:  "motorcycle"
  5:  "airplane"
  6:  "bus"
  7:  "train"
  8:  "truck"
  9:  "boat"
  10: "traffic light"
  11: "fire hydrant"
  13: "stop sign"
  14: "parking meter"
  15: "bench"
  16: "bird"
  17: "cat"
  18: "dog"
  19: "horse"
  20: "sheep"
  21: "cow"
  22: "elephant"
  23: "bear"
  24: "zebra"
  25: "giraffe"
  27: "backpack"
  28: "umbrella"
  31: "handbag"
  32: "tie"
  33: "suitcase"
  34: "frisbee"
  35: "skis"
  36: "snowboard"
  37: "sports ball"
  38: "kite"
  39: "baseball bat"
  40: "baseball glove"
  41: "skateboard"
  42: "surfboard"
  43: "tennis racket"
  44: "bottle"
  46: "wine glass"
  47: "cup"
  48: "fork"
  49: "knife"
  50: "spoon"
  51: "bowl"
  52: "banana"
  53: "apple"
  54: "sandwich"
  55: "orange"
  56: "broccoli"
  57: "carrot"
  58: "hot dog"
  59: "pizza"
  60: "donut"
  61: "cake"
  62: "chair"
  63: "couch"
  64: "potted plant"
  65: "bed"
  67: "dining table"
  70: "toilet"
  72: "tv"
  73: "laptop"
  74: "mouse"
  75: "remote"
  76: "keyboard"
  77: "cell phone"
  78: "microwave"
  79: "oven"
  80: "toaster"
  81: "sink"
  82: "refrigerator"
  84: "book"
  85: "clock"
  86: "vase"
  87: "scissors"
  88: "teddy bear"
  89: "hair drier"
  90: "toothbrush"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  1:  person        # person
  2:  bicycle       # bicycle
  3:  car           # car
  4:  bicycle       # motorcycle -- two-wheeler
  5:  truck         # airplane -- other large vehicle
  6:  truck         # bus -- large vehicle
  7:  truck         # train -- large vehicle
  8:  truck         # truck
  9:  truck         # boat -- other large vehicle
  10: traffic_sign  # traffic light
  11: other_object  # fire hydrant
  13: traffic_sign  # stop sign
  14: other_object  # parking meter
  15: other_object  # bench
  16: other_object  # bird -- animal
  17: other_object  # cat -- animal
  18: other_object  # dog -- animal
  19: other_object  # horse -- animal
  20: other_object  # sheep -- animal
  21: other_object  # cow -- animal
  22: other_object  # elephant -- animal
  23: other_object  # bear -- animal
  24: other_object  # zebra -- animal
  25: other_object  # giraffe -- animal
  27: other_object  # backpack
  28: other_object  # umbrella
  31: other_object  # handbag
  32: other_object  # tie
  33: other_object  # suitcase
  34: other_object  # frisbee
  35: other_object  # skis
  36: other_object  # snowboard
  37: other_object  # sports ball
  38: other_object  # kite
  39: other_object  # baseball bat
  40: other_object  # baseball glove
  41: other_object  # skateboard
  42: other_object  # surfboard
  43: other_object  # tennis racket
  44: other_object  # bottle
  46: other_object  # wine glass
  47: other_object  # cup
  48: other_object  # fork
  49: other_object  # knife
  50: other_object  # spoon
  51: other_object  # bowl
  52: other_object  # banana
  53: other_object  # apple
  54: other_object  # sandwich
  55: other_object  # orange
  56: other_object  # broccoli
  57: other_object  # carrot
  58: other_object  # hot dog
  59: other_object  # pizza
  60: other_object  # donut
  61: other_object  # cake
  62: other_object  # chair
  63: other_object  # couch
  64: vegetation    # potted plant -- a plant
  65: other_object  # bed
  67: other_object  # dining table
  70: other_object  # toilet
  72: other_object  # tv
  73: other_object  # laptop
  74: other_object  # mouse
  75: other_object  # remote
  76: other_object  # keyboard
  77: other_object  # cell phone
  78: other_object  # microwave
  79: other_object  # oven
  80: other_object  # toaster
  81: other_object  # sink
  82: other_object  # refrigerator
  84: other_object  # book
  85: other_object  # clock
  86: other_object  # vase
  87: other_object  # scissors
  88: other_object  # teddy bear
  89: other_object  # hair drier
  90: other_object  # toothbrush
