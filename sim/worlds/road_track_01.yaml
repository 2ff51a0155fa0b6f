# VOILA's road track 1 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(1); tests check the file still matches it.
name: road_track_01
description: 'road track 1 (training): a 30 m street 6.9 m wide, 5 parked cars'
size_m: [32.24, 11.9]
ground: cement
brightness: 0.7
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 31.24, 9.4]
walls:
- from: [1.0, 2.5]
  to: [31.24, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 9.4]
  to: [31.24, 9.4]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [7.08, 0.3]
  height_m: 5.85
  texture: etr:pave02
  span_m: 2.13
- from: [8.41, 0.3]
  to: [16.05, 0.3]
  height_m: 4.65
  texture: etr:rock05
  span_m: 1.54
- from: [17.3, 0.3]
  to: [25.45, 0.3]
  height_m: 3.99
  texture: etr:rock01
  span_m: 1.95
- from: [26.4, 0.3]
  to: [31.74, 0.3]
  height_m: 4.21
  texture: etr:rock03
  span_m: 1.81
- from: [0.5, 11.6]
  to: [9.5, 11.6]
  height_m: 3.84
  texture: etr:rock01
  span_m: 2.97
- from: [10.96, 11.6]
  to: [19.86, 11.6]
  height_m: 4.62
  texture: etr:rock01
  span_m: 1.92
- from: [20.52, 11.6]
  to: [30.4, 11.6]
  height_m: 4.55
  texture: etr:rock05
  span_m: 2.44
obstacles:
- kind: box
  center: [18.61, 8.4]
  size: [4.2, 1.8, 1.5]
  texture: skimage:camera
- kind: box
  center: [13.27, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
- kind: box
  center: [11.47, 8.4]
  size: [4.2, 1.8, 1.5]
  texture: skimage:chelsea
- kind: box
  center: [22.25, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:retina
- kind: box
  center: [24.56, 8.4]
  size: [4.2, 1.8, 1.5]
  texture: skimage:hubble_deep_field
start:
  center: [2.5, 5.95]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.95]
- [29.74, 5.95]
