# The straight line is the preferred path: a straight sidewalk from start to goal through a lawn.
# A purely geometric planner succeeds here too.
name: sidewalk_straight
description: straight cement sidewalk from start to goal through a lawn
size_m: [14, 8]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 3.0, 14, 5.0]}
obstacles:
  - {kind: cylinder, center: [7.0, 6.5], radius: 0.3, height: 3.0}
start: {center: [1.2, 4.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [12.8, 4.0], radius_m: 0.6}
preference: [[cement], [grass]]
