# PATERN environment 3 at night: the bush block on the straight line, the cement lane round it. No sun,
# so no tree shadows, but the headlight makes every terrain look new.
name: patern_bush_night
description: environment 3 at night (no sun, so no tree shadows; every terrain looks new)
size_m: [14, 10]
ground: grass
lighting: night
fence: true
regions:
  - {terrain: cement, rect: [0, 1.0, 2.4, 6.0]}
  - {terrain: cement, rect: [2.4, 1.0, 11.6, 2.6]}
  - {terrain: cement, rect: [11.6, 1.0, 14, 6.0]}
  - {terrain: bush, rect: [4.5, 3.4, 9.5, 7.6]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
route: [[1.2, 5.0], [1.2, 1.8], [12.8, 1.8], [12.8, 5.0]]   # the waypoint driver follows the lane
preference: [[cement], [grass], [bush]]
