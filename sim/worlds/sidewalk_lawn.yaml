# A sidewalk that bends round a lawn: the straight line from start to goal crosses grass, the
# preferred path follows the cement (the thesis's environment with a detour worth taking).
name: sidewalk_lawn
description: L-shaped cement sidewalk around a lawn; operator prefers cement over grass
size_m: [14, 9]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 0.8, 12.6, 2.4]}
  - {terrain: cement, rect: [11.0, 2.4, 12.6, 9]}
obstacles:
  - {kind: cylinder, center: [6.0, 6.5], radius: 0.25, height: 2.5}
start: {center: [1.2, 1.6], radius_m: 0.3, yaw_deg: 0}
goal: {center: [11.8, 7.8], radius_m: 0.6}
route: [[1.2, 1.6], [11.8, 1.6], [11.8, 7.8]]
preference: [[cement], [grass]]
