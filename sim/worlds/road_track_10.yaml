# VOILA's road track 10 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(10); tests check the file still matches it.
name: road_track_10
description: 'road track 10 (held out): a 39 m street 5.4 m wide, 5 parked cars'
size_m: [41.12, 10.42]
ground: cement
brightness: 1.17
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 40.12, 7.92]
walls:
- from: [1.0, 2.5]
  to: [40.12, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 7.92]
  to: [40.12, 7.92]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [9.81, 0.3]
  height_m: 3.45
  texture: etr:rock03
  span_m: 1.7
- from: [11.0, 0.3]
  to: [20.37, 0.3]
  height_m: 4.28
  texture: etr:rock01
  span_m: 2.94
- from: [21.7, 0.3]
  to: [29.05, 0.3]
  height_m: 4.73
  texture: etr:rock06
  span_m: 2.74
- from: [30.48, 0.3]
  to: [37.06, 0.3]
  height_m: 5.24
  texture: etr:rock03
  span_m: 1.71
- from: [38.47, 0.3]
  to: [40.62, 0.3]
  height_m: 5.56
  texture: etr:floor01
  span_m: 2.95
- from: [0.5, 10.12]
  to: [7.79, 10.12]
  height_m: 3.85
  texture: etr:rock05
  span_m: 2.41
- from: [8.62, 10.12]
  to: [17.33, 10.12]
  height_m: 3.46
  texture: etr:pave02
  span_m: 2.8
- from: [18.43, 10.12]
  to: [25.48, 10.12]
  height_m: 3.45
  texture: etr:pave02
  span_m: 1.71
- from: [26.23, 10.12]
  to: [33.76, 10.12]
  height_m: 4.95
  texture: etr:rock03
  span_m: 2.66
- from: [34.6, 10.12]
  to: [40.62, 10.12]
  height_m: 4.37
  texture: etr:rock03
  span_m: 2.16
obstacles:
- kind: box
  center: [29.24, 6.92]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
- kind: box
  center: [20.48, 6.92]
  size: [4.2, 1.8, 1.5]
  texture: skimage:immunohistochemistry
- kind: box
  center: [20.33, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:hubble_deep_field
- kind: box
  center: [30.65, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:camera
- kind: box
  center: [10.81, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:colorwheel
start:
  center: [2.5, 5.21]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.21]
- [38.62, 5.21]
