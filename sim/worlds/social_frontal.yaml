# SCAND's "frontal approach": a person walks down a 3.6 m corridor straight at the robot, which drives
# the other way. Each trial moves the person's start and goal up to 0.3 m and the robot's start 0.2 m.
name: social_frontal
description: frontal approach in a 3.6 m corridor, one person walking towards the robot
size_m: [16, 5]
ground: cement
lighting: day
walls:
  - {from: [0, 0.7], to: [16, 0.7], height_m: 2.5, texture: "etr:pave02"}
  - {from: [0, 4.3], to: [16, 4.3], height_m: 2.5, texture: "etr:pave02"}
start: {center: [1.5, 2.5], radius_m: 0.2, yaw_deg: 0}
goal: {center: [14.0, 2.5], radius_m: 0.6}
people:
  - {start: [15.0, 2.5], goal: [0.8, 2.5], speed_mps: 1.2, start_s: 1.0}
