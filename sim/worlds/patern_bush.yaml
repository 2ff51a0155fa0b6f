# PATERN environment 3: bush (novel: looks like grass, feels rough) from the straight line to the far
# fence, and tree shadows over the cement round it (novel looks of a known terrain). The operator prefers
# the cement, shaded or not, and likes bush least.
name: patern_bush
description: bush from the straight line to the far fence, a lawn band, tree shadows over the cement round them
size_m: [14, 10]
ground: cement
lighting: day
fence: true
regions:
  - {terrain: grass, rect: [4.5, 2.5, 9.5, 4.0]}
  - {terrain: bush, rect: [4.5, 4.0, 9.5, 10]}
shadows:
  - {center: [3.0, 3.0], radius_m: 1.6, darkness: 0.55}
  - {center: [6.0, 1.2], radius_m: 1.7, darkness: 0.55}
  - {center: [9.0, 1.5], radius_m: 1.5, darkness: 0.5}
  - {center: [11.5, 3.5], radius_m: 1.5, darkness: 0.5}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement], [grass], [bush]]
