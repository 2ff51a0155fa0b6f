# PATERN environment 1: known terrains only. A block of marble rocks fills the field from the straight
# line to the far fence, with a band of lawn along its near side; the operator prefers the cement lane
# round them (cement > grass > marble rocks).
name: patern_known
description: known terrains only; marble rocks from the straight line to the far fence, a lawn band, a cement lane
size_m: [14, 10]
ground: cement
lighting: day
fence: true
regions:
  - {terrain: grass, rect: [4.5, 2.5, 9.5, 4.0]}
  - {terrain: marble_rocks, rect: [4.5, 4.0, 9.5, 10]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement], [grass], [marble_rocks]]
