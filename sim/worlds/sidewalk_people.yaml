# Terrain and people together: the L-shaped cement sidewalk of sidewalk_lawn, 3 m wide, with people on it.
# The straight line to the goal crosses the lawn; the operator prefers cement, so the robot keeps to the
# sidewalk and gives way there: it passes a person coming the other way on its side of the sidewalk (or
# stands until they pass), and overtakes a slower one, instead of taking the lawn to keep its distance.
name: sidewalk_people
description: L-shaped 3 m cement sidewalk round a lawn with people on it (head on, and a slow walker ahead); operator prefers cement over grass
size_m: [15, 12.5]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 0.6, 13.2, 3.6]}
  - {terrain: cement, rect: [10.2, 3.6, 13.2, 12.5]}
start: {center: [1.2, 2.1], radius_m: 0.3, yaw_deg: 0}
goal: {center: [11.7, 11.0], radius_m: 0.6}
route: [[1.2, 2.1], [11.7, 2.1], [11.7, 11.0]]
preference: [[cement], [grass]]
people:
  # down the first leg towards the robot, keeping to the robot's right
  - {start: [12.6, 1.5], goal: [0.4, 1.5], speed_mps: 1.0, start_s: 0.5}
  # down the second leg towards the robot when it has turned the corner; stops at the corner's far end
  - {start: [12.4, 12.0], goal: [12.7, 1.0], speed_mps: 1.0, start_s: 10.0}
  # up the second leg ahead of the robot, slower than it: overtaken on the sidewalk
  - {start: [11.2, 4.4], goal: [11.2, 12.2], speed_mps: 0.45, start_s: 10.0}
