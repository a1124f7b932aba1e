format: 1
name: narrow_door
description: >-
  The board lies in a storeroom behind a door too narrow to turn in with the load. The
  building is one 1.9 m wide corridor (y 1-3, clear 1.05-2.95) with the storeroom at its
  west end (x 0-4.5) behind a 1.2 m door; the corridor's floor has collapsed across its
  full width further east (x 10.0-10.5). The board's west end is 0.30 m from the
  storeroom's west wall, so the robot can grasp it only from its east end, facing west,
  away from the crossing; nowhere (storeroom, door, corridor, all 1.9 m or narrower) can
  the loaded robot turn, not even about its middle (a 1.95 m disc). A table of pedestal
  height (a map box, 0.4 x 0.4 x 0.45 m at (6.6, 2.42), against the corridor's north
  wall) is where it can regrasp: carry the board there backwards, put it down on the
  table, walk round it (the corridor is 0.97 m clear beside it) and grasp it again from
  its west end, facing the crossing.
seed: 0

map:
  size: [14.5, 4.0]
  resolution: 0.05
  wall_height: 1.2
  walls:
    # the corridor's long walls, and its end walls
    - {from: [0.0, 1.0], to: [14.5, 1.0]}
    - {from: [0.0, 3.0], to: [14.5, 3.0]}
    - {from: [0.0, 1.0], to: [0.0, 3.0]}
    - {from: [14.5, 1.0], to: [14.5, 3.0]}
    # the storeroom's wall, with its 1.2 m door (y 1.4-2.6)
    - {from: [4.5, 1.0], to: [4.5, 1.4]}
    - {from: [4.5, 2.6], to: [4.5, 3.0]}
  boxes:
    - {center: [6.6, 2.42], size: [0.4, 0.4, 0.45], yaw: 0.0}   # the table, for a regrasp

robot:
  start: [8.5, 2.0, 3.141592653589793]
  torso: 0.0

goal:
  position: [13.5, 2.0]
  tolerance: 0.3

unknown:
  holes:
    - polygon: [[10.0, 1.0], [10.5, 1.0], [10.5, 3.0], [10.0, 3.0]]
      depth: 1.0
  objects:
    - name: pedestal
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [0.85, 2.0, 0.0, 0.0]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: board_a
      shape: box
      size: [1.0, 0.8, 0.03]
      pose: [0.85, 2.0, 0.45, 0.0]   # 1.0 m along x: its west end at 0.35, the wall face at 0.05
      mass: 2.5
      friction: 1.0
      color: [0.70, 0.55, 0.35]
