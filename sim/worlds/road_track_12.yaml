# VOILA's road track 12 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(12); tests check the file still matches it.
name: road_track_12
description: 'road track 12 (held out): a 25 m street 6.9 m wide, 3 parked cars'
size_m: [27.02, 11.89]
ground: cement
brightness: 0.74
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 26.02, 9.39]
walls:
- from: [1.0, 2.5]
  to: [26.02, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 9.39]
  to: [26.02, 9.39]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [7.26, 0.3]
  height_m: 3.54
  texture: etr:floor01
  span_m: 1.85
- from: [8.43, 0.3]
  to: [14.89, 0.3]
  height_m: 5.69
  texture: etr:rock05
  span_m: 2.79
- from: [15.39, 0.3]
  to: [23.56, 0.3]
  height_m: 3.32
  texture: etr:rock03
  span_m: 2.13
- from: [24.51, 0.3]
  to: [26.52, 0.3]
  height_m: 5.78
  texture: etr:pave02
  span_m: 1.89
- from: [0.5, 11.59]
  to: [9.18, 11.59]
  height_m: 5.84
  texture: etr:rock05
  span_m: 2.82
- from: [9.74, 11.59]
  to: [19.49, 11.59]
  height_m: 4.95
  texture: etr:rock06
  span_m: 2.81
- from: [20.4, 11.59]
  to: [26.52, 11.59]
  height_m: 5.38
  texture: etr:rock03
  span_m: 2.67
obstacles:
- kind: box
  center: [12.6, 8.39]
  size: [4.2, 1.8, 1.5]
  texture: skimage:hubble_deep_field
- kind: box
  center: [17.54, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:colorwheel
- kind: box
  center: [18.9, 8.39]
  size: [4.2, 1.8, 1.5]
  texture: skimage:chelsea
start:
  center: [2.5, 5.95]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.95]
- [24.52, 5.95]
