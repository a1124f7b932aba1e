"""Moving the base.

* ``relaxed_planner``: the constraint-relaxed planner's API (``plan_relaxed``); its types
  in ``planner_types`` (``PlannerConfig``, ``RelaxedPath``, ``Violation``).
* ``configuration_space``, ``relaxed_search``: the disc planner's space and A*.
* ``footprint_planner``: the footprint planner over (cell, heading), on
  ``footprint_space`` (per-heading layers), ``lattice_heuristic`` (2-D relaxation bounds),
  ``lattice_search`` (A*) and ``heading_smoothing`` (poses, turns spread along the way).
* ``path_following``: the path follower (base twists along a path; ``follower_types``
  holds its config, ``path_profile`` the path and its planned headings).
* ``path_clearance``: how far the footprint can go along the path (the look-ahead check).
* ``replanning``: whether the rest of a planned path still holds, and the shared planning call.
* ``floor_coverage``: where the base can get, the floor it could search, and its coverage.
* ``exploration``: exploration waypoints that cover the searchable floor.
* ``visit_order``: a short order to visit waypoints in (drivable distances, 2-opt).
* ``carry_planning``: routes for the base carrying an object (the footprint planner, load included).
* ``regrasp_search``: where to put the object down and grasp it again when no carry route
  reaches the crossing at its heading.
* ``head_scan``: head angles to look at a point, and scan sequences.
* ``base_moves``: short straight base moves next to objects (docking, backing off).

May import: ``skills.map``, ``skills.perception`` and ``bt_envtool`` top-level modules.
Never manipulation or affordance.
"""
