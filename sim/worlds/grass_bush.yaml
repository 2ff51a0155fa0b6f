# Grass and bush side by side: they look alike and feel different. The straight line runs through
# the bush; the operator prefers the grass beside it.
name: grass_bush
description: a bush patch on the straight line, grass around it; operator prefers grass over bush
size_m: [14, 8]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: bush, rect: [4.0, 2.5, 10.0, 6.0]}
  - {terrain: cement, rect: [0, 3.5, 2.0, 5.0]}
obstacles: []
start: {center: [1.0, 4.25], radius_m: 0.3, yaw_deg: 0}
goal: {center: [13.0, 4.25], radius_m: 0.6}
route: [[1.0, 4.25], [3.0, 4.25], [5.0, 1.4], [9.0, 1.4], [11.0, 4.25], [13.0, 4.25]]
preference: [[cement, grass], [bush]]
