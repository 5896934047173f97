# A long loop for the accuracy benchmark (issue 13): a 1.6 m wide corridor ring around a
# central block, 47 m driven clockwise from the south-west corner
# and back to the start (about 4 minutes at 0.2 m/s). The outer wall is plaster; the four
# sides of the central block are of different materials (wood, white paper, black, plaster)
# and cabinets, a metal bin and a black box stand along the outer wall, so that the corridor
# is not the same everywhere. The corridor's walls are 0.8 m from the path: the side IR beams
# (20 degrees off the walls' normal) meet them 0.66 m out, past the 0.6 m at which the filter
# drops IR readings (thesis 6.1), so the filter sees the walls with the sonars and uses about
# a sixth of the IR readings (the features along the outer wall, and noise); the features
# leave >= 0.4 m between the robot and any object. Dead reckoning drifts metres over such a loop: drive it with
# `fastmap sim --steer truth` for a collision-free run (see README).
name: long_loop
description: Long loop (47 m, about 4 min) in a 1.6 m corridor ring around a central block; ends at the start.
world: {xmin: 0.0, ymin: 0.0, xmax: 14.0, ymax: 14.0}
objects:
  - id: outer_wall
    shape: polyline
    material: plaster
    points: [[0.3, 0.3], [13.7, 0.3], [13.7, 13.7], [0.3, 13.7], [0.3, 0.3]]
  - {id: block_west,  shape: polyline, material: wood,        points: [[1.9, 1.9], [1.9, 12.1]]}
  - {id: block_north, shape: polyline, material: white_paper, points: [[1.9, 12.1], [12.1, 12.1]]}
  - {id: block_east,  shape: polyline, material: black,       points: [[12.1, 12.1], [12.1, 1.9]]}
  - {id: block_south, shape: polyline, material: plaster,     points: [[12.1, 1.9], [1.9, 1.9]]}
  - {id: cabinet_west,   shape: box, material: wood,   center: [0.400, 7.0], size: [0.20, 2.40]}
  - {id: bin_north,      shape: circle, material: metal, center: [4.500, 13.580], radius: 0.11}
  - {id: cabinet_north,  shape: box, material: wood,   center: [9.000, 13.600], size: [1.80, 0.20]}
  - {id: box_east,       shape: box, material: black,  center: [13.600, 5.000], size: [0.20, 0.60]}
  - {id: shelf_south,    shape: box, material: white_paper, center: [6.000, 0.400], size: [2.00, 0.20]}
robot:
  variant: thesis
  start: {x: 1.10, y: 1.50, theta: 1.5707963}
  speed: 0.2
  waypoints:
    - [1.10, 12.90]
    - [12.90, 12.90]
    - [12.90, 1.10]
    - [1.10, 1.10]
    - [1.10, 1.50]
