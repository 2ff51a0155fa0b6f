# VOILA's road track 3 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(3); tests check the file still matches it.
name: road_track_03
description: 'road track 3 (held out): a 22 m street 5.5 m wide, 3 parked cars'
size_m: [23.71, 10.47]
ground: cement
brightness: 0.69
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 22.71, 7.97]
walls:
- from: [1.0, 2.5]
  to: [22.71, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 7.97]
  to: [22.71, 7.97]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [9.71, 0.3]
  height_m: 4.75
  texture: etr:pave01
  span_m: 2.15
- from: [10.69, 0.3]
  to: [17.33, 0.3]
  height_m: 5.2
  texture: etr:pave01
  span_m: 1.67
- from: [18.22, 0.3]
  to: [23.21, 0.3]
  height_m: 4.29
  texture: etr:floor01
  span_m: 2.61
- from: [0.5, 10.17]
  to: [7.64, 10.17]
  height_m: 4.95
  texture: etr:floor01
  span_m: 2.54
- from: [8.43, 10.17]
  to: [14.44, 10.17]
  height_m: 5.92
  texture: etr:rock06
  span_m: 1.97
- from: [15.83, 10.17]
  to: [23.21, 10.17]
  height_m: 4.41
  texture: etr:rock05
  span_m: 2.66
obstacles:
- kind: box
  center: [11.34, 6.97]
  size: [4.2, 1.8, 1.5]
  texture: skimage:colorwheel
- kind: box
  center: [14.67, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coffee
- kind: box
  center: [16.61, 6.97]
  size: [4.2, 1.8, 1.5]
  texture: skimage:retina
start:
  center: [2.5, 5.23]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.23]
- [21.21, 5.23]
