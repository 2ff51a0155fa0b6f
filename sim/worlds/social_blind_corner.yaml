# SCAND's "blind corner": an L-shaped 3 m corridor; a person comes round the corner from the north as the
# robot, coming from the west, turns it; neither sees the other until the corner.
name: social_blind_corner
description: an L-shaped 3 m corridor, a person coming round the corner the other way
size_m: [12, 12]
ground: cement
lighting: day
walls:
  - {from: [0, 1.0], to: [10.0, 1.0], height_m: 2.5, texture: "etr:pave02"}
  - {from: [10.0, 1.0], to: [10.0, 12], height_m: 2.5, texture: "etr:pave02"}
  - {from: [0, 4.0], to: [7.0, 4.0], height_m: 2.5, texture: "etr:pave02"}
  - {from: [7.0, 4.0], to: [7.0, 12], height_m: 2.5, texture: "etr:pave02"}
start: {center: [1.5, 2.5], radius_m: 0.2, yaw_deg: 0}
goal: {center: [8.5, 10.5], radius_m: 0.6}
route: [[1.5, 2.5], [8.5, 2.5], [8.5, 10.5]]
people:
  - {start: [8.5, 11.5], goal: [1.0, 2.5], speed_mps: 1.2, start_s: 3.0}
