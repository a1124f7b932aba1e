"""Using the arms: dual-arm grasp geometry and stances, IK within joint limits, arm
collision checking, RRT-Connect arm planning (OMPL), grasp/drop motion planning, and
the motion scripts that execute them tick by tick.

Modules:

* ``grasp_geometry``: the edge pinch: which boxes it can hold, hand poses, "ready" posture.
* ``grasp_stance``: where the base stands for the pinch, and which end of the object to dock at.
* ``ik``: inverse kinematics within joint limits, straight-line Cartesian paths.
* ``arm_collision``: the collision checker for one arm (broad and narrow phase).
* ``arm_spheres``: spheres covering the arm's links (the broad phase).
* ``convex_pieces``: convex hulls, boxes and conservative distances between them.
* ``arm_pair_filter``: link pairs not checked every time (mounted pairs, single-joint links).
* ``kinematics_cache``: results computed once per kinematics object.
* ``arm_planning``: RRT-Connect joint-space planning with smoothing, time parameterisation.
* ``grasp_planning``: the arm motions of a grasp and of a drop.
* ``posture_planning``: the arms' postures with empty hands (ready, tuck) and the motions to them.
* ``grasp_reach``: how far behind the object the base stands for the arms to pinch, lift
  and lower it (checked with the arms' kinematics before docking).
* ``motion_scripts``: grasp, lift and drop executed tick by tick over observations.

May import: ``skills.map``, ``skills.perception`` and ``bt_envtool`` top-level modules;
numpy, scipy, ompl. Never navigation or affordance.
"""
