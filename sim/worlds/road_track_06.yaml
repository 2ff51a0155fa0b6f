# VOILA's road track 6 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(6); tests check the file still matches it.
name: road_track_06
description: 'road track 6 (held out): a 31 m street 5.7 m wide, 2 parked cars'
size_m: [32.76, 10.69]
ground: cement
brightness: 1.23
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 31.76, 8.19]
walls:
- from: [1.0, 2.5]
  to: [31.76, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 8.19]
  to: [31.76, 8.19]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [7.98, 0.3]
  height_m: 4.12
  texture: etr:rock01
  span_m: 2.45
- from: [9.15, 0.3]
  to: [16.47, 0.3]
  height_m: 5.04
  texture: etr:rock06
  span_m: 1.68
- from: [17.02, 0.3]
  to: [26.42, 0.3]
  height_m: 3.03
  texture: etr:rock06
  span_m: 2.74
- from: [27.71, 0.3]
  to: [32.26, 0.3]
  height_m: 3.62
  texture: etr:rock06
  span_m: 2.77
- from: [0.5, 10.39]
  to: [9.01, 10.39]
  height_m: 3.37
  texture: etr:rock03
  span_m: 2.25
- from: [10.27, 10.39]
  to: [18.43, 10.39]
  height_m: 3.32
  texture: etr:pave02
  span_m: 2.8
- from: [19.07, 10.39]
  to: [26.83, 10.39]
  height_m: 4.76
  texture: etr:rock05
  span_m: 2.13
- from: [28.22, 10.39]
  to: [32.26, 10.39]
  height_m: 4.62
  texture: etr:rock05
  span_m: 2.96
obstacles:
- kind: box
  center: [13.05, 7.19]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coffee
- kind: box
  center: [22.34, 7.19]
  size: [4.2, 1.8, 1.5]
  texture: skimage:retina
start:
  center: [2.5, 5.34]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.34]
- [30.26, 5.34]
