# PATERN environment 1: known terrains only. A block of marble rocks on the straight line, a lawn beyond
# it; the operator prefers the cement round the other side.
name: patern_known
description: known terrains only; marble-rock block on the straight line, a lawn beyond it, cement round it
size_m: [14, 10]
ground: cement
lighting: day
fence: true
regions:
  - {terrain: marble_rocks, rect: [4.5, 2.5, 9.5, 7.5]}
  - {terrain: grass, rect: [4.5, 7.5, 9.5, 10]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement], [grass], [marble_rocks]]
