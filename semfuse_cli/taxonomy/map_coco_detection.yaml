# COCO's 80 detection categories (contiguous index 0..79, the order of YOLOX, NanoDet and
# most COCO detector exports) -> semfuse fused classes, for COCO detectors run in the
# real model set. Only what the fusion uses from a detector is kept: person, two-wheelers,
# cars and large road vehicles. Every other category maps to unlabeled, and the detector
# drops those detections (a bench or a dog is no object the image fusion paints).
source: coco_detection
description: "COCO 80 detection categories, contiguous 0..79; person, bicycle, car, truck kept"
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

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = dropped detection
  0: person      # person
  1: bicycle     # bicycle
  2: car         # car
  3: bicycle     # motorcycle (motorcycle -- two-wheeler)
  4: unlabeled   # airplane
  5: truck       # bus (bus -- large vehicle)
  6: unlabeled   # train
  7: truck       # truck
  8: unlabeled   # boat
  9: unlabeled   # traffic light
  10: unlabeled   # fire hydrant
  11: unlabeled   # stop sign
  12: unlabeled   # parking meter
  13: unlabeled   # bench
  14: unlabeled   # bird
  15: unlabeled   # cat
  16: unlabeled   # dog
  17: unlabeled   # horse
  18: unlabeled   # sheep
  19: unlabeled   # cow
  20: unlabeled   # elephant
  21: unlabeled   # bear
  22: unlabeled   # zebra
  23: unlabeled   # giraffe
  24: unlabeled   # backpack
  25: unlabeled   # umbrella
  26: unlabeled   # handbag
  27: unlabeled   # tie
  28: unlabeled   # suitcase
  29: unlabeled   # frisbee
  30: unlabeled   # skis
  31: unlabeled   # snowboard
  32: unlabeled   # sports ball
  33: unlabeled   # kite
  34: unlabeled   # baseball bat
  35: unlabeled   # baseball glove
  36: unlabeled   # skateboard
  37: unlabeled   # surfboard
  38: unlabeled   # tennis racket
  39: unlabeled   # bottle
  40: unlabeled   # wine glass
  41: unlabeled   # cup
  42: unlabeled   # fork
  43: unlabeled   # knife
  44: unlabeled   # spoon
  45: unlabeled   # bowl
  46: unlabeled   # banana
  47: unlabeled   # apple
  48: unlabeled   # sandwich
  49: unlabeled   # orange
  50: unlabeled   # broccoli
  51: unlabeled   # carrot
  52: unlabeled   # hot dog
  53: unlabeled   # pizza
  54: unlabeled   # donut
  55: unlabeled   # cake
  56: unlabeled   # chair
  57: unlabeled   # couch
  58: unlabeled   # potted plant
  59: unlabeled   # bed
  60: unlabeled   # dining table
  61: unlabeled   # toilet
  62: unlabeled   # tv
  63: unlabeled   # laptop
  64: unlabeled   # mouse
  65: unlabeled   # remote
  66: unlabeled   # keyboard
  67: unlabeled   # cell phone
  68: unlabeled   # microwave
  69: unlabeled   # oven
  70: unlabeled   # toaster
  71: unlabeled   # sink
  72: unlabeled   # refrigerator
  73: unlabeled   # book
  74: unlabeled   # clock
  75: unlabeled   # vase
  76: unlabeled   # scissors
  77: unlabeled   # teddy bear
  78: unlabeled   # hair drier
  79: unlabeled   # toothbrush
