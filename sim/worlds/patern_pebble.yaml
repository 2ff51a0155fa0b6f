# PATERN environment 2: pebble pavement, a terrain PATERN- never saw: it looks like loose rock but feels
# like cement. A block of marble rocks fills the field from the straight line to the far fence, a lawn
# band along its near side; the pavement runs round them. Start and goal stand on cement.
name: patern_pebble
description: pebble pavement round a lawn band and a marble-rock block that reaches the far fence; cement at start and goal
size_m: [14, 10]
ground: pebble_pavement
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 3.5, 2.5, 6.5]}
  - {terrain: cement, rect: [11.5, 3.5, 14, 6.5]}
  - {terrain: grass, rect: [4.5, 2.5, 9.5, 4.0]}
  - {terrain: marble_rocks, rect: [4.5, 4.0, 9.5, 10]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement, pebble_pavement], [grass], [marble_rocks]]
