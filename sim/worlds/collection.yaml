# The thesis's data collection (chapter 4): one area per terrain of the library, every terrain once.
# Ten 2.5 m strips side by side across the 25 m long axis, so the exploration driver, which sweeps
# between the two ends with random curvature and speed, crosses every terrain on each full leg;
# it starts in the middle, so a first half leg and one full leg fit in 60 s:
# a 60 s run at 0.5-1.1 m/s drives over all ten. Cement and marble rocks sit in the middle, where
# both legs cross them away from the turns at the ends.
name: collection
description: data collection, one strip per terrain (10 terrains, 2.5 m wide, 10 m long)
size_m: [25, 10]
ground: dirt
lighting: day
regions:
  - {terrain: sand, rect: [2.5, 0, 5.0, 10]}
  - {terrain: pebble_pavement, rect: [5.0, 0, 7.5, 10]}
  - {terrain: red_bricks, rect: [7.5, 0, 10.0, 10]}
  - {terrain: cement, rect: [10.0, 0, 12.5, 10]}
  - {terrain: marble_rocks, rect: [12.5, 0, 15.0, 10]}
  - {terrain: yellow_bricks, rect: [15.0, 0, 17.5, 10]}
  - {terrain: grass, rect: [17.5, 0, 20.0, 10]}
  - {terrain: bush, rect: [20.0, 0, 22.5, 10]}
  - {terrain: mulch, rect: [22.5, 0, 25.0, 10]}
obstacles: []
start: {center: [12.5, 5.0], radius_m: 0.3, yaw_deg: 180}
preference: [[cement, pebble_pavement], [red_bricks, yellow_bricks], [dirt], [grass], [sand, mulch], [marble_rocks], [bush]]
