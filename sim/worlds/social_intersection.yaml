# SCAND's "intersection" (a T-junction): the robot drives east along the main corridor; two people come
# out of the side corridor to the north and cross its path southwards, one after the other.
name: social_intersection
description: a T-junction, people crossing the robot's corridor from the side branch
size_m: [16, 12]
ground: cement
lighting: day
walls:
  - {from: [0, 3.0], to: [16, 3.0], height_m: 2.5, texture: "etr:pave02"}
  - {from: [0, 6.6], to: [6.4, 6.6], height_m: 2.5, texture: "etr:pave02"}
  - {from: [9.6, 6.6], to: [16, 6.6], height_m: 2.5, texture: "etr:pave02"}
  - {from: [6.4, 6.6], to: [6.4, 12], height_m: 2.5, texture: "etr:pave02"}
  - {from: [9.6, 6.6], to: [9.6, 12], height_m: 2.5, texture: "etr:pave02"}
start: {center: [1.5, 4.8], radius_m: 0.2, yaw_deg: 0}
goal: {center: [14.5, 4.8], radius_m: 0.6}
people:
  - {start: [8.0, 11.0], goal: [8.0, 3.6], speed_mps: 1.1, start_s: 2.0}
  - {start: [7.3, 11.5], goal: [9.0, 3.6], speed_mps: 1.2, start_s: 4.0}
