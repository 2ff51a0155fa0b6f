# Daytime data on the terrains PATERN's evaluation adds (the thesis's extra trajectories for the RCA and
# fully supervised baselines, never used by PATERN): pebble pavement, cement under tree shadows, bush.
name: patern_novel_collection
description: daytime data on the novel terrains (baselines only), pebble pavement / shaded cement / bush
size_m: [15, 8]
ground: cement
lighting: day
regions:
  - {terrain: pebble_pavement, rect: [0, 0, 5, 8]}
  - {terrain: bush, rect: [10, 0, 15, 8]}
shadows:
  - {center: [6.5, 2.0], radius_m: 1.6, darkness: 0.55}
  - {center: [8.5, 5.5], radius_m: 1.8, darkness: 0.55}
  - {center: [12.0, 3.0], radius_m: 1.6, darkness: 0.5}
obstacles: []
start: {center: [7.5, 4.0], radius_m: 0.3, yaw_deg: 0}
preference: [[cement, pebble_pavement], [grass], [marble_rocks, bush]]
