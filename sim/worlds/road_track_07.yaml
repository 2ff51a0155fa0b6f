# VOILA's road track 7 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(7); tests check the file still matches it.
name: road_track_07
description: 'road track 7 (held out): a 32 m street 6.8 m wide, 5 parked cars'
size_m: [34.5, 11.79]
ground: cement
brightness: 1.13
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 33.5, 9.29]
walls:
- from: [1.0, 2.5]
  to: [33.5, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 9.29]
  to: [33.5, 9.29]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [9.6, 0.3]
  height_m: 3.68
  texture: etr:pave01
  span_m: 2.81
- from: [10.11, 0.3]
  to: [19.39, 0.3]
  height_m: 5.39
  texture: etr:rock05
  span_m: 2.2
- from: [20.19, 0.3]
  to: [27.3, 0.3]
  height_m: 3.76
  texture: etr:rock06
  span_m: 2.26
- from: [28.35, 0.3]
  to: [34.0, 0.3]
  height_m: 5.38
  texture: etr:rock01
  span_m: 2.43
- from: [0.5, 11.49]
  to: [7.36, 11.49]
  height_m: 3.48
  texture: etr:rock06
  span_m: 1.57
- from: [7.9, 11.49]
  to: [15.96, 11.49]
  height_m: 4.4
  texture: etr:floor01
  span_m: 2.88
- from: [17.09, 11.49]
  to: [25.15, 11.49]
  height_m: 4.49
  texture: etr:rock05
  span_m: 1.52
- from: [25.84, 11.49]
  to: [34.0, 11.49]
  height_m: 3.6
  texture: etr:pave02
  span_m: 2.05
obstacles:
- kind: box
  center: [20.81, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coins
- kind: box
  center: [10.77, 8.29]
  size: [4.2, 1.8, 1.5]
  texture: skimage:hubble_deep_field
- kind: box
  center: [19.0, 8.29]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
- kind: box
  center: [25.05, 8.29]
  size: [4.2, 1.8, 1.5]
  texture: skimage:camera
- kind: box
  center: [11.85, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:retina
start:
  center: [2.5, 5.89]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.89]
- [32.0, 5.89]
