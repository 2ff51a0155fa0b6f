# VOILA's road track 2 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(2); tests check the file still matches it.
name: road_track_02
description: 'road track 2 (training): a 25 m street 5.6 m wide, 4 parked cars'
size_m: [27.23, 10.6]
ground: cement
brightness: 1.08
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 26.23, 8.1]
walls:
- from: [1.0, 2.5]
  to: [26.23, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 8.1]
  to: [26.23, 8.1]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [9.76, 0.3]
  height_m: 3.28
  texture: etr:rock05
  span_m: 2.59
- from: [10.45, 0.3]
  to: [16.67, 0.3]
  height_m: 3.82
  texture: etr:floor01
  span_m: 2.49
- from: [17.73, 0.3]
  to: [24.33, 0.3]
  height_m: 4.3
  texture: etr:floor01
  span_m: 2.13
- from: [25.46, 0.3]
  to: [26.73, 0.3]
  height_m: 5.05
  texture: etr:floor01
  span_m: 2.09
- from: [0.5, 10.3]
  to: [7.88, 10.3]
  height_m: 4.53
  texture: etr:floor01
  span_m: 2.66
- from: [8.7, 10.3]
  to: [18.4, 10.3]
  height_m: 4.41
  texture: etr:rock06
  span_m: 2.54
- from: [19.01, 10.3]
  to: [25.43, 10.3]
  height_m: 3.61
  texture: etr:rock01
  span_m: 2.52
obstacles:
- kind: box
  center: [13.93, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:colorwheel
- kind: box
  center: [15.87, 7.1]
  size: [4.2, 1.8, 1.5]
  texture: skimage:hubble_deep_field
- kind: box
  center: [10.21, 7.1]
  size: [4.2, 1.8, 1.5]
  texture: skimage:immunohistochemistry
- kind: box
  center: [19.93, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coins
start:
  center: [2.5, 5.3]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.3]
- [24.73, 5.3]
