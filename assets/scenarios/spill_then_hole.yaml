format: 1
name: spill_then_hole
description: >-
  Two obstructions in turn, each resolved with its own board: the damaged building's
  corridor has oil spilled across its full width 1 m in (x 8.0-8.75), and further on its
  floor has collapsed across its full width (x 10.0-10.55); each needs a board at least
  0.85 m long. The room holds two boards on
  pedestals. The robot covers the spill with one board, drives over it, bridges the hole
  with the other (carried back over the first) and drives on to the exit. The first board
  must stay where it lies and never be taken again.
seed: 0

map:
  size: [12.0, 8.0]
  resolution: 0.05
  wall_height: 1.2
  walls:
    # outer shell
    - {from: [0.0, 0.0], to: [12.0, 0.0]}
    - {from: [12.0, 0.0], to: [12.0, 8.0]}
    - {from: [12.0, 8.0], to: [0.0, 8.0]}
    - {from: [0.0, 8.0], to: [0.0, 0.0]}
    # room / corridor partition: the room is [0, 7] x [0, 8], the corridor [7, 12] x [5, 7]
    - {from: [7.0, 0.0], to: [7.0, 5.0]}
    - {from: [7.0, 7.0], to: [7.0, 8.0]}
    - {from: [7.0, 5.0], to: [12.0, 5.0]}
    - {from: [7.0, 7.0], to: [12.0, 7.0]}
  boxes:
    - {center: [5.0, 1.0], size: [1.2, 0.6, 0.75], yaw: 0.0}   # a desk
    - {center: [0.6, 6.8], size: [0.6, 1.2, 1.0], yaw: 0.0}   # a cabinet

robot:
  start: [1.5, 2.0, 0.0]
  torso: 0.0

goal:
  position: [11.25, 6.0]
  tolerance: 0.3

unknown:
  spills:
    - polygon: [[8.0, 5.0], [8.75, 5.0], [8.75, 7.0], [8.0, 7.0]]
      friction: 0.02
      color: [0.08, 0.07, 0.03]
  holes:
    - polygon: [[10.0, 5.0], [10.55, 5.0], [10.55, 7.0], [10.0, 7.0]]
      depth: 1.0
  objects:
    - name: pedestal_a
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [3.5, 5.5, 0.0, 0.0]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: board_a
      shape: box
      size: [0.8, 1.0, 0.03]
      pose: [3.5, 5.5, 0.45, 0.0]
      mass: 2.5
      friction: 1.0
      color: [0.70, 0.55, 0.35]
    - name: pedestal_b
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [5.5, 7.15, 0.0, 0.0]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: board_b
      shape: box
      size: [0.8, 1.0, 0.03]
      pose: [5.5, 7.15, 0.45, 0.0]
      mass: 2.5
      friction: 1.0
      color: [0.62, 0.50, 0.32]
