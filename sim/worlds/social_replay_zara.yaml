# A real crowd: the Zara shop front (UCY, crowds_zara01) replayed, each person as recorded until the robot
# comes within 2.5 m of them; the robot crosses the scene along the shop front.
name: social_replay_zara
description: the UCY Zara scene replayed as people, the robot crossing it along the shop front
size_m: [16, 14]
ground: cement
lighting: day
start: {center: [0.8, 6.0], radius_m: 0.2, yaw_deg: 0}
goal: {center: [15.0, 6.0], radius_m: 0.6}
replay: {scene: crowds_zara01, origin: [0.3, 0.8], t0_s: 30, switch_m: 2.5}
