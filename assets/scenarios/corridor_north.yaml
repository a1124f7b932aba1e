format: 1
name: corridor_north
description: >-
  A room [0, 7] x [0, 6] whose exit corridor runs north ([3, 5] x [6, 12]); the corridor's
  floor has collapsed across its full width (y 8.5-9.0). The only board lies at 45 degrees
  on a pedestal in the room: the robot grasps it along its diagonal, turns with it to face
  north and bridges the hole.
seed: 0

map:
  size: [7.0, 12.0]
  resolution: 0.05
  wall_height: 1.2
  walls:
    # the room
    - {from: [0.0, 0.0], to: [7.0, 0.0]}
    - {from: [7.0, 0.0], to: [7.0, 6.0]}
    - {from: [0.0, 0.0], to: [0.0, 6.0]}
    - {from: [0.0, 6.0], to: [3.0, 6.0]}
    - {from: [5.0, 6.0], to: [7.0, 6.0]}
    # the corridor north, its end wall at y = 12
    - {from: [3.0, 6.0], to: [3.0, 12.0]}
    - {from: [5.0, 6.0], to: [5.0, 12.0]}
    - {from: [3.0, 12.0], to: [5.0, 12.0]}
  boxes:
    - {center: [6.2, 0.6], size: [1.2, 0.6, 0.75], yaw: 0.0}   # a desk
    - {center: [0.5, 5.0], size: [0.6, 1.2, 1.0], yaw: 0.0}   # a cabinet

robot:
  start: [1.5, 1.5, 0.0]
  torso: 0.0

goal:
  position: [4.0, 11.0]
  tolerance: 0.3

unknown:
  holes:
    - polygon: [[3.0, 8.5], [5.0, 8.5], [5.0, 9.0], [3.0, 9.0]]
      depth: 1.0
  objects:
    - name: pedestal
      shape: box
      size: [0.4, 0.4, 0.45]
      pose: [5.0, 3.0, 0.0, 0.7853981633974483]
      color: [0.35, 0.37, 0.40]
      static: true
    - name: board_a
      shape: box
      size: [1.0, 0.8, 0.03]
      pose: [5.0, 3.0, 0.45, 0.7853981633974483]   # 45 degrees
      mass: 2.5
      friction: 1.0
      color: [0.70, 0.55, 0.35]
