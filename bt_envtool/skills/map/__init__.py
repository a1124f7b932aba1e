"""The building as the planner sees it.

* ``grid``: the grid geometry (cells <-> world) shared by every layer; block coarsening.
* ``static_map``: the static occupancy map (walls and map boxes), ROS map_server I/O.
* ``costmap``: the layered costmap (static, scanned, obstacles, obstructions, traversable).
* ``kernels``: which cells a disc, rectangle or polygon overlaps; the dilation kernels.

May import: numpy, scipy, opencv, yaml, PIL, and ``bt_envtool`` top-level modules
(geometry, scenario, errors). Nothing else from ``skills``.
"""
