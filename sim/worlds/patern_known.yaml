# PATERN environment 1: known terrains only. A cement lane runs round a lawn with a block of marble
# rocks on the straight line; the operator prefers the lane.
name: patern_known
description: known terrains only; cement lane round a lawn and a marble-rock block
size_m: [14, 10]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 1.0, 2.4, 6.0]}
  - {terrain: cement, rect: [2.4, 1.0, 11.6, 2.6]}
  - {terrain: cement, rect: [11.6, 1.0, 14, 6.0]}
  - {terrain: marble_rocks, rect: [4.5, 3.4, 9.5, 7.6]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
route: [[1.2, 5.0], [1.2, 1.8], [12.8, 1.8], [12.8, 5.0]]   # the waypoint driver follows the lane
preference: [[cement], [grass], [marble_rocks]]
