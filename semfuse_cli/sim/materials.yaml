# The simulator's surface materials, in material-id order (semfuse_cli/sim/materials.py,
# class Material, documents each key). fixed_temp_c: absolute temperature; absent, the
# surface follows the air temperature.

asphalt:
  texture_amp: 0.35
  texture_scale_m: 0.06
  nir_reflectivity: 0.17
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.95
  temp_offset_c: 0.5
  sun_heating_c: 8.0
road_paint:
  texture_amp: 0.1
  texture_scale_m: 0.1
  nir_reflectivity: 0.65
  retroreflective: true
  lidar_dropout: 0.0
  emissivity: 0.93
  temp_offset_c: 0.0
  sun_heating_c: 5.0
concrete:
  texture_amp: 0.22
  texture_scale_m: 0.12
  nir_reflectivity: 0.35
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.94
  temp_offset_c: 0.0
  sun_heating_c: 6.0
facade:
  texture_amp: 0.12
  texture_scale_m: 0.25
  nir_reflectivity: 0.4
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.92
  temp_offset_c: 0.5
  sun_heating_c: 6.0
glass:
  texture_amp: 0.04
  texture_scale_m: 0.5
  nir_reflectivity: 0.06
  retroreflective: false
  lidar_dropout: 0.55
  emissivity: 0.84
  temp_offset_c: 0.0
  sun_heating_c: 2.0
roof:
  texture_amp: 0.25
  texture_scale_m: 0.15
  nir_reflectivity: 0.2
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.93
  temp_offset_c: 2.0
  sun_heating_c: 24.0
roof_tiles:
  texture_amp: 0.18
  texture_scale_m: 0.2
  nir_reflectivity: 0.35
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.92
  temp_offset_c: 1.5
  sun_heating_c: 20.0
grass:
  texture_amp: 0.3
  texture_scale_m: 0.08
  nir_reflectivity: 0.5
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.97
  temp_offset_c: -1.0
  sun_heating_c: 4.0
soil:
  texture_amp: 0.25
  texture_scale_m: 0.1
  nir_reflectivity: 0.3
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.95
  temp_offset_c: 0.0
  sun_heating_c: 9.0
foliage:
  texture_amp: 0.35
  texture_scale_m: 0.15
  nir_reflectivity: 0.55
  retroreflective: false
  lidar_dropout: 0.05
  emissivity: 0.98
  temp_offset_c: -2.0
  sun_heating_c: 1.5
bark:
  texture_amp: 0.2
  texture_scale_m: 0.05
  nir_reflectivity: 0.3
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.95
  temp_offset_c: -0.5
  sun_heating_c: 3.0
metal:
  texture_amp: 0.08
  texture_scale_m: 0.2
  nir_reflectivity: 0.45
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.3
  temp_offset_c: 0.0
  sun_heating_c: 8.0
sign_face:
  texture_amp: 0.03
  texture_scale_m: 0.2
  nir_reflectivity: 0.9
  retroreflective: true
  lidar_dropout: 0.0
  emissivity: 0.9
  temp_offset_c: 0.0
  sun_heating_c: 6.0
fence:
  texture_amp: 0.15
  texture_scale_m: 0.1
  nir_reflectivity: 0.35
  retroreflective: false
  lidar_dropout: 0.1
  emissivity: 0.8
  temp_offset_c: 0.0
  sun_heating_c: 6.0
car_paint:
  texture_amp: 0.03
  texture_scale_m: 0.3
  nir_reflectivity: 0.35
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.88
  temp_offset_c: 0.0
  sun_heating_c: 12.0
car_glass:
  texture_amp: 0.02
  texture_scale_m: 0.5
  nir_reflectivity: 0.08
  retroreflective: false
  lidar_dropout: 0.4
  emissivity: 0.85
  temp_offset_c: 0.0
  sun_heating_c: 3.0
tyre:
  texture_amp: 0.05
  texture_scale_m: 0.05
  nir_reflectivity: 0.08
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.95
  temp_offset_c: 4.0
  sun_heating_c: 6.0
engine:
  texture_amp: 0.03
  texture_scale_m: 0.3
  nir_reflectivity: 0.35
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.9
  temp_offset_c: 0.0
  sun_heating_c: 0.0
  fixed_temp_c: 55.0
tyre_warm:
  texture_amp: 0.05
  texture_scale_m: 0.05
  nir_reflectivity: 0.08
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.95
  temp_offset_c: 0.0
  sun_heating_c: 0.0
  fixed_temp_c: 38.0
skin:
  texture_amp: 0.05
  texture_scale_m: 0.05
  nir_reflectivity: 0.45
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.98
  temp_offset_c: 0.0
  sun_heating_c: 0.0
  fixed_temp_c: 34.0
clothing:
  texture_amp: 0.1
  texture_scale_m: 0.04
  nir_reflectivity: 0.4
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.95
  temp_offset_c: 0.0
  sun_heating_c: 0.0
  fixed_temp_c: 31.0
bike_frame:
  texture_amp: 0.03
  texture_scale_m: 0.1
  nir_reflectivity: 0.4
  retroreflective: false
  lidar_dropout: 0.1
  emissivity: 0.35
  temp_offset_c: 0.0
  sun_heating_c: 6.0
water:
  texture_amp: 0.1
  texture_scale_m: 0.4
  nir_reflectivity: 0.03
  retroreflective: false
  lidar_dropout: 0.85
  emissivity: 0.98
  temp_offset_c: -4.0
  sun_heating_c: 1.0
wood:
  texture_amp: 0.25
  texture_scale_m: 0.05
  nir_reflectivity: 0.4
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.92
  temp_offset_c: 0.0
  sun_heating_c: 8.0
plastic:
  texture_amp: 0.05
  texture_scale_m: 0.1
  nir_reflectivity: 0.3
  retroreflective: false
  lidar_dropout: 0.0
  emissivity: 0.92
  temp_offset_c: 0.0
  sun_heating_c: 8.0
