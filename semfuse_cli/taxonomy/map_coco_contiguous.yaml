# COCO 80 detection categories as the contiguous index 0..79 that most detectors output
# (YOLO, SSD/TF label maps without background): index k is the k-th category_id in
# ascending order. Targets are the same as map_coco.yaml.
source: coco_contiguous
description: "COCO detection categories, contiguous index 0..79"
reference: "https://cocodataset.org/#explore (instances_*.json categories, sorted by id)"

labels:  # source id -> source class name, as the source dataset spells it
  0:  "person"
  1:  "bicycle"
  2:  "car"
  3:  "motorcycle"
  4:  "airplane"
  5:  "bus"
  6:  "train"
  7:  "truck"
  8:  "boat"
  9:  "traffic light"
  10: "fire hydrant"
  11: "stop sign"
  12: "parking meter"
  13: "bench"
  14: "bird"
  15: "cat"
  16: "dog"
  17: "horse"
  18: "sheep"
  19: "cow"
  20: "elephant"
  21: "bear"
  22: "zebra"
  23: "giraffe"
  24: "backpack"
  25: "umbrella"
  26: "handbag"
  27: "tie"
  28: "suitcase"
  29: "frisbee"
  30: "skis"
  31: "snowboard"
  32: "sports ball"
  33: "kite"
  34: "baseball bat"
  35: "baseball glove"
  36: "skateboard"
  37: "surfboard"
  38: "tennis racket"
  39: "bottle"
  40: "wine glass"
  41: "cup"
  42: "fork"
  43: "knife"
  44: "spoon"
  45: "bowl"
  46: "banana"
  47: "apple"
  48: "sandwich"
  49: "orange"
  50: "broccoli"
  51: "carrot"
  52: "hot dog"
  53: "pizza"
  54: "donut"
  55: "cake"
  56: "chair"
  57: "couch"
  58: "potted plant"
  59: "bed"
  60: "dining table"
  61: "toilet"
  62: "tv"
  63: "laptop"
  64: "mouse"
  65: "remote"
  66: "keyboard"
  67: "cell phone"
  68: "microwave"
  69: "oven"
  70: "toaster"
  71: "sink"
  72: "refrigerator"
  73: "book"
  74: "clock"
  75: "vase"
  76: "scissors"
  77: "teddy bear"
  78: "hair drier"
  79: "toothbrush"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0:  person        # person
  1:  bicycle       # bicycle
  2:  car           # car
  3:  bicycle       # motorcycle -- two-wheeler
  4:  truck         # airplane -- other large vehicle
  5:  truck         # bus -- large vehicle
  6:  truck         # train -- large vehicle
  7:  truck         # truck
  8:  truck         # boat -- other large vehicle
  9:  traffic_sign  # traffic light
  10: other_object  # fire hydrant
  11: traffic_sign  # stop sign
  12: other_object  # parking meter
  13: other_object  # bench
  14: other_object  # bird -- animal
  15: other_object  # cat -- animal
  16: other_object  # dog -- animal
  17: other_object  # horse -- animal
  18: other_object  # sheep -- animal
  19: other_object  # cow -- animal
  20: other_object  # elephant -- animal
  21: other_object  # bear -- animal
  22: other_object  # zebra -- animal
  23: other_object  # giraffe -- animal
  24: other_object  # backpack
  25: other_object  # umbrella
  26: other_object  # handbag
  27: other_object  # tie
  28: other_object  # suitcase
  29: other_object  # frisbee
  30: other_object  # skis
  31: other_object  # snowboard
  32: other_object  # sports ball
  33: other_object  # kite
  34: other_object  # baseball bat
  35: other_object  # baseball glove
  36: other_object  # skateboard
  37: other_object  # surfboard
  38: other_object  # tennis racket
  39: other_object  # bottle
  40: other_object  # wine glass
  41: other_object  # cup
  42: other_object  # fork
  43: other_object  # knife
  44: other_object  # spoon
  45: other_object  # bowl
  46: other_object  # banana
  47: other_object  # apple
  48: other_object  # sandwich
  49: other_object  # orange
  50: other_object  # broccoli
  51: other_object  # carrot
  52: other_object  # hot dog
  53: other_object  # pizza
  54: other_object  # donut
  55: other_object  # cake
  56: other_object  # chair
  57: other_object  # couch
  58: vegetation    # potted plant -- a plant
  59: other_object  # bed
  60: other_object  # dining table
  61: other_object  # toilet
  62: other_object  # tv
  63: other_object  # laptop
  64: other_object  # mouse
  65: other_object  # remote
  66: other_object  # keyboard
  67: other_object  # cell phone
  68: other_object  # microwave
  69: other_object  # oven
  70: other_object  # toaster
  71: other_object  # sink
  72: other_object  # refrigerator
  73: other_object  # book
  74: other_object  # clock
  75: other_object  # vase
  76: other_object  # scissors
  77: other_object  # teddy bear
  78: other_object  # hair drier
  79: other_object  # toothbrush
