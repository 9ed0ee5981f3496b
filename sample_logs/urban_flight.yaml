label_set: fused
taxonomy: semfuse-fused-15
voxel_size: 0.25
voxel_origin:
- 0.0
- 0.0
- 0.0
frame_id: map
map_file: urban_flight.ply
map_position: centroid
map_vote: majority
ignore_ids:
- 255
num_points: 151028
num_voxels: 43371
description: seed 7, 2 s, uav with OS-0-64
classes:
  0: road
  1: sidewalk
  2: building
  3: barrier
  4: pole
  5: traffic_sign
  6: vegetation
  7: terrain
  8: sky
  9: person
  10: bicycle
  11: car
  12: truck
  13: water
  14: other_object
labels:
- id: 0
  name: road
  color_rgb:
  - 128
  - 64
  - 128
  voxels_in_map: 16403
  points: 66685
- id: 1
  name: sidewalk
  color_rgb:
  - 244
  - 35
  - 232
  voxels_in_map: 4475
  points: 18115
- id: 2
  name: building
  color_rgb:
  - 70
  - 70
  - 70
  voxels_in_map: 1350
  points: 2541
- id: 3
  name: barrier
  color_rgb:
  - 190
  - 153
  - 153
  voxels_in_map: 330
  points: 1045
- id: 4
  name: pole
  color_rgb:
  - 153
  - 153
  - 153
  voxels_in_map: 916
  points: 3310
- id: 5
  name: traffic_sign
  color_rgb:
  - 220
  - 220
  - 0
  voxels_in_map: 45
  points: 116
- id: 6
  name: vegetation
  color_rgb:
  - 107
  - 142
  - 35
  voxels_in_map: 7817
  points: 21397
- id: 7
  name: terrain
  color_rgb:
  - 152
  - 251
  - 152
  voxels_in_map: 0
  points: 0
- id: 8
  name: sky
  color_rgb:
  - 70
  - 130
  - 180
  voxels_in_map: 0
  points: 0
- id: 9
  name: person
  color_rgb:
  - 220
  - 20
  - 60
  voxels_in_map: 695
  points: 839
- id: 10
  name: bicycle
  color_rgb:
  - 119
  - 11
  - 32
  voxels_in_map: 15
  points: 15
- id: 11
  name: car
  color_rgb:
  - 0
  - 0
  - 142
  voxels_in_map: 9306
  points: 34179
- id: 12
  name: truck
  color_rgb:
  - 0
  - 60
  - 100
  voxels_in_map: 1906
  points: 2425
- id: 13
  name: water
  color_rgb:
  - 0
  - 200
  - 200
  voxels_in_map: 0
  points: 0
- id: 14
  name: other_object
  color_rgb:
  - 255
  - 128
  - 0
  voxels_in_map: 113
  points: 361
