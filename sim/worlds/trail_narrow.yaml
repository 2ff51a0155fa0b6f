# A narrow cement trail winding through a large lawn (the thesis's environment 1): the straight line
# to the goal cuts across the grass; the preferred route stays on the 1.8 m wide trail.
name: trail_narrow
description: narrow S-shaped cement trail through a lawn; operator prefers cement over grass
size_m: [14, 9]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 1.2, 6.0, 3.0]}
  - {terrain: cement, rect: [4.2, 3.0, 6.0, 5.2]}
  - {terrain: cement, rect: [4.2, 5.2, 14, 7.0]}
obstacles:
  - {kind: cylinder, center: [10.0, 3.0], radius: 0.3, height: 3.0}
start: {center: [1.2, 2.1], radius_m: 0.2, yaw_deg: 0}
goal: {center: [12.8, 6.1], radius_m: 0.6}
preference: [[cement], [grass]]
