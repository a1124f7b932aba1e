format: 1
name: no_tool
description: >-
  The damaged building, but the only loose objects are too short to bridge the hole.
  The robot explores the reachable space and declares the task infeasible.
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
    - {center: [0.6, 6.8], size: [0.6, 1.2, 1.0]}

robot:
  start: [1.5, 2.0, 0.0]

goal:
  position: [11.2, 6.0]

unknown:
  holes:
    - polygon: [[9.0, 5.0], [9.5, 5.0], [9.5, 7.0], [9.0, 7.0]]
      depth: 1.0
  objects:
    - name: pedestal
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [3.5, 5.5, 0.0, 0.0]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: short_board
      shape: box
      size: [0.5, 0.45, 0.03]
      pose: [3.5, 5.5, 0.45, 0.0]
      mass: 1.0
      color: [0.70, 0.55, 0.35]
    - name: crate
      shape: box
      size: [0.35, 0.35, 0.3]
      pose: [2.2, 4.2, 0.0, 0.4]
      mass: 3.0
      color: [0.45, 0.30, 0.20]
