# The data collection world (collection.yaml) with a second set of photographs for every terrain: the
# same strips, feel and preference, other pictures (issue 27's check that the ranking of methods does not
# rest on one set of photos). Where the library has few photos of a kind, a photo plays another role here
# (the library's grass photos are this world's bush and the other way round, red and yellow bricks swap
# pictures, its pebbles are white marble rocks); greyscale sources take their colour from the tint.
name: collection_photos2
description: data collection with a second photo set (10 terrains, 2.5 m strips, 10 m long)
size_m: [25, 10]
ground: dirt
lighting: day
regions:
  - {terrain: sand, rect: [2.5, 0, 5.0, 10]}
  - {terrain: pebble_pavement, rect: [5.0, 0, 7.5, 10]}
  - {terrain: red_bricks, rect: [7.5, 0, 10.0, 10]}
  - {terrain: cement, rect: [10.0, 0, 12.5, 10]}
  - {terrain: marble_rocks, rect: [12.5, 0, 15.0, 10]}
  - {terrain: yellow_bricks, rect: [15.0, 0, 17.5, 10]}
  - {terrain: grass, rect: [17.5, 0, 20.0, 10]}
  - {terrain: bush, rect: [20.0, 0, 22.5, 10]}
  - {terrain: mulch, rect: [22.5, 0, 25.0, 10]}
obstacles: []
start: {center: [12.5, 5.0], radius_m: 0.3, yaw_deg: 180}
preference: [[cement, pebble_pavement], [red_bricks, yellow_bricks], [dirt], [grass], [sand, mulch], [marble_rocks], [bush]]
terrains:
  cement: {photos: ["etr:rock"], tint: [0.95, 1.0, 1.05]}
  pebble_pavement: {photos: ["etr:pebbles04"]}
  red_bricks: {photos: ["etr:pave02"], tint: [1.2, 0.6, 0.5]}
  yellow_bricks: {photos: ["etr:pave01"], tint: [1.15, 1.05, 0.55]}
  grass: {photos: ["etr:grass03"], tint: [1.0, 1.05, 0.95]}
  bush: {photos: ["etr:grass01", "skimage:grass"], tint: [0.92, 1.0, 0.9]}
  mulch: {photos: ["etr:rock06"], tint: [1.0, 0.8, 0.6]}
  marble_rocks: {photos: ["etr:pebbles01"], tint: [1.45, 1.45, 1.4]}
  dirt: {photos: ["etr:floor01"], tint: [0.95, 0.9, 0.85]}
  sand: {photos: ["skimage:gravel"], tint: [1.1, 1.0, 0.82]}
