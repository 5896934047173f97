# Four rooms joined by doors for the accuracy benchmark (issue 13): a 8.6 x 6.6 m flat of
# plaster walls split into four rooms (about 4.3 x 3.3 m each) by a wall north-south and a
# wall east-west, with a 1.0 m door in each of the four inner wall pieces. The robot starts in
# the south-west room and drives anticlockwise through all four (south-west -> south-east ->
# north-east -> north-west) and back to the start: about 29 m, 2.5 minutes, a lap in each
# room. Each door is passed straight, with a waypoint 1 m before and 1 m after it (0.3 m
# between the robot and each door post). Furniture stands in the rooms, >= 0.35 m from the
# robot on its path: a wooden table, a metal bin, a black box, a paper-covered cupboard and a
# round plaster pillar. Dead reckoning drifts more than the doors allow: drive it with
# `fastmap sim --steer truth` for a collision-free run (see README).
name: rooms
description: Four rooms joined by 1.0 m doors; the robot drives through all of them and back to the start (29 m).
world: {xmin: 0.0, ymin: 0.0, xmax: 9.0, ymax: 7.0}
objects:
  - id: outer_wall
    shape: polyline
    material: plaster
    points: [[0.2, 0.2], [8.8, 0.2], [8.8, 6.8], [0.2, 6.8], [0.2, 0.2]]
  # the north-south wall at x = 4.5: doors at y 1.5..2.5 (south rooms) and 4.5..5.5 (north rooms)
  - {id: wall_ns_south,  shape: polyline, material: plaster, points: [[4.5, 0.2], [4.5, 1.5]]}
  - {id: wall_ns_middle, shape: polyline, material: plaster, points: [[4.5, 2.5], [4.5, 4.5]]}
  - {id: wall_ns_north,  shape: polyline, material: plaster, points: [[4.5, 5.5], [4.5, 6.8]]}
  # the east-west wall at y = 3.5: doors at x 1.8..2.8 (west rooms) and 6.2..7.2 (east rooms)
  - {id: wall_ew_west,   shape: polyline, material: plaster, points: [[0.2, 3.5], [1.8, 3.5]]}
  - {id: wall_ew_middle, shape: polyline, material: plaster, points: [[2.8, 3.5], [6.2, 3.5]]}
  - {id: wall_ew_east,   shape: polyline, material: plaster, points: [[7.2, 3.5], [8.8, 3.5]]}
  # furniture
  - {id: table,    shape: box,    material: wood,        center: [1.20, 2.60], size: [0.80, 0.60]}
  - {id: bin,      shape: circle, material: metal,       center: [8.30, 0.60], radius: 0.13}
  - {id: box,      shape: box,    material: black,       center: [8.35, 6.35], size: [0.50, 0.50]}
  - {id: cupboard, shape: box,    material: white_paper, center: [2.60, 6.45], size: [1.20, 0.40]}
  - {id: pillar,   shape: circle, material: plaster,     center: [5.60, 4.00], radius: 0.15}
robot:
  variant: thesis
  start: {x: 1.30, y: 1.00, theta: 1.5707963}
  speed: 0.2
  waypoints:
    # south-west room
    - [3.50, 1.00]
    - [3.50, 2.00]   # 1 m before the south door
    - [5.50, 2.00]   # 1 m after it: south-east room
    - [5.50, 1.00]
    - [7.60, 1.00]
    - [7.60, 2.50]
    - [6.70, 2.50]   # before the east door
    - [6.70, 4.50]   # north-east room
    - [7.50, 4.50]
    - [7.50, 5.80]
    - [5.50, 5.80]
    - [5.50, 5.00]   # before the north door
    - [3.50, 5.00]   # north-west room
    - [3.50, 5.70]
    - [1.20, 5.70]
    - [1.20, 4.50]
    - [2.30, 4.50]   # before the west door
    - [2.30, 2.50]   # south-west room again
    - [2.30, 1.00]
    - [1.30, 1.00]   # the start
