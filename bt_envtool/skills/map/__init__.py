"""The building as the planner sees it.

* ``grid``: the grid geometry (cells <-> world) shared by every layer; block coarsening.
* ``static_map``: the static occupancy map (walls and map boxes), ROS map_server I/O.
* ``costmap``: the layered costmap (static, scanned, obstacles, obstructions, traversable).
* ``kernels``: which cells a disc, rectangle or polygon overlaps; the dilation kernels.
* ``footprint``: the base's footprint (body, carried load, wheel support), the exact cells
  it overlaps at a pose, and whether a pose is free for it (``pose_is_free``).

May import: numpy, scipy, opencv, yaml, PIL, and ``bt_envtool`` top-level modules
(geometry, scenario, errors). Nothing else from ``skills``.
"""
