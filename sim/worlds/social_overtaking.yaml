# SCAND's "overtaking": a person strolls down a 3.6 m corridor ahead of the robot, in its direction, at
# half its speed; the robot must pass them.
name: social_overtaking
description: overtaking a slow walker in a 3.6 m corridor
size_m: [18, 5]
ground: cement
lighting: day
walls:
  - {from: [0, 0.7], to: [18, 0.7], height_m: 2.5, texture: "etr:pave02"}
  - {from: [0, 4.3], to: [18, 4.3], height_m: 2.5, texture: "etr:pave02"}
start: {center: [1.5, 2.5], radius_m: 0.2, yaw_deg: 0}
goal: {center: [16.5, 2.5], radius_m: 0.6}
people:
  - {start: [4.0, 2.4], goal: [17.5, 2.4], speed_mps: 0.5}
