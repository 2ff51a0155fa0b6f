# VOILA's hallway patrol (dissertation chapter 3): a rectangular loop of corridors, patrolled clockwise by
# taking the first right at each corner, past an alcove off the north corridor, to the last corner (a
# demonstration that ended where it began would look, at its end, like its start). Each corridor has its own
# wall picture; posters and doors every few metres (each poster its own picture) and benches and bins
# along the walls give the camera landmarks, as a real building's notice boards and doors do.
# Written by a script once (posters placed every 3 m on each wall); edit it as any world file.
name: hallway_patrol
description: a 50 m loop of 2.4 m corridors round an inner block; patrol clockwise, first right at each corner
size_m: [20, 17]
ground: cement
brightness: 0.95
walls:
- from: [1, 1]
  to: [19, 1]
  height_m: 2.5
  texture: etr:pave02
  span_m: 1.5
- from: [19, 1]
  to: [19, 13]
  height_m: 2.5
  texture: etr:rock05
  span_m: 2.0
- from: [19, 13]
  to: [11.4, 13]
  height_m: 2.5
  texture: etr:pave01
  span_m: 1.5
- from: [9, 13]
  to: [1, 13]
  height_m: 2.5
  texture: etr:pave01
  span_m: 1.5
- from: [1, 13]
  to: [1, 1]
  height_m: 2.5
  texture: etr:rock07
  span_m: 2.0
- from: [9, 13]
  to: [9, 16]
  height_m: 2.5
  texture: etr:floor02
  span_m: 1.0
- from: [11.4, 13]
  to: [11.4, 16]
  height_m: 2.5
  texture: etr:floor02
  span_m: 1.0
- from: [9, 16]
  to: [11.4, 16]
  height_m: 2.5
  texture: etr:floor02
  span_m: 1.0
- from: [3.4, 3.4]
  to: [16.6, 3.4]
  height_m: 2.5
  texture: etr:rock01
  span_m: 2.0
- from: [16.6, 3.4]
  to: [16.6, 10.6]
  height_m: 2.5
  texture: etr:rock04
  span_m: 2.0
- from: [16.6, 10.6]
  to: [3.4, 10.6]
  height_m: 2.5
  texture: etr:rock03
  span_m: 2.0
- from: [3.4, 10.6]
  to: [3.4, 3.4]
  height_m: 2.5
  texture: etr:rock06
  span_m: 2.0
obstacles:
- kind: box
  center: [1.03, 2.5]
  size: [0.04, 1.0, 1.0]
  texture: skimage:coins
  elevation_m: 0.7
- kind: box
  center: [3.37, 4.0]
  size: [0.04, 1.0, 1.0]
  texture: etr:pebbles01
  elevation_m: 0.7
- kind: box
  center: [18.97, 3.2]
  size: [0.04, 1.0, 1.0]
  texture: skimage:hubble_deep_field
  elevation_m: 0.7
- kind: box
  center: [16.63, 4.5]
  size: [0.04, 1.0, 1.0]
  texture: etr:ice01
  elevation_m: 0.7
- kind: box
  center: [1.03, 5.5]
  size: [0.04, 1.0, 1.0]
  texture: etr:rock02
  elevation_m: 0.7
- kind: box
  center: [3.37, 7.0]
  size: [0.04, 1.0, 1.0]
  texture: etr:rock04
  elevation_m: 0.7
- kind: box
  center: [18.97, 6.2]
  size: [0.04, 1.0, 1.0]
  texture: etr:grass01
  elevation_m: 0.7
- kind: box
  center: [16.63, 7.5]
  size: [0.04, 1.0, 1.0]
  texture: skimage:rocket
  elevation_m: 0.7
- kind: box
  center: [1.03, 8.5]
  size: [0.04, 1.0, 1.0]
  texture: etr:snow01
  elevation_m: 0.7
- kind: box
  center: [3.37, 10.0]
  size: [0.04, 1.0, 1.0]
  texture: etr:dirt01
  elevation_m: 0.7
- kind: box
  center: [18.97, 9.2]
  size: [0.04, 1.0, 1.0]
  texture: etr:grass03
  elevation_m: 0.7
- kind: box
  center: [1.03, 11.5]
  size: [0.04, 1.0, 1.0]
  texture: skimage:moon
  elevation_m: 0.7
