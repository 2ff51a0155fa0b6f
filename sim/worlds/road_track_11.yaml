# VOILA's road track 11 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(11); tests check the file still matches it.
name: road_track_11
description: 'road track 11 (held out): a 23 m street 6.0 m wide, 3 parked cars'
size_m: [24.57, 11.0]
ground: cement
brightness: 0.73
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 23.57, 8.5]
walls:
- from: [1.0, 2.5]
  to: [23.57, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 8.5]
  to: [23.57, 8.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [8.91, 0.3]
  height_m: 3.09
  texture: etr:rock01
  span_m: 2.89
- from: [9.48, 0.3]
  to: [16.0, 0.3]
  height_m: 5.84
  texture: etr:pave02
  span_m: 2.43
- from: [16.87, 0.3]
  to: [24.07, 0.3]
  height_m: 4.99
  texture: etr:rock06
  span_m: 1.71
- from: [0.5, 10.7]
  to: [9.18, 10.7]
  height_m: 4.54
  texture: etr:pave02
  span_m: 2.73
- from: [10.23, 10.7]
  to: [20.15, 10.7]
  height_m: 3.61
  texture: etr:rock05
  span_m: 2.23
- from: [21.0, 10.7]
  to: [24.07, 10.7]
  height_m: 3.71
  texture: etr:rock01
  span_m: 2.7
obstacles:
- kind: box
  center: [10.34, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coffee
- kind: box
  center: [16.64, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:astronaut
- kind: box
  center: [10.92, 7.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coins
start:
  center: [2.5, 5.5]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.5]
- [22.07, 5.5]
