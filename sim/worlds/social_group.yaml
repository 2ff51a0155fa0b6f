# SCAND's "conversational groups": four people stand talking in a ring on the robot's straight way across a
# plaza; a considerate robot goes round the group, not between its members.
name: social_group
description: a conversational group of four standing on the way across a plaza
size_m: [14, 9]
ground: cement
lighting: day
fence: true
start: {center: [1.5, 4.5], radius_m: 0.2, yaw_deg: 0}
goal: {center: [12.5, 4.5], radius_m: 0.6}
people:
  - {start: [7.0, 5.15], goal: [7.0, 5.15], jitter_m: 0.0, group: 1}
  - {start: [7.0, 3.85], goal: [7.0, 3.85], jitter_m: 0.0, group: 1}
  - {start: [6.35, 4.5], goal: [6.35, 4.5], jitter_m: 0.0, group: 1}
  - {start: [7.65, 4.5], goal: [7.65, 4.5], jitter_m: 0.0, group: 1}
