# Two equally preferred terrains (the thesis's environment 6(b)): red and yellow bricks tie, mulch
# blocks the straight line; going round on either brick is as good.
name: equal_bricks
description: red and yellow brick areas that tie in preference, a mulch bed on the straight line
size_m: [14, 8]
ground: red_bricks
lighting: day
fence: true
regions:
  - {terrain: yellow_bricks, rect: [0, 4.0, 14, 8.0]}
  - {terrain: mulch, rect: [5.0, 1.6, 9.0, 4.0]}
obstacles: []
start: {center: [1.2, 3.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 3.0], radius_m: 0.6}
preference: [[red_bricks, yellow_bricks], [mulch]]