- kind: box
  center: [18.97, 12.2]
  size: [0.04, 1.0, 1.0]
  texture: skimage:astronaut
  elevation_m: 0.7
- kind: box
  center: [3.0, 12.97]
  size: [1.0, 0.04, 1.0]
  texture: etr:rock06
  elevation_m: 0.7
- kind: box
  center: [4.5, 10.63]
  size: [1.0, 0.04, 1.0]
  texture: etr:rock03
  elevation_m: 0.7
- kind: box
  center: [3.8, 1.03]
  size: [1.0, 0.04, 1.0]
  texture: skimage:text
  elevation_m: 0.7
- kind: box
  center: [5.2, 3.37]
  size: [1.0, 0.04, 1.0]
  texture: skimage:camera
  elevation_m: 0.7
- kind: box
  center: [6.0, 12.97]
  size: [1.0, 0.04, 1.0]
  texture: skimage:colorwheel
  elevation_m: 0.7
- kind: box
  center: [7.5, 10.63]
  size: [1.0, 0.04, 1.0]
  texture: skimage:coffee
  elevation_m: 0.7
- kind: box
  center: [6.8, 1.03]
  size: [1.0, 0.04, 1.0]
  texture: etr:pebbles04
  elevation_m: 0.7
- kind: box
  center: [8.2, 3.37]
  size: [1.0, 0.04, 1.0]
  texture: skimage:retina
  elevation_m: 0.7
- kind: box
  center: [10.5, 10.63]
  size: [1.0, 0.04, 1.0]
  texture: etr:pebbles05
  elevation_m: 0.7
- kind: box
  center: [9.8, 1.03]
  size: [1.0, 0.04, 1.0]
  texture: etr:mud01
  elevation_m: 0.7
- kind: box
  center: [11.2, 3.37]
  size: [1.0, 0.04, 1.0]
  texture: skimage:immunohistochemistry
  elevation_m: 0.7
- kind: box
  center: [12.0, 12.97]
  size: [1.0, 0.04, 1.0]
  texture: etr:floor01
  elevation_m: 0.7
- kind: box
  center: [13.5, 10.63]
  size: [1.0, 0.04, 1.0]
  texture: etr:pave01
  elevation_m: 0.7
- kind: box
  center: [12.8, 1.03]
  size: [1.0, 0.04, 1.0]
  texture: skimage:chelsea
  elevation_m: 0.7
- kind: box
  center: [14.2, 3.37]
  size: [1.0, 0.04, 1.0]
  texture: etr:sand01
  elevation_m: 0.7
- kind: box
  center: [15.0, 12.97]
  size: [1.0, 0.04, 1.0]
  texture: skimage:page
  elevation_m: 0.7
- kind: box
  center: [15.8, 1.03]
  size: [1.0, 0.04, 1.0]
  texture: skimage:horse
  elevation_m: 0.7
- kind: box
  center: [14.5, 12.97]
  size: [0.9, 0.04, 2.0]
  texture: etr:floor01
- kind: box
  center: [18.97, 4.0]
  size: [0.04, 0.9, 2.0]
  texture: etr:floor01
- kind: box
  center: [16.63, 6.0]
  size: [0.04, 0.9, 2.0]
  texture: etr:floor01
- kind: box
  center: [1.03, 7.6]
  size: [0.04, 0.9, 2.0]
  texture: etr:floor01
- kind: box
  center: [1.22, 9.5]
  size: [0.4, 1.4, 0.45]
  texture: etr:floor02
- kind: box
  center: [13.0, 12.78]
  size: [1.4, 0.4, 0.45]
  texture: etr:floor02
- kind: cylinder
  center: [18.75, 11.0]
  radius: 0.22
  height: 0.8
- kind: box
  center: [8.0, 1.22]
  size: [1.4, 0.4, 0.45]
  texture: etr:floor02
- kind: cylinder
  center: [3.65, 5.0]
  radius: 0.22
  height: 0.8
start:
  center: [2.2, 4.5]
  radius_m: 0.2
  yaw_deg: 90
route:
- [2.2, 4.5]
- [2.2, 11.8]
- [17.8, 11.8]
- [17.8, 2.2]
- [3.6, 2.2]
