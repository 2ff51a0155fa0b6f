# PATERN environment 3: bush (novel: looks like grass, feels rough) and tree shadows over the cement
# lane (novel looks of a known terrain). The straight line crosses the bush; the lane is preferred.
name: patern_bush
description: bush block on the straight line, tree shadows over the cement lane and the lawn
size_m: [14, 10]
ground: grass
lighting: day
fence: true
regions:
  - {terrain: cement, rect: [0, 1.0, 2.4, 6.0]}
  - {terrain: cement, rect: [2.4, 1.0, 11.6, 2.6]}
  - {terrain: cement, rect: [11.6, 1.0, 14, 6.0]}
  - {terrain: bush, rect: [4.5, 3.4, 9.5, 7.6]}
shadows:
  - {center: [3.5, 1.6], radius_m: 1.5, darkness: 0.55}
  - {center: [7.0, 2.0], radius_m: 1.7, darkness: 0.55}
  - {center: [10.5, 1.4], radius_m: 1.4, darkness: 0.5}
  - {center: [12.6, 4.6], radius_m: 1.4, darkness: 0.5}
  - {center: [6.0, 8.6], radius_m: 1.6, darkness: 0.5}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
route: [[1.2, 5.0], [1.2, 1.8], [12.8, 1.8], [12.8, 5.0]]   # the waypoint driver follows the lane
preference: [[cement], [grass], [bush]]
