# VOILA's road track 8 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(8); tests check the file still matches it.
name: road_track_08
description: 'road track 8 (held out): a 27 m street 7.0 m wide, 4 parked cars'
size_m: [28.54, 11.97]
ground: cement
brightness: 0.65
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 27.54, 9.47]
walls:
- from: [1.0, 2.5]
  to: [27.54, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 9.47]
  to: [27.54, 9.47]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [7.77, 0.3]
  height_m: 5.37
  texture: etr:floor01
  span_m: 2.09
- from: [8.71, 0.3]
  to: [16.2, 0.3]
  height_m: 3.32
  texture: etr:rock06
  span_m: 2.22
- from: [16.94, 0.3]
  to: [23.97, 0.3]
  height_m: 3.55
  texture: etr:rock05
  span_m: 2.72
- from: [24.89, 0.3]
  to: [28.04, 0.3]
  height_m: 4.77
  texture: etr:pave02
  span_m: 2.41
- from: [0.5, 11.67]
  to: [10.15, 11.67]
  height_m: 3.45
  texture: etr:rock03
  span_m: 1.93
- from: [10.67, 11.67]
  to: [17.4, 11.67]
  height_m: 4.18
  texture: etr:rock05
  span_m: 2.09
- from: [18.52, 11.67]
  to: [26.33, 11.67]
  height_m: 4.82
  texture: etr:rock05
  span_m: 1.7
obstacles:
- kind: box
  center: [17.99, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:immunohistochemistry
- kind: box
  center: [10.57, 8.47]
  size: [4.2, 1.8, 1.5]
  texture: skimage:hubble_deep_field
- kind: box
  center: [18.32, 8.47]
  size: [4.2, 1.8, 1.5]
  texture: skimage:astronaut
- kind: box
  center: [12.51, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
start:
  center: [2.5, 5.99]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.99]
- [26.04, 5.99]
