# Loose marble rocks across the straight line (a detour that is worth it): the cement around them is
# longer but preferred.
name: marble_detour
description: a block of marble rocks on the straight line; cement lanes around it
size_m: [14, 10]
ground: cement
lighting: day
fence: true
regions:
  - {terrain: marble_rocks, rect: [4.5, 2.5, 9.5, 8.0]}
obstacles: []
start: {center: [1.2, 5.0], radius_m: 0.3, yaw_deg: 0}
goal: {center: [12.8, 5.0], radius_m: 0.6}
preference: [[cement], [marble_rocks]]
