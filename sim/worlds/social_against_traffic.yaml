# SCAND's "against traffic": five people come down a 5 m corridor towards the robot, one after another.
name: social_against_traffic
description: against the traffic in a 5 m corridor, five people coming the other way
size_m: [20, 6]
ground: cement
lighting: day
walls:
  - {from: [0, 0.5], to: [20, 0.5], height_m: 2.5, texture: "etr:pave02"}
  - {from: [0, 5.5], to: [20, 5.5], height_m: 2.5, texture: "etr:pave02"}
start: {center: [1.5, 3.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [18.5, 3.0], radius_m: 0.6}
people:
  - {start: [19.0, 1.8], goal: [0.5, 1.8], speed_mps: 1.1, start_s: 0.0}
  - {start: [19.0, 3.6], goal: [0.5, 3.6], speed_mps: 1.2, start_s: 1.5}
  - {start: [19.0, 2.6], goal: [0.5, 2.6], speed_mps: 1.0, start_s: 3.0}
  - {start: [19.0, 4.4], goal: [0.5, 4.4], speed_mps: 1.3, start_s: 4.5}
  - {start: [19.0, 3.0], goal: [0.5, 3.0], speed_mps: 1.1, start_s: 6.0}
