# VOILA's road track 4 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(4); tests check the file still matches it.
name: road_track_04
description: 'road track 4 (held out): a 39 m street 6.0 m wide, 2 parked cars'
size_m: [40.86, 11.02]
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
  rect: [1.0, 2.5, 39.86, 8.52]
walls:
- from: [1.0, 2.5]
  to: [39.86, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 8.52]
  to: [39.86, 8.52]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [10.4, 0.3]
  height_m: 3.24
  texture: etr:rock01
  span_m: 2.06
- from: [11.7, 0.3]
  to: [18.4, 0.3]
  height_m: 5.61
  texture: etr:floor01
  span_m: 2.32
- from: [19.8, 0.3]
  to: [27.71, 0.3]
  height_m: 4.29
  texture: etr:pave01
  span_m: 2.98
- from: [28.58, 0.3]
  to: [38.46, 0.3]
  height_m: 5.79
  texture: etr:rock03
  span_m: 1.77
- from: [0.5, 10.72]
  to: [10.27, 10.72]
  height_m: 5.0
  texture: etr:pave01
  span_m: 2.25
- from: [11.26, 10.72]
  to: [19.26, 10.72]
  height_m: 5.88
  texture: etr:pave01
  span_m: 2.02
- from: [19.98, 10.72]
  to: [28.07, 10.72]
  height_m: 4.92
  texture: etr:rock06
  span_m: 2.37
- from: [28.84, 10.72]
  to: [38.56, 10.72]
  height_m: 4.48
  texture: etr:rock06
  span_m: 2.51
obstacles:
- kind: box
  center: [32.84, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:astronaut
- kind: box
  center: [18.53, 7.52]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
start:
  center: [2.5, 5.51]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.51]
- [38.36, 5.51]
