# Chapter 6's T-junction (its diffusion-policy experiment): on open ground the robot drives 10 m east while
# a person walks north across its way; their paths meet at (6, 6). The robot may yield (stop short, let
# them pass, go on) or pass before them: both are socially compliant, and the demonstrations do each.
name: social_t_junction
description: open ground, a person crossing the robot's way; yield or pass
size_m: [13, 12]
ground: cement
lighting: day
start: {center: [1.0, 6.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [11.0, 6.0], radius_m: 0.6}
people:
  - {start: [6.0, 0.6], goal: [6.0, 11.4], speed_mps: 1.1, start_s: 2.5, jitter_m: 0.3}
