# semfuse's fused class set: the C = 15 classes every model's output is mapped into
# (Bultmann et al., ECMR 2021, Sec. III-B/C and Fig. 6), one colour per class, the
# per-class temporal smoothing weight alpha of Eq. 4 and the label maps from each model's
# label set. Fused scores are (..., 15) float32 vectors indexed by `id`; label = argmax.
#
# id           scored classes are 0..C-1, contiguous, in this order (id == index)
# color        [r, g, b] 0..255 (RGB, unlike semantic-kitti.yaml's BGR); all distinct
# dynamic      (potentially) moving objects; the mapping stage and the image smoothing
#              treat them differently
# smoothing_alpha
#              alpha in Eq. 4: c_smoothed = alpha * c_img_t + (1 - alpha) * c_fused_t-1;
#              larger = less smoothing. Dynamic foreground objects get less smoothing so the
#              fused mask follows their motion; static structure gets more to remove jitter.
# detectable   a class the bundled detectors can report (see map_detection3.yaml)
name: semfuse-fused-15

classes:
  - {id: 0,  name: road,         color: [128, 64, 128],  dynamic: false, smoothing_alpha: 0.3, detectable: false}  # incl. parking, lane markings, bike lane, crosswalk
  - {id: 1,  name: sidewalk,     color: [244, 35, 232],  dynamic: false, smoothing_alpha: 0.3, detectable: false}  # incl. curb, pedestrian area
  - {id: 2,  name: building,     color: [70, 70, 70],    dynamic: false, smoothing_alpha: 0.3, detectable: false}  # incl. bridge, tunnel, other-structure
  - {id: 3,  name: barrier,      color: [190, 153, 153], dynamic: false, smoothing_alpha: 0.3, detectable: false}  # wall, fence, guard rail, barrier
  - {id: 4,  name: pole,         color: [153, 153, 153], dynamic: false, smoothing_alpha: 0.3, detectable: false}  # poles, street lights, utility poles
  - {id: 5,  name: traffic_sign, color: [220, 220, 0],   dynamic: false, smoothing_alpha: 0.3, detectable: false}  # traffic signs and traffic lights
  - {id: 6,  name: vegetation,   color: [107, 142, 35],  dynamic: false, smoothing_alpha: 0.3, detectable: false}  # trees, bushes, trunks
  - {id: 7,  name: terrain,      color: [152, 251, 152], dynamic: false, smoothing_alpha: 0.3, detectable: false}  # grass, soil, sand, snow, mountain
  - {id: 8,  name: sky,          color: [70, 130, 180],  dynamic: false, smoothing_alpha: 0.3, detectable: false}
  - {id: 9,  name: person,       color: [220, 20, 60],   dynamic: true,  smoothing_alpha: 0.8, detectable: true}   # pedestrians and riders
  - {id: 10, name: bicycle,      color: [119, 11, 32],   dynamic: true,  smoothing_alpha: 0.8, detectable: true}   # bicycles and motorcycles (two-wheelers)
  - {id: 11, name: car,          color: [0, 0, 142],     dynamic: true,  smoothing_alpha: 0.8, detectable: true}   # cars, vans; "vehicle" detections
  - {id: 12, name: truck,        color: [0, 60, 100],    dynamic: true,  smoothing_alpha: 0.8, detectable: false}  # trucks, buses, trailers, caravans, trains, other large vehicles
  - {id: 13, name: water,        color: [0, 200, 200],   dynamic: false, smoothing_alpha: 0.3, detectable: false}
  - {id: 14, name: other_object, color: [255, 128, 0],   dynamic: false, smoothing_alpha: 0.3, detectable: false}  # benches, bins, hydrants, mailboxes, other objects

# Not a scored class: no score column, ignored by evaluation, black in colour images.
unlabeled: {id: 255, name: unlabeled, color: [0, 0, 0]}

# source name -> label map file, relative to this file (see docs/taxonomy.md)
label_maps:
  semantickitti:       map_semantickitti.yaml
  semantickitti_train: map_semantickitti_train.yaml
  mapillary_vistas:    map_mapillary_vistas.yaml
  coco:                map_coco.yaml
  coco_contiguous:     map_coco_contiguous.yaml
  flir_adas:           map_flir_adas.yaml
  hit_uav:             map_hit_uav.yaml
  cityscapes:          map_cityscapes.yaml
  coco_detection:      map_coco_detection.yaml
  detection3:          map_detection3.yaml
