# VOILA's road track 5 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(5); tests check the file still matches it.
name: road_track_05
description: 'road track 5 (held out): a 36 m street 6.6 m wide, 5 parked cars'
size_m: [38.1, 11.62]
ground: cement
brightness: 1.01
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 37.1, 9.12]
walls:
- from: [1.0, 2.5]
  to: [37.1, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 9.12]
  to: [37.1, 9.12]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [8.56, 0.3]
  height_m: 3.86
  texture: etr:rock06
  span_m: 2.08
- from: [9.47, 0.3]
  to: [15.65, 0.3]
  height_m: 3.15
  texture: etr:pave01
  span_m: 3.0
- from: [16.8, 0.3]
  to: [23.74, 0.3]
  height_m: 4.3
  texture: etr:pave02
  span_m: 2.85
- from: [25.08, 0.3]
  to: [32.65, 0.3]
  height_m: 4.48
  texture: etr:rock06
  span_m: 2.52
- from: [33.21, 0.3]
  to: [37.6, 0.3]
  height_m: 3.81
  texture: etr:rock05
  span_m: 1.6
- from: [0.5, 11.32]
  to: [9.98, 11.32]
  height_m: 3.68
  texture: etr:rock06
  span_m: 2.84
- from: [11.35, 11.32]
  to: [17.42, 11.32]
  height_m: 5.12
  texture: etr:rock03
  span_m: 2.26
- from: [18.36, 11.32]
  to: [25.17, 11.32]
  height_m: 3.97
  texture: etr:pave01
  span_m: 2.71
- from: [25.99, 11.32]
  to: [32.59, 11.32]
  height_m: 5.1
  texture: etr:floor01
  span_m: 2.7
- from: [33.33, 11.32]
  to: [37.6, 11.32]
  height_m: 5.4
  texture: etr:rock01
  span_m: 2.26
obstacles:
- kind: box
  center: [17.16, 8.12]
  size: [4.2, 1.8, 1.5]
  texture: skimage:immunohistochemistry
- kind: box
  center: [29.61, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:camera
- kind: box
  center: [24.08, 8.12]
  size: [4.2, 1.8, 1.5]
  texture: skimage:retina
- kind: box
  center: [23.14, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:astronaut
- kind: box
  center: [11.45, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
start:
  center: [2.5, 5.81]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.81]
- [35.6, 5.81]
