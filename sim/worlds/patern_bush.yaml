# PATERN environment 3: bush (novel: looks like grass, feels rough) on the straight line, a lawn beyond
# it, and tree shadows over the cement round them (novel looks of a known terrain). The operator prefers
# the cement, shaded or not, and likes bush least.
name: patern_bush
description: bush block on the straight line, a lawn beyond it, tree shadows over the cement round them
size_m: [14, 10]
ground: cement
lighting: day
fence: true
regions:
  - {terrain: bush, rect: [4.5, 2.5, 9.5, 7.5]}
  - {terrain: grass, rect: [4.5, 7.5, 9.5, 10]}
shadows:
  - {center: [3.0, 3.0], radius_m: 1.6, darkness: 0.55}
  - {center: [6.0, 1.2], radius_m: 1.7, darkness: 0.55}
  - {center: [9.0, 1.5], radius_m: 1.5, darkness: 0.5}
  - {center: [11.5, 3.5], radius_m: 1.5, darkness: 0.5}
  - {center: [7.0, 8.8], radius_m: 1.6, darkness: 0.5}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement], [grass], [bush]]
