format: 1
name: goal_near_wall
description: >-
  The damaged building with its goal beside the corridor's north wall: the goal is 0.55 m
  from the wall's face (tolerance 0.3 m), closer than the planner's old disc model of the
  base allows. The robot bridges the hole with the board from the room, then must reach
  the goal with its real footprint and the goal's tolerance.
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
  position: [11.0, 6.4]   # the north wall's face is at y = 6.95: 0.55 m
  tolerance: 0.3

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
    - name: board_a
      shape: box
      size: [0.8, 1.0, 0.03]
      pose: [3.5, 5.5, 0.45, 0.0]
      mass: 2.5
      friction: 1.0
      color: [0.70, 0.55, 0.35]
    - name: crate
      shape: box
      size: [0.35, 0.35, 0.3]
      pose: [2.2, 4.2, 0.0, 0.4]
      mass: 3.0
      color: [0.45, 0.30, 0.20]
