"""The building as the planner sees it: the grid geometry, the static occupancy map
(walls and map boxes, ROS map_server I/O) and the layered costmap (static, scanned,
obstacles, obstructions, traversable).

May import: numpy, scipy, opencv, yaml, PIL, and ``bt_envtool`` top-level modules
(geometry, scenario, errors). Nothing else from ``skills``.
"""
