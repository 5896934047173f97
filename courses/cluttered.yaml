# A cluttered room for the accuracy benchmark (issue 13): a 7.1 x 6.1 m plaster room with
# eight objects of five materials in two rows, and a prior map (the global map given to the
# robot) that is out of date: two objects have appeared since it was drawn (the metal
# rectangular bin and the black stool are not in it: `removed`), two have gone (a metal bin
# and a wooden shelf are in it but not in the room: `added`), and three have been moved (the
# round metal bin and the paper box by 0.5 m, the wooden crate turned by 35 degrees). The
# robot drives round the room 0.8 m from the walls and then along the lane between the two
# rows (28 m, 2.3 minutes), passing every object and every change 0.40-0.70 m from the robot's
# rim with >= 0.35 m to spare: within the GP2D12's 0.8 m, but the round and rectangular bins,
# the prior's old bin and the pillar (0.65-0.70 m) lie past the 0.6 m at which the filter drops
# IR readings (thesis 6.1): only the sonars see them.
name: cluttered
description: Cluttered room, eight objects of five materials; the prior has 2 objects missing, 2 extra and 3 moved.
world: {xmin: 0.0, ymin: 0.0, xmax: 7.5, ymax: 6.5}
objects:
  - id: wall
    shape: polyline
    material: plaster
    points: [[0.2, 0.2], [7.3, 0.2], [7.3, 6.3], [0.2, 6.3], [0.2, 0.2]]
  # the south row (between the lanes y = 1.0 and y = 3.25)
  - {id: crate,      shape: box,    material: wood,        center: [2.00, 2.10], size: [0.80, 0.60]}
  - {id: round_bin,  shape: circle, material: metal,       center: [3.30, 2.00], radius: 0.15}
  - {id: rect_bin,   shape: box,    material: metal,       center: [4.40, 2.20], size: [0.22, 0.30]}
  - {id: black_box,  shape: box,    material: black,       center: [5.50, 2.10], size: [0.50, 0.50], yaw: 0.4}
  # the north row (between the lanes y = 3.25 and y = 5.5)
  - {id: cabinet,    shape: box,    material: wood,        center: [2.10, 4.40], size: [1.00, 0.45]}
  - {id: paper_box,  shape: box,    material: white_paper, center: [3.50, 4.50], size: [0.60, 0.40]}
  - {id: pillar,     shape: circle, material: plaster,     center: [4.80, 4.30], radius: 0.20}
  - {id: stool,      shape: circle, material: black,       center: [5.70, 4.50], radius: 0.18}
robot:
  variant: thesis
  start: {x: 1.00, y: 1.00, theta: 1.5707963}
  speed: 0.2
  waypoints:
    - [1.00, 5.50]
    - [6.50, 5.50]
    - [6.50, 1.00]
    - [1.00, 1.00]
    - [1.00, 3.25]
    - [6.50, 3.25]
prior:
  removed: [rect_bin, stool]
  added:
    - {id: old_bin,   shape: circle, material: metal, center: [2.80, 2.00], radius: 0.13}
    - {id: old_shelf, shape: box,    material: wood,  center: [4.20, 4.60], size: [0.50, 0.30]}
  moved:
    - {id: round_bin, center: [3.60, 2.40]}
    - {id: paper_box, center: [3.50, 4.00]}
    - {id: crate, yaw: 0.6}
