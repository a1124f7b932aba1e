format: 1
name: detour
description: >-
  A hole in the middle of the room, on the straight line to the corridor, that the robot
  can drive around. Crossing it would be shorter; the relaxed planner must go around.
seed: 0

map:
  size: [12.0, 8.0]
  resolution: 0.05
  walls:
    - {from: [0.0, 0.0], to: [12.0, 0.0]}
    - {from: [12.0, 0.0], to: [12.0, 8.0]}
    - {from: [12.0, 8.0], to: [0.0, 8.0]}
    - {from: [0.0, 8.0], to: [0.0, 0.0]}
    - {from: [7.0, 0.0], to: [7.0, 5.0]}
    - {from: [7.0, 7.0], to: [7.0, 8.0]}
    - {from: [7.0, 5.0], to: [12.0, 5.0]}
    - {from: [7.0, 7.0], to: [12.0, 7.0]}
  boxes:
    - {center: [5.0, 1.0], size: [1.2, 0.6, 0.75]}

robot:
  start: [1.5, 2.0, 0.0]

goal:
  position: [11.2, 6.0]

unknown:
  holes:
    - polygon: [[3.6, 2.4], [4.6, 2.4], [4.6, 4.6], [3.6, 4.6]]
      depth: 1.0
  objects:
    - name: pedestal
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [2.0, 6.5, 0.0, 0.0]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: board_a
      shape: box
      size: [0.8, 1.0, 0.03]
      pose: [2.0, 6.5, 0.45, 0.0]
      mass: 2.5
