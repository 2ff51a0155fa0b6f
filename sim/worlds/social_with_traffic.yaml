# SCAND's "with traffic": five people walk down a 5 m corridor in the robot's direction, some slower than
# it, some about as fast.
name: social_with_traffic
description: walking with the traffic in a 5 m corridor, five people ahead going the same way
size_m: [20, 6]
ground: cement
lighting: day
walls:
  - {from: [0, 0.5], to: [20, 0.5], height_m: 2.5, texture: "etr:pave02"}
  - {from: [0, 5.5], to: [20, 5.5], height_m: 2.5, texture: "etr:pave02"}
start: {center: [1.5, 3.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [18.5, 3.0], radius_m: 0.6}
people:
  - {start: [4.0, 1.6], goal: [19.5, 1.6], speed_mps: 0.9}
  - {start: [5.5, 3.2], goal: [19.5, 3.2], speed_mps: 0.7}
  - {start: [7.0, 4.4], goal: [19.5, 4.4], speed_mps: 1.0}
  - {start: [8.5, 2.2], goal: [19.5, 2.2], speed_mps: 0.8}
  - {start: [10.0, 3.9], goal: [19.5, 3.9], speed_mps: 0.6}
