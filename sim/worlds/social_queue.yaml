# SCAND's "crossing a queue": six people queue across the robot's way (a line towards a counter at the
# north wall); the robot goes round its end instead of through the gaps between them.
name: social_queue
description: a queue of six standing across the way, to be passed round its end
size_m: [14, 10]
ground: cement
lighting: day
fence: true
obstacles:
  - {kind: box, center: [7.0, 9.5], size: [2.0, 0.8, 1.1]}
start: {center: [1.5, 6.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [12.5, 6.0], radius_m: 0.6}
people:
  - {start: [7.0, 8.6], goal: [7.0, 8.6], jitter_m: 0.0}
  - {start: [7.0, 7.9], goal: [7.0, 7.9], jitter_m: 0.0}
  - {start: [7.0, 7.2], goal: [7.0, 7.2], jitter_m: 0.0}
  - {start: [7.0, 6.5], goal: [7.0, 6.5], jitter_m: 0.0}
  - {start: [7.0, 5.8], goal: [7.0, 5.8], jitter_m: 0.0}
  - {start: [7.0, 5.1], goal: [7.0, 5.1], jitter_m: 0.0}
