# SCAND's "narrow doorway": a wall across the room with a 1.6 m door; a person comes through it towards
# the robot as the robot drives for it, so one of them must wait or give way.
name: social_doorway
description: a 1.6 m doorway in a wall across the room, a person coming through the other way
size_m: [14, 8]
ground: cement
lighting: day
fence: true
walls:
  - {from: [7.0, 0], to: [7.0, 3.2], height_m: 2.5, thickness_m: 0.2, texture: "etr:pave02"}
  - {from: [7.0, 4.8], to: [7.0, 8], height_m: 2.5, thickness_m: 0.2, texture: "etr:pave02"}
start: {center: [1.5, 4.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [12.5, 4.0], radius_m: 0.6}
people:
  - {start: [12.5, 4.5], goal: [1.0, 3.5], speed_mps: 1.1, start_s: 1.5}
