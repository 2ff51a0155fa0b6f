# PATERN's pre-adaptation data (chapter 4): the three known terrains in daylight, one 5 m strip each
# across the long axis, so every exploration leg crosses all three. The operator's order over them:
# cement > grass > marble rocks, as in the thesis.
name: patern_collection
description: PATERN pre-adaptation data, cement / grass / marble rocks strips, daylight
size_m: [15, 8]
ground: grass
lighting: day
regions:
  - {terrain: cement, rect: [0, 0, 5, 8]}
  - {terrain: marble_rocks, rect: [10, 0, 15, 8]}
obstacles: []
start: {center: [7.5, 4.0], radius_m: 0.3, yaw_deg: 0}
preference: [[cement], [grass], [marble_rocks]]
