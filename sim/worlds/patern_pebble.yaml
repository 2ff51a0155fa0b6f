# PATERN environment 2: pebble pavement, a terrain PATERN- never saw, looks like loose rock but feels
# like cement. The lane round the lawn is pebble pavement; the operator prefers it to the lawn.
name: patern_pebble
description: the lane is pebble pavement (looks new, feels like cement); lawn and marble rocks inside
size_m: [14, 10]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 1.0, 2.4, 6.0]}
  - {terrain: pebble_pavement, rect: [2.4, 1.0, 11.6, 2.6]}
  - {terrain: cement, rect: [11.6, 1.0, 14, 6.0]}
  - {terrain: marble_rocks, rect: [4.5, 3.4, 9.5, 7.6]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
route: [[1.2, 5.0], [1.2, 1.8], [12.8, 1.8], [12.8, 5.0]]   # the waypoint driver follows the lane
preference: [[cement, pebble_pavement], [grass], [marble_rocks]]
