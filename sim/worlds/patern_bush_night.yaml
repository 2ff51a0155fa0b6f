# PATERN environment 3 at night: the bush block from the straight line to the far fence, cement round
# it. No sun, so no tree shadows, but the headlight makes every terrain look new.
name: patern_bush_night
description: environment 3 at night (no sun, so no tree shadows; every terrain looks new)
size_m: [14, 10]
ground: cement
lighting: night
fence: true
regions:
  - {terrain: grass, rect: [4.5, 2.5, 9.5, 4.0]}
  - {terrain: bush, rect: [4.5, 4.0, 9.5, 10]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement], [grass], [bush]]
