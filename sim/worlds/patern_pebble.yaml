# PATERN environment 2: pebble pavement, a terrain PATERN- never saw: it looks like loose rock but feels
# like cement. The field is paved with it round a block of marble rocks (on the straight line) and a
# lawn; start and goal stand on cement. The operator prefers the pavement.
name: patern_pebble
description: pebble pavement round a marble-rock block and a lawn; cement at start and goal
size_m: [14, 10]
ground: pebble_pavement
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 3.5, 2.5, 6.5]}
  - {terrain: cement, rect: [11.5, 3.5, 14, 6.5]}
  - {terrain: marble_rocks, rect: [4.5, 2.5, 9.5, 7.5]}
  - {terrain: grass, rect: [4.5, 7.5, 9.5, 10]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement, pebble_pavement], [grass], [marble_rocks]]
