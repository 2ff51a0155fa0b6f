# VOILA's road track 9 (the thesis's AirSim experiment; tracks 1 and 2 train, 3 to 12 are held out).
# Written from alignav.sim.roads.road_track(9); tests check the file still matches it.
name: road_track_09
description: 'road track 9 (held out): a 37 m street 5.6 m wide, 4 parked cars'
size_m: [39.4, 10.57]
ground: cement
brightness: 0.99
terrains:
  asphalt:
    description: asphalt road
    photos: ['etr:rock07']
    photo_span_m: 1.5
    tint: [0.45, 0.45, 0.5]
    feels_like: cement
regions:
- terrain: asphalt
  rect: [1.0, 2.5, 38.4, 8.07]
walls:
- from: [1.0, 2.5]
  to: [38.4, 2.5]
  height_m: 0.15
  thickness_m: 0.15
- from: [1.0, 8.07]
  to: [38.4, 8.07]
  height_m: 0.15
  thickness_m: 0.15
- from: [0.5, 0.3]
  to: [8.91, 0.3]
  height_m: 5.33
  texture: etr:floor01
  span_m: 2.87
- from: [10.27, 0.3]
  to: [19.94, 0.3]
  height_m: 3.08
  texture: etr:rock03
  span_m: 2.16
- from: [20.92, 0.3]
  to: [27.18, 0.3]
  height_m: 3.02
  texture: etr:pave02
  span_m: 2.97
- from: [28.46, 0.3]
  to: [35.72, 0.3]
  height_m: 5.12
  texture: etr:rock03
  span_m: 1.95
- from: [36.96, 0.3]
  to: [38.9, 0.3]
  height_m: 5.35
  texture: etr:rock03
  span_m: 2.98
- from: [0.5, 10.27]
  to: [10.15, 10.27]
  height_m: 5.12
  texture: etr:rock06
  span_m: 2.33
- from: [11.57, 10.27]
  to: [17.93, 10.27]
  height_m: 4.11
  texture: etr:rock03
  span_m: 2.22
- from: [19.22, 10.27]
  to: [26.0, 10.27]
  height_m: 3.19
  texture: etr:floor01
  span_m: 1.69
- from: [27.46, 10.27]
  to: [33.99, 10.27]
  height_m: 3.68
  texture: etr:pave01
  span_m: 2.44
- from: [35.27, 10.27]
  to: [38.9, 10.27]
  height_m: 5.79
  texture: etr:rock05
  span_m: 2.64
obstacles:
- kind: box
  center: [27.67, 7.07]
  size: [4.2, 1.8, 1.5]
  texture: skimage:astronaut
- kind: box
  center: [14.19, 7.07]
  size: [4.2, 1.8, 1.5]
  texture: skimage:rocket
- kind: box
  center: [27.24, 3.5]
  size: [4.2, 1.8, 1.5]
  texture: skimage:coins
- kind: box
  center: [21.63, 7.07]
  size: [4.2, 1.8, 1.5]
  texture: skimage:immunohistochemistry
start:
  center: [2.5, 5.29]
  radius_m: 0.3
  yaw_deg: 0
route:
- [2.5, 5.29]
- [36.9, 5.29]
