format: 1
name: regrasp_corridor
description: >-
  The regrasp (issue 12, item 3) in a building sized for the loaded footprint with the
  arms (1.56 m wide with its margin: the elbows stand 0.74 m out beside a 0.8 m board).
  One corridor, 2.2 m clear (y 0.75-2.95), too narrow to turn in with a 1.2 m board; the
  board lies at its west end 0.30 m from the end wall, so it can be grasped only from its
  east end, facing west, away from the crossing; the floor has collapsed across the
  corridor further east (x 10.0-10.5). A table of pedestal height (a map box, 0.4 x 0.4 x
  0.45 m at (6.6, 2.22), 0.53 m from the north wall) is where it can regrasp: carry the
  board there backwards, put it down on the table off its middle (where the elbows clear
  the wall), walk round it and grasp it again from its west end, facing the crossing. The
  robot starts near the board (the camera finds objects within 4.5 m).
seed: 0

map:
  size: [14.5, 4.0]
  resolution: 0.05
  wall_height: 1.2
  walls:
    - {from: [0.0, 0.7], to: [14.5, 0.7]}
    - {from: [0.0, 3.0], to: [14.5, 3.0]}
    - {from: [0.0, 0.7], to: [0.0, 3.0]}
    - {from: [14.5, 0.7], to: [14.5, 3.0]}
  boxes:
    - {center: [6.6, 2.22], size: [0.4, 0.4, 0.45], yaw: 0.0}   # the table, for a regrasp

robot:
  start: [3.2, 1.85, 3.141592653589793]
  torso: 0.0

goal:
  position: [13.5, 1.85]
  tolerance: 0.3

unknown:
  holes:
    - polygon: [[10.0, 0.7], [10.5, 0.7], [10.5, 3.0], [10.0, 3.0]]
      depth: 1.0
  objects:
    - name: pedestal
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [0.85, 1.85, 0.0, 0.0]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: board_a
      shape: box
      size: [1.2, 0.8, 0.03]
      pose: [0.95, 1.85, 0.45, 0.0]   # its west end at 0.35, the wall face at 0.05
      mass: 2.5
      friction: 1.0
      color: [0.70, 0.55, 0.35]
