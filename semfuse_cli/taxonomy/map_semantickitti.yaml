# SemanticKITTI raw point labels -> semfuse fused classes.
# Ids and names: semantic-kitti-api config/semantic-kitti.yaml (`labels`), all 34 raw ids,
# including the moving classes 252..259. A .label file stores uint32 per point: the semantic
# id is value & 0xFFFF (the high 16 bits are the instance id) -- mask before mapping.
source: semantickitti
description: "SemanticKITTI raw semantic ids (34 classes incl. moving classes)"
reference: "https://github.com/PRBonn/semantic-kitti-api/blob/master/config/semantic-kitti.yaml"

labels:  # source id -> source class name, as the source dataset spells it
  0:   "unlabeled"
  1:   "outlier"
  10:  "car"
  11:  "bicycle"
  13:  "bus"
  15:  "motorcycle"
  16:  "on-rails"
  18:  "truck"
  20:  "other-vehicle"
  30:  "person"
  31:  "bicyclist"
  32:  "motorcyclist"
  40:  "road"
  44:  "parking"
  48:  "sidewalk"
  49:  "other-ground"
  50:  "building"
  51:  "fence"
  52:  "other-structure"
  60:  "lane-marking"
  70:  "vegetation"
  71:  "trunk"
  72:  "terrain"
  80:  "pole"
  81:  "traffic-sign"
  99:  "other-object"
  252: "moving-car"
  253: "moving-bicyclist"
  254: "moving-person"
  255: "moving-motorcyclist"
  256: "moving-on-rails"
  257: "moving-bus"
  258: "moving-truck"
  259: "moving-other-vehicle"

learning_map:  # source id -> fused class name (taxonomy.yaml); unlabeled = ignored
  0:   unlabeled     # unlabeled
  1:   unlabeled     # outlier -- sensor artefacts, ignored
  10:  car           # car
  11:  bicycle       # bicycle
  13:  truck         # bus -- large vehicle
  15:  bicycle       # motorcycle -- two-wheeler
  16:  truck         # on-rails -- trams and trains: large vehicle
  18:  truck         # truck
  20:  truck         # other-vehicle -- trailers, caravans, large vehicles
  30:  person        # person
  31:  person        # bicyclist -- riders count as person
  32:  person        # motorcyclist -- riders count as person
  40:  road          # road
  44:  road          # parking
  48:  sidewalk      # sidewalk
  49:  terrain       # other-ground -- traffic islands, gravel: non-road ground
  50:  building      # building
  51:  barrier       # fence
  52:  building      # other-structure -- bridges, tunnels, walls of structures
  60:  road          # lane-marking
  70:  vegetation    # vegetation
  71:  vegetation    # trunk
  72:  terrain       # terrain
  80:  pole          # pole
  81:  traffic_sign  # traffic-sign
  99:  other_object  # other-object
  252: car           # moving-car -- moving class, as its static class
  253: person        # moving-bicyclist -- moving class, as its static class
  254: person        # moving-person -- moving class, as its static class
  255: person        # moving-motorcyclist -- moving class, as its static class
  256: truck         # moving-on-rails -- moving class, as its static class
  257: truck         # moving-bus -- moving class, as its static class
  258: truck         # moving-truck -- moving class, as its static class
  259: truck         # moving-other-vehicle -- moving class, as its static class

train_map:  # source id -> SemanticKITTI 19-class training id (semantic-kitti.yaml
            # learning_map, verbatim); provenance for auditing, checked by the tests
  0:   0   # unlabeled -> unlabeled
  1:   0   # outlier -> unlabeled
  10:  1   # car -> car
  11:  2   # bicycle -> bicycle
  13:  5   # bus -> other-vehicle
  15:  3   # motorcycle -> motorcycle
  16:  5   # on-rails -> other-vehicle
  18:  4   # truck -> truck
  20:  5   # other-vehicle -> other-vehicle
  30:  6   # person -> person
  31:  7   # bicyclist -> bicyclist
  32:  8   # motorcyclist -> motorcyclist
  40:  9   # road -> road
  44:  10  # parking -> parking
  48:  11  # sidewalk -> sidewalk
  49:  12  # other-ground -> other-ground
  50:  13  # building -> building
  51:  14  # fence -> fence
  52:  0   # other-structure -> unlabeled
  60:  9   # lane-marking -> road
  70:  15  # vegetation -> vegetation
  71:  16  # trunk -> trunk
  72:  17  # terrain -> terrain
  80:  18  # pole -> pole
  81:  19  # traffic-sign -> traffic-sign
  99:  0   # other-object -> unlabeled
  252: 1   # moving-car -> car
  253: 7   # moving-bicyclist -> bicyclist
  254: 6   # moving-person -> person
  255: 8   # moving-motorcyclist -> motorcyclist
  256: 5   # moving-on-rails -> other-vehicle
  257: 5   # moving-bus -> other-vehicle
  258: 4   # moving-truck -> truck
  259: 5   # moving-other-vehicle -> other-vehicle
