"""Moving the base.

* ``configuration_space``: the planner's configuration space (hard and soft layers, moves).
* ``relaxed_search``: A* with the least-entries bound over that space, path cost.
* ``relaxed_planner``: the constraint-relaxed planner's API (``plan_relaxed``, ``RelaxedPath``).
* ``path_following``: the path follower (base twists along a path).
* ``path_clearance``: how far the body can go along the path (the look-ahead footprint check).
* ``replanning``: whether the rest of a planned path still holds, and the shared planning call.
* ``floor_coverage``: where the base can get, the floor it could search, and its coverage.
* ``exploration``: exploration waypoints that cover the searchable floor.
* ``visit_order``: a short order to visit waypoints in (drivable distances, 2-opt).
* ``carry_planning``: routes for the base carrying an object (fixed-heading legs, turn spots).
* ``head_scan``: head angles to look at a point, and scan sequences.
* ``base_moves``: short straight base moves next to objects (docking, backing off).

May import: ``skills.map``, ``skills.perception`` and ``bt_envtool`` top-level modules.
Never manipulation or affordance.
"""
